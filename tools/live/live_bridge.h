#pragma once
// LiveBridge: sed_stream's loop (docs/daemon.md, "Live: sed_stream"). Follows the files a robot's
// tools are writing (tools/live/follow_file.h), reads their rows by the column names of
// Welcome.schema (tools/live/csv_rows.h), merges them within the session's lateness
// (tools/live/stream_merger.h) and streams them to the daemon; prints or writes each decision. A
// tool restarting (a file truncated or replaced) ends the session and begins a new one; a daemon
// going away is reconnected with backoff and the session goes on under the same id: the samples
// of the blocks a decision not yet received reads are sent again (sedmon/replay_buffer.h), so no
// decision is lost and none is reported twice (a gap is reported when some are). While every file
// is idle, heartbeats keep the session (to a daemon whose Welcome takes them). --resume continues
// its own --csv: its session id, and from its last decision on. A file that does not appear within
// wait_s is an error naming it; the daemon's StreamNotices (a stream absent, resumed) are printed,
// and one about a required stream is an error. The clock, the sleeping, the
// connection and the stop request are injected (LiveBridgeEnv), so a test drives it through hours
// of stream time without waiting or a network. Ownership: the bridge owns its followers and its
// connection; the env's clock and files are the caller's and outlive Run. Thread-safety: none; Run
// on one thread.
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "follow_file.h"
#include "sedmon/client.h"
#include "sedmon/face_rows.h"
#include "sedmon/replay_buffer.h"
#include "sedmon/sed.pb.h"
#include "sedmon/status.h"
#include "stream_merger.h"

