#pragma once
// A child process with stdout+stderr in a log file, and a sed_daemon child (127.0.0.1 by default)
// whose ports come from its readiness block on a pipe (--ready-fd 3,
// infer/server/include/sedmon/readiness.h; the daemon picks them: --listen 127.0.0.1:0). One
// implementation for everything that runs the real daemon: sed_bench's fleet, saturation and soak
// parts (tools/bench/bench_fleet.h) and the end-to-end and fault tests
// (tests/infer/daemon_*_test.cc). It lives in tools/ as its own small target (sed_daemon_process,
// needing only infer/base/include/sedmon/status.h), so that the tests link it without taking
// sed_bench's fleet code; nothing here depends on tests/. Thread-safety: a DaemonProcess is used
// from one thread; the free functions are reentrant.

#include <sys/types.h>

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "sedmon/status.h"

namespace sed {

// Starts argv (argv[0] a path) with stdout and stderr appended to log_path; returns its pid.
// fd3 >= 0: the child gets it as its file descriptor 3.
StatusOr<pid_t> SpawnLogged(const std::vector<std::string>& argv, const std::string& log_path,
                            int fd3 = -1);

// Waits for pid to exit; its exit code, or 128 + signal (-1 when pid is not a child).
int WaitExit(pid_t pid);

// utime + stime (seconds), VmRSS (KiB) and open file descriptors of a process, from /proc.
struct ProcStats {
  double cpu_s = 0;
  int64_t rss_kib = 0;
  int fds = 0;
};
StatusOr<ProcStats> ReadProcStats(pid_t pid);

// The whole file ("" when it cannot be read).
std::string ReadTextFile(const std::string& path);

class DaemonProcess {
 public:
  // Runs `daemon --model model --listen listen --ready-fd 3 extra_args...`, logging to log_path
  // (removed first), and waits up to timeout_s for its readiness block. listen is
  // HOST:0 (the daemon picks the port). An error holds the log when the daemon exited or did not
  // listen in time.
  static StatusOr<std::unique_ptr<DaemonProcess>> Start(const std::string& daemon,
                                                        const std::string& model,
                                                        const std::vector<std::string>& extra_args,
                                                        const std::string& log_path,
                                                        int timeout_s = 60,
                                                        const std::string& listen = "127.0.0.1:0");
  // SIGKILL and reap, unless Stop or Wait already reaped it.
  ~DaemonProcess();
  DaemonProcess(const DaemonProcess&) = delete;
  DaemonProcess& operator=(const DaemonProcess&) = delete;

  pid_t pid() const { return pid_; }
  uint16_t port() const { return port_; }
  uint16_t http_port() const { return http_port_; }  // 0 unless started with --http
  const std::string& log_path() const { return log_; }
  std::string Log() const { return ReadTextFile(log_); }
  bool Alive() const;
  // Sends signo (SIGHUP: reload; SIGTERM: graceful stop) without waiting.
  void Signal(int signo) const;
  // Waits for the exit; the exit code, or 128 + signal.
  int Wait();
  // SIGTERM and wait (the daemon's graceful stop); after 10 s SIGKILL. The exit code, or 128 +
  // signal.
  int Stop();

 private:
  DaemonProcess() = default;
  pid_t pid_ = -1;
  uint16_t port_ = 0, http_port_ = 0;
  std::string log_;
};

}  // namespace sed
