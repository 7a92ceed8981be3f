#pragma once
// sed_bench parts (b) and (c) (issue 6): a real sed_daemon child process driven over loopback.
//   (b) fleet: N simulated robots, one TCP connection each, streaming synthetic samples at the
//       real rates (OpenFace 30 Hz, openSMILE 100 Hz, robot topics 10 Hz) in one message per
//       100 ms of robot time, with the robots' clocks staggered over a block so that block
//       closings are spread in wall time. Measured: latency from sending the message holding the
//       sample that closes a block to receiving its decision, decisions/s, the daemon's CPU and
//       RSS, RSS with 0 vs N sessions (memory per session), and the bench's own CPU (both share
//       the machine's cores).
//   (c) saturation: a few connections streaming the same sample mix as fast as TCP takes it;
//       decisions/s the daemon sustains and its CPU.
//   (soak) (issue 7) N robots as in (b) for many minutes, in rounds: each round every robot opens
//       a session, streams round_seconds of robot time and ends it, so the daemon opens and closes
//       N sessions per round while N stay open in between. The daemon's RSS, open fds and CPU are
//       sampled every sample_seconds, and once between rounds (no session open); every robot's
//       decisions and its Goodbyes' decisions_sent (the daemon's own count) are kept per robot id.
// All run on one Boost.Asio io_context with a few threads (a strand per robot), not a thread per
// robot. Messages are encoded once as templates and only their timestamps are patched per send, so
// the bench's CPU per message is a memcpy, not a protobuf encode.
// The daemon child process itself is tools/daemon_process/include/sedmon/daemon_process.h.
// Thread-safety: each Run* call is self-contained.

#include <sys/types.h>

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "sedmon/daemon_process.h"
#include "sedmon/reconnect.h"
#include "sedmon/status.h"