namespace sed {

// Bad rows of a file: the first in full, then one line per this interval with the count so far.
constexpr int kBadRowLogIntervalMs = 10000;
// Reconnect backoff: first delay, cap (each delay is drawn in [d/2, d], full jitter's upper half).
constexpr int kReconnectFirstMs = 100;
constexpr int kReconnectMaxMs = 5000;
constexpr int kConnectTimeoutMs = 1000;
constexpr int kHelloTimeoutMs = 5000;
constexpr int kGoodbyeTimeoutMs = 10000;
// Samples per message: ~130 bytes each, far below kMaxFrameBytes.
constexpr size_t kMaxSamplesPerMessage = 1000;
// At the end of the files with the daemon away: this many more connect attempts, then exit 1.
constexpr int kFinalConnectAttempts = 20;
// --wait-s: how long a file that does not exist yet is waited for.
constexpr double kDefaultWaitSeconds = 10.0;
// Heartbeats per idle timeout (Welcome.limits.idle_timeout_ms) while nothing else is sent.
constexpr int kHeartbeatsPerIdleTimeout = 3;

// The time the bridge sees: the steady clock in sed_stream, a hand-moved one in tests.
class BridgeClock {
 public:
  using TimePoint = std::chrono::steady_clock::time_point;
  virtual ~BridgeClock() = default;
  virtual TimePoint Now() = 0;
  virtual void SleepUntil(TimePoint t) = 0;
  // The steady clock and std::this_thread::sleep_until; a process-wide object, never deleted.
  static BridgeClock* Steady();
};

// One connection to the daemon as the bridge uses it: the calls of sed::Client it makes, with that
// contract (infer/client/include/sedmon/client.h). NewClientLink wraps a sed::Client; tests script
// a daemon.
class DaemonLink {
 public:
  virtual ~DaemonLink() = default;
  virtual Status Connect(const std::string& host, uint16_t port, int timeout_ms) = 0;
  virtual Status Hello(const v1::Hello& hello, int timeout_ms) = 0;
  virtual const v1::Welcome& welcome() const = 0;
  virtual Status SendSamples(const v1::Samples& samples) = 0;
  virtual Status SendEnd() = 0;
  // ClientMessage.heartbeat; only to a daemon whose Welcome.takes_heartbeat is true.
  virtual Status SendHeartbeat() = 0;
  virtual StatusOr<Client::ReadResult> Read(v1::ServerMessage* message, int timeout_ms) = 0;
  virtual void Close() = 0;
};
std::unique_ptr<DaemonLink> NewClientLink(const ClientOptions& options);

struct LiveInput {
  std::string flag;  // "openface", ...: names the stream in logs
  v1::Stream stream = v1::STREAM_UNSPECIFIED;
  std::string path;  // "-": stdin (one input at most)
};

// sed_stream's flags, one for one.
struct LiveBridgeOptions {
  std::vector<LiveInput> inputs;
  std::string host = "127.0.0.1";
  uint16_t port = 7450;
  // The session id (sed_stream makes it unique per run unless --session is given); a tool restart
  // begins session_prefix.2, .3, ...; with resume, the --csv's last session id replaces it.
  std::string robot_id = "sed_stream", session_prefix = "live";
  // "-": the env's out. An existing non-empty file is an error unless resume: never truncated.
  std::string csv_path;
  // --resume: continue csv_path (appended): its last row's session id, and only decisions after
  // its last t (the samples of the blocks those decided are not sent: no decision is made twice).
  // A csv_path that does not exist or is empty starts a new run (said on the log).
  bool resume = false;
  double lateness_s = -1;  // < 0: the daemon's
  int poll_ms = 25, stall_ms = 1000, idle_ms = 2000;
  bool exit_at_eof = false, strict = false, quiet = false;
  // A file (not stdin) that does not exist this long after the first session began is an error
  // naming it; 0: wait for ever. While waiting it is said once, and the file is not idle.
  double wait_s = kDefaultWaitSeconds;
  // --require-streams: a StreamNotice ABSENT about one of these ends the run with an error (exit
  // 1), and so does a model that reads one no input follows. require_all: every stream the model
  // reads (Welcome.reads_streams).
  std::vector<v1::Stream> required_streams;
  bool require_all = false;
  // The OpenFace rows read: face_id `face`'s (sedmon/face_rows.h; sed_stream --per-face runs one
  // bridge per face, tools/live/session_fanout.h).
  int face = kDefaultFaceId;
  // Each decision printed (not --quiet) and the totals at the end begin with the session id:
  // several bridges share stdout and stderr.
  bool label_decisions = false;
};

// --require-streams: "all" or a comma-separated list of openface, opensmile, robot, dialog.
// InvalidArgument naming the word and the choices.
Status ParseRequiredStreams(const std::string& text, LiveBridgeOptions* options);

struct LiveBridgeEnv {
  BridgeClock* clock = BridgeClock::Steady();
  std::function<std::unique_ptr<DaemonLink>()> new_link;  // one per connect attempt
  // Polled once per loop: 0 goes on; a signal number (SIGINT, SIGTERM) ends the session.
  std::function<int()> stop = [] { return 0; };
  std::FILE* out = stdout;       // decisions (and --csv -)
  std::FILE* log = stderr;       // everything else
  std::optional<uint32_t> seed;  // the backoff's jitter; default std::random_device
};

struct LiveBridgeSummary {
  bool ended_cleanly = false;  // the last session ended with EndSession and the daemon there
  int sessions = 0;            // session ids used: 1 + tool restarts (a reconnect keeps the id)
  // gaps: outages that lost decisions; reconnects: every restored outage; repeated: decisions a
  // new session made again after a replay, not reported; resent: samples sent again.
  int64_t decisions = 0, daemon_errors = 0, gaps = 0, reconnects = 0, repeated = 0, resent = 0,
          heartbeats = 0;
};

class LiveBridge {
 public:
  // REQUIRES: options.inputs non-empty, at most one "-"; env.new_link set.
  LiveBridge(LiveBridgeOptions options, LiveBridgeEnv env);
  ~LiveBridge();
  LiveBridge(const LiveBridge&) = delete;
  LiveBridge& operator=(const LiveBridge&) = delete;

