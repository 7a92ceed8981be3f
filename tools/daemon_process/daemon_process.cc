#include "sedmon/daemon_process.h"

#include <dirent.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <thread>

extern char** environ;

namespace sed {
namespace {

using Clock = std::chrono::steady_clock;

int ExitCode(int status) {
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

int CountFds(pid_t pid) {
  const std::string dir = "/proc/" + std::to_string(pid) + "/fd";
  DIR* d = ::opendir(dir.c_str());
  if (d == nullptr) return -1;
  int n = 0;
  while (const dirent* e = ::readdir(d)) {
    if (e->d_name[0] != '.') ++n;
  }
  ::closedir(d);
  return n;
}

}  // namespace

std::string ReadTextFile(const std::string& path) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

StatusOr<pid_t> SpawnLogged(const std::vector<std::string>& argv, const std::string& log_path,
                            int fd3) {
  if (argv.empty()) return Status::InvalidArgument("SpawnLogged: empty argv");
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, log_path.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
  posix_spawn_file_actions_adddup2(&fa, 1, 2);
  if (fd3 >= 0) posix_spawn_file_actions_adddup2(&fa, fd3, 3);  // dup2 clears close-on-exec
  std::vector<char*> args;
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  pid_t pid = -1;
  const int rc = posix_spawn(&pid, args[0], &fa, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0) return Status::IoError("cannot start " + argv[0] + ": " + std::strerror(rc));
  return pid;
}

int WaitExit(pid_t pid) {
  int status = 0;
  if (::waitpid(pid, &status, 0) != pid) return -1;
  return ExitCode(status);
}

StatusOr<ProcStats> ReadProcStats(pid_t pid) {
  const std::string proc = "/proc/" + std::to_string(pid);
  const std::string stat = ReadTextFile(proc + "/stat");
  const size_t paren = stat.rfind(')');
  if (paren == std::string::npos) return Status::IoError("cannot read " + proc + "/stat");
  std::istringstream fields(stat.substr(paren + 1));
  std::vector<std::string> f;
  for (std::string x; fields >> x;) f.push_back(x);
  if (f.size() < 13) return Status::IoError(proc + "/stat: too few fields");
  // After "pid (comm)": field 3 is f[0]; utime is field 14, stime field 15 (proc(5)), in ticks.
  const double tick = static_cast<double>(::sysconf(_SC_CLK_TCK));
  ProcStats out;
  out.cpu_s = (std::stod(f[11]) + std::stod(f[12])) / tick;
  std::istringstream status(ReadTextFile(proc + "/status"));
  for (std::string line; std::getline(status, line);) {
    if (line.rfind("VmRSS:", 0) == 0) out.rss_kib = std::stoll(line.substr(6));
  }
  out.fds = CountFds(pid);
  return out;
}

StatusOr<std::unique_ptr<DaemonProcess>> DaemonProcess::Start(
    const std::string& daemon, const std::string& model, const std::vector<std::string>& extra_args,
    const std::string& log_path, int timeout_s, const std::string& listen) {
  std::unique_ptr<DaemonProcess> d(new DaemonProcess());
  d->log_ = log_path;
  std::remove(log_path.c_str());
  // Readiness from the daemon itself (--ready-fd, infer/server/include/sedmon/readiness.h), not
  // from its log.
  int ready[2];
  if (::pipe2(ready, O_CLOEXEC) != 0) {
    return Status::IoError(std::string("pipe: ") + std::strerror(errno));
  }
  std::vector<std::string> argv = {daemon, "--model", model, "--listen", listen, "--ready-fd", "3"};
  argv.insert(argv.end(), extra_args.begin(), extra_args.end());
  StatusOr<pid_t> pid = SpawnLogged(argv, log_path, ready[1]);
  ::close(ready[1]);
  if (!pid.ok()) {
    ::close(ready[0]);
    return pid.status();
  }
  d->pid_ = *pid;
  // LibTorch's start-up, the model's load and the fast path's equality check take a few seconds
  // on a loaded machine.
  const auto deadline = Clock::now() + std::chrono::seconds(timeout_s);
  std::string block;
  bool closed = false;
  while (Clock::now() < deadline && !closed) {
    pollfd p{ready[0], POLLIN, 0};
    if (::poll(&p, 1, 100) <= 0) continue;
    char buf[256];
    const ssize_t n = ::read(ready[0], buf, sizeof buf);
    if (n > 0) {
      block.append(buf, static_cast<size_t>(n));
    } else if (n == 0 || errno != EINTR) {
      closed = true;  // the daemon writes its block, then closes; or it exited
    }
  }
  ::close(ready[0]);
  auto field = [&block](const std::string& name) -> int {
    const size_t at = block.find(name + "=");
    return at == std::string::npos ? -1 : std::atoi(block.c_str() + at + name.size() + 1);
  };
  if (closed && block.rfind("READY=1\n", 0) == 0 && field("PORT") > 0) {
    d->port_ = static_cast<uint16_t>(field("PORT"));
    d->http_port_ = static_cast<uint16_t>(std::max(0, field("HTTP_PORT")));
    return d;
  }
  int status;
  if (::waitpid(d->pid_, &status, closed ? 0 : WNOHANG) == d->pid_) {
    d->pid_ = -1;
    return Status::FailedPrecondition(daemon + " exited (" + std::to_string(ExitCode(status)) +
                                      ") before it was ready:\n" + ReadTextFile(log_path));
  }
  return Status::Internal(daemon + " was not ready (--ready-fd) within " +
                          std::to_string(timeout_s) + " s:\n" + ReadTextFile(log_path));
}

bool DaemonProcess::Alive() const {
  if (pid_ <= 0) return false;
  // WNOWAIT: a zombie counts as dead and stays reapable by Wait.
  siginfo_t info{};
  if (::waitid(P_PID, static_cast<id_t>(pid_), &info, WEXITED | WNOHANG | WNOWAIT) != 0) {
    return false;
  }
  return info.si_pid == 0;
}

void DaemonProcess::Signal(int signo) const {
  if (pid_ > 0) ::kill(pid_, signo);
}

int DaemonProcess::Wait() {
  if (pid_ <= 0) return -1;
  const int rc = WaitExit(pid_);
  pid_ = -1;
  return rc;
}

int DaemonProcess::Stop() {
  if (pid_ <= 0) return -1;
  ::kill(pid_, SIGTERM);
  int status = 0;
  // The daemon gives up on its sessions after kShutdownGraceMs (2 s); 10 s is ample.
  for (int i = 0; i < 200; ++i) {
    if (::waitpid(pid_, &status, WNOHANG) == pid_) {
      pid_ = -1;
      return ExitCode(status);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ::kill(pid_, SIGKILL);
  ::waitpid(pid_, &status, 0);
  pid_ = -1;
  return 128 + SIGKILL;
}

DaemonProcess::~DaemonProcess() {
  if (pid_ > 0) {
    ::kill(pid_, SIGKILL);
    int status;
    ::waitpid(pid_, &status, 0);
  }
}

}  // namespace sed