namespace sed::bench {

struct FleetTarget {
  std::string host = "127.0.0.1";
  uint16_t port = 0;
  std::string name;  // in reports, e.g. "haproxy" or "direct"
};

struct FleetOptions {
  int robots = 100;
  double seconds = 20;     // robot time each robot streams (and about the wall time it takes)
  int window_blocks = 11;  // the served model's tau / 0.5 + 1 (from Welcome), for the measured span
  int threads = 2;         // bench I/O threads
  uint16_t port = 0;
  pid_t daemon_pid = -1;  // < 0: daemons not ours (targets); no CPU or RSS figures
  // Non-empty: robot i connects to targets[i % size] (port is then unused), e.g. a balancer.
  std::vector<FleetTarget> targets;
  // Enabled: a robot whose connection is lost (EOF, reset) reconnects with this backoff, says
  // hello again (a new session), and goes on streaming; messages due while it is away are dropped.
  ReconnectPolicy reconnect;
};

// Per target of FleetOptions::targets (or the one daemon): robots and latency.
struct FleetTargetResult {
  std::string name;
  int robots = 0;
  int64_t latency_count = 0;
  double p50_us = 0, p99_us = 0;
};

struct FleetResult {
  int robots = 0;
  int64_t decisions = 0;           // received, all robots
  int64_t expected_decisions = 0;  // robots x (closed blocks - window blocks + 1)
  int64_t goodbye_decisions = 0;   // sum of Goodbye.decisions_sent
  int64_t errors = 0;              // Error messages received
  int failed_robots = 0;           // connection or protocol failure
  std::string first_failure;
  // Latency of the decisions whose closing message was a Samples message (not EndSession).
  int64_t latency_count = 0;
  double p50_us = 0, p99_us = 0, p999_us = 0, max_us = 0;
  double server_p50_us = 0, server_p99_us = 0;  // Decision.server_us
  // How late the bench's timers sent messages: a measure of the wake-up delay on this machine.
  double send_late_p50_us = 0, send_late_p99_us = 0;
  double measured_s = 0;  // the steady span (every robot has a full window) of the figures below
  double decisions_per_s = 0;  // received in the measured span
  double daemon_cpu_pct = 0;   // % of one core over the measured span
  double bench_cpu_pct = 0;
  double rss_idle_mb = 0;  // daemon, before the first connection
  double rss_mb = 0;       // daemon, at the end of the measured span (N sessions, full windows)
  double kib_per_session = 0;
  std::vector<FleetTargetResult> by_target;
  // Reconnects (FleetOptions::reconnect): robots that lost their connection at least once, and
  // the others, whose decisions must all have come (expected_per_robot each).
  int reconnected_robots = 0, reconnects = 0, survivor_robots = 0;
  int64_t expected_per_robot = 0;
  int64_t survivor_decisions_missing = 0;  // sum over survivors of expected - received
  int64_t dropped_messages = 0;            // due while a robot was away
  // From losing the connection to the first decision of the new session, per reconnect that got
  // one (the window refills: tau + 0.5 s of samples, plus the backoff and the reconnect).
  int64_t gap_count = 0;
  double gap_p50_ms = 0, gap_p99_ms = 0, gap_max_ms = 0;
};
StatusOr<FleetResult> RunFleet(const FleetOptions& options);

struct SaturationOptions {
  int connections = 4;
  double seconds = 5;  // measured span, after 1 s of ramp-up
  int threads = 2;
  uint16_t port = 0;
  pid_t daemon_pid = -1;
};

struct SaturationResult {
  int connections = 0;
  double measured_s = 0;
  int64_t decisions = 0;  // in the measured span
  double decisions_per_s = 0;
  double samples_per_s = 0;
  double daemon_cpu_pct = 0;
  double bench_cpu_pct = 0;
  int64_t errors = 0;
  int failed_connections = 0;
  std::string first_failure;
};
StatusOr<SaturationResult> RunSaturation(const SaturationOptions& options);

struct SoakSample {
  double t_s = 0;  // since the soak started
  int64_t rss_kib = 0;
  int fds = 0;
  double cpu_s = 0;  // the daemon's utime + stime since it started
};

struct SoakOptions {
  int robots = 1000;
  double seconds = 600;  // robot time each robot streams over all rounds (about the wall time)
  double round_seconds = 120;  // robot time of one session; the last round takes the remainder
  double sample_seconds = 10;
  int window_blocks = 11;
  int threads = 2;
  uint16_t port = 0;
  pid_t daemon_pid = -1;
  std::function<void(const SoakSample&)> on_sample;  // progress; called on the sampling thread
};

struct SoakResult {
  int robots = 0;
  int rounds = 0;
  int64_t sessions = 0;            // robots x rounds
  int64_t decisions = 0;           // received, all robots, all rounds
  int64_t expected_decisions = 0;  // per round robots x (closed blocks - window blocks + 1)
  int64_t goodbye_decisions = 0;
  int64_t errors = 0;
  int failed_sessions = 0;
  std::string first_failure;
  std::map<std::string, int64_t> decisions_by_robot;  // Hello.robot_id -> decisions received
  std::map<std::string, int64_t> goodbye_decisions_by_robot;  // -> sum of Goodbye.decisions_sent
  std::vector<SoakSample> samples;                            // every sample_seconds, sessions open
  std::vector<SoakSample> idle_samples;  // after each round, every session closed
  double seconds = 0;                    // wall time
};
StatusOr<SoakResult> RunSoak(const SoakOptions& options);

// Samples per message of the synthetic mix (3 OpenFace + 10 openSMILE + 1 robot per 100 ms).
int SamplesPerMessage();

// The saturation robots' byte stream (part c) without a socket, for part p: Hello (robot
// `robot`), then `messages` Samples frames of value variant `variant`, then EndSession, framed as
// on the wire.
std::string SaturationStream(const std::string& robot, int64_t messages, int variant);

}  // namespace sed::bench