  // Runs until a stop request, or with exit_at_eof the end of the files. An error is what will not
  // mend itself by waiting (the daemon refusing the Hello, a header without a column the model
  // needs, a bad row under strict, a CSV that cannot be written): Run then returns at once, without
  // EndSession, and the caller exits non-zero. Once only.
  StatusOr<LiveBridgeSummary> Run();

 private:
  struct Input;
  struct Decision {
    std::string session;
    double t, t_label;
    float p_sed;
    uint32_t label;
  };
  using Clock = std::chrono::steady_clock;

  // One attempt: connect, hello, welcome; *connected false (logged, next attempt set) when the
  // daemon cannot be reached; an error when it refuses.
  Status Connect(bool* connected);
  void Lost(const std::string& why);
  Status ApplySchema();
  Status ParserFor(Input& in, int64_t header_line);
  Status PollInputs(bool* restart);
  Status HandleLine(Input& in, int index, const Line& line);
  Status BadRow(Input& in, const Line& line, const std::string& what);
  void UpdateWaited();
  bool AllIdle() const;
  // Gives every pending sample to the replay buffer and sends those it keeps (all but those of
  // blocks already decided) when in session; pending_ is empty after.
  void SendPending();
  // Sends samples in messages of kMaxSamplesPerMessage; false (and Lost) when sending failed.
  bool SendAll(const std::vector<v1::Sample>& samples);
  // A heartbeat when nothing was sent for a third of the idle timeout and the daemon takes them.
  void Heartbeat();
  // --csv: opens it (resume: reads its last session and t, appends); an error when it exists
  // without resume.
  Status OpenCsv();
  void ReadReplies(int timeout_ms);
  void Handle(const v1::ServerMessage& m);
  // Files that have not appeared: said once while waited for, an error after wait_s.
  Status CheckFilesAppeared();
  // After a Welcome: a required stream the model reads that no input follows is an error.
  Status CheckRequiredInputs();
  bool Required(v1::Stream stream) const;
  void EndSession();
  void PrintTotals();
  std::string SessionId() const;
  Clock::time_point Now() const { return env_.clock->Now(); }

  LiveBridgeOptions options_;
  LiveBridgeEnv env_;
  std::vector<Input> inputs_;
  StreamMerger merger_;
  std::mt19937 random_;
  std::unique_ptr<DaemonLink> client_;
  bool in_session_ = false;
  int sessions_ = 0;
  std::string schema_key_;
  std::map<int, v1::StreamSchema> schema_;
  std::vector<v1::Sample> pending_;  // released by the merger, not sent yet
  // The samples a new session needs after a reconnect, and the decisions reported (by t).
  ReplayBuffer replay_;
  bool new_timeline_ = true;            // the next session begins a new id (not a reconnect)
  std::optional<double> resume_t_;      // --resume: the CSV's last decision of its last session
  Clock::time_point last_sent_{};       // samples or a heartbeat, for the heartbeats
  Clock::time_point reconnected_at_{};  // the outage's end (its Welcome)
  int64_t resent_ = 0, repeated_ = 0, reconnects_ = 0, heartbeats_ = 0;
  std::vector<std::pair<double, Clock::time_point>> sent_;  // this session: max t, when sent
  Clock::time_point start_;
  // Reconnecting.
  int attempts_ = 0;
  Clock::time_point next_attempt_{};
  Clock::time_point lost_at_{};
  bool gap_open_ = false;
  std::optional<Decision> last_decision_;
  std::string gap_from_session_;
  int gap_attempts_ = 0;
  // Totals.
  int64_t decisions_ = 0, errors_ = 0, gaps_ = 0;
  std::FILE* csv_ = nullptr;
  Clock::time_point reading_since_{};  // the first session's start: wait_s counts from it
  Status fatal_;                       // a notice about a required stream (Handle)
};

}  // namespace sed
