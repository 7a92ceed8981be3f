#include "bench_observers.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <sstream>

#include "sedmon/frame_codec.h"
#include "sedmon/sed.pb.h"

namespace sed::bench {
namespace {

using Clock = std::chrono::steady_clock;

// A loopback connection; rcvbuf > 0 sets SO_RCVBUF before connecting (so the window is small).
StatusOr<int> ConnectLoopback(uint16_t port, int rcvbuf = 0) {
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return Status::IoError(std::string("socket: ") + std::strerror(errno));
  if (rcvbuf > 0) ::setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof rcvbuf);
  const int one = 1;
  ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(port);
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    const std::string e = std::strerror(errno);
    ::close(fd);
    return Status::IoError("connect 127.0.0.1:" + std::to_string(port) + ": " + e);
  }
  return fd;
}

bool SendAll(int fd, const std::string& bytes) {
  size_t sent = 0;
  while (sent < bytes.size()) {
    const ssize_t n = ::send(fd, bytes.data() + sent, bytes.size() - sent, MSG_NOSIGNAL);
    if (n <= 0) return false;
    sent += static_cast<size_t>(n);
  }
  return true;
}

// Sends Observe and reads up to the Welcome (the first frame).
Status Observe(int fd) {
  v1::ClientMessage m;
  m.mutable_observe()->set_protocol_version(1);
  m.mutable_observe()->set_observer_id("sed_bench");
  std::string frame;
  AppendFrame(m, &frame, kMaxFrameBytes);
  if (!SendAll(fd, frame)) return Status::IoError("sending Observe failed");
  FrameReader in(kMaxFrameBytes, 1 << 20);
  const auto deadline = Clock::now() + std::chrono::seconds(10);
  while (Clock::now() < deadline) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 200) <= 0) continue;
    const ssize_t n = ::recv(fd, in.Prepare(4096), 4096, 0);
    if (n <= 0) return Status::IoError("the daemon closed before its Welcome");
    in.Commit(static_cast<size_t>(n));
    Frame f;
    std::string error;
    if (in.Next(&f, &error) == DecodeResult::kGood) {
      v1::ServerMessage reply;
      if (!reply.ParseFromArray(f.payload, static_cast<int>(f.size)) || !reply.has_welcome()) {
        return Status::FailedPrecondition("the daemon refused the observer: " +
                                          reply.error().message());
      }
      return Status::Ok();  // a later event in the same read is dropped: it is not counted
    }
  }
  return Status::Internal("no Welcome within 10 s");
}

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[static_cast<size_t>(q * static_cast<double>(v.size() - 1))];
}

}  // namespace

StatusOr<std::unique_ptr<ObserverLoad>> ObserverLoad::Start(const ObserverLoadOptions& options) {
  std::unique_ptr<ObserverLoad> load(new ObserverLoad());
  for (int i = 0; i < options.observers + options.stalled; ++i) {
    const bool stalled = i >= options.observers;
    SED_ASSIGN_OR_RETURN(int fd, ConnectLoopback(options.port, stalled ? 4096 : 0));
    if (Status s = Observe(fd); !s.ok()) {
      ::close(fd);
      return s;
    }
    if (stalled) {
      load->stalled_fds_.push_back(fd);
    } else {
      load->threads_.emplace_back([l = load.get(), fd] { l->Reader(fd); });
    }
  }
  if (options.http_port != 0) {
    load->threads_.emplace_back(
        [l = load.get(), options] { l->Poller(options.http_port, options.healthz_interval_ms); });
  }
  return load;
}

ObserverLoad::~ObserverLoad() {
  if (!threads_.empty() || !stalled_fds_.empty()) Stop();
}

// Counts the events of one observer's stream until Stop (or the daemon closes it).
void ObserverLoad::Reader(int fd) {
  FrameReader in(kMaxFrameBytes, 1 << 20);
  v1::ServerMessage m;
  int64_t events = 0;
  bool dropped = false;
  while (!stop_.load(std::memory_order_relaxed)) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 100) <= 0) continue;
    const ssize_t n = ::recv(fd, in.Prepare(65536), 65536, 0);
    if (n <= 0) {
      dropped = true;
      break;
    }
    in.Commit(static_cast<size_t>(n));
    Frame f;
    std::string error;
    while (in.Next(&f, &error) == DecodeResult::kGood) {
      if (m.ParseFromArray(f.payload, static_cast<int>(f.size)) && m.has_event()) ++events;
    }
    in.Compact();
  }
  events_ += events;
  if (dropped) ++readers_dropped_;
  ::close(fd);
}

std::map<std::string, double> ParseMetricsText(const std::string& text) {
  std::map<std::string, double> out;
  std::istringstream lines(text);
  for (std::string line; std::getline(lines, line);) {
    if (line.empty() || line[0] == '#') continue;
    const size_t space = line.rfind(' ');
    if (space == std::string::npos || space == 0) continue;
    try {
      size_t used = 0;
      const std::string number = line.substr(space + 1);
      const double v = std::stod(number, &used);
      if (used == number.size()) out[line.substr(0, space)] = v;
    } catch (...) {
    }
  }
  return out;
}

StatusOr<std::map<std::string, double>> ScrapeMetrics(uint16_t http_port) {
  SED_ASSIGN_OR_RETURN(const int fd, ConnectLoopback(http_port));
  std::string answer;
  if (SendAll(fd, "GET /metrics HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n")) {
    char buf[4096];
    for (;;) {
      pollfd p{fd, POLLIN, 0};
      if (::poll(&p, 1, 5000) <= 0) break;
      const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
      if (n <= 0) break;
      answer.append(buf, static_cast<size_t>(n));
    }
  }
  ::close(fd);
  const size_t body = answer.find("\r\n\r\n");
  if (answer.rfind("HTTP/1.1 200", 0) != 0 || body == std::string::npos) {
    return Status::IoError("GET /metrics on 127.0.0.1:" + std::to_string(http_port) +
                           ": no 200 answer (got '" + answer.substr(0, answer.find('\r')) + "')");
  }
  return ParseMetricsText(answer.substr(body + 4));
}

StatusOr<double> Metric(const std::map<std::string, double>& metrics, const std::string& sample) {
  const auto it = metrics.find(sample);
  if (it == metrics.end()) return Status::NotFound("the daemon's /metrics has no " + sample);
  return it->second;
}

void ObserverLoad::Poller(uint16_t http_port, int interval_ms) {
  const std::string request = "GET /healthz HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n";
  auto next = Clock::now();
  while (!stop_.load(std::memory_order_relaxed)) {
    const auto t0 = Clock::now();
    bool ok = false;
    StatusOr<int> fd = ConnectLoopback(http_port);
    if (fd.ok()) {
      std::string answer;
      if (SendAll(*fd, request)) {
        char buf[1024];
        for (;;) {
          pollfd p{*fd, POLLIN, 0};
          if (::poll(&p, 1, 5000) <= 0) break;
          const ssize_t n = ::recv(*fd, buf, sizeof buf, 0);
          if (n <= 0) break;
          answer.append(buf, static_cast<size_t>(n));
        }
      }
      ::close(*fd);
      ok = answer.rfind("HTTP/1.1 200", 0) == 0 && answer.find("\r\n\r\nok\n") != std::string::npos;
    }
    if (ok) {
      healthz_ms_.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
    } else {
      ++healthz_failed_;
    }
    next += std::chrono::milliseconds(interval_ms);
    std::this_thread::sleep_until(next);
  }
}

ObserverLoadResult ObserverLoad::Stop() {
  ObserverLoadResult r;
  // Whether the daemon closed a stalled observer: its socket reads the end (after what queued).
  for (int fd : stalled_fds_) {
    char buf[65536];
    bool closed = false;
    for (;;) {
      const ssize_t n = ::recv(fd, buf, sizeof buf, MSG_DONTWAIT);
      if (n == 0 || (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK)) {
        closed = true;
        break;
      }
      if (n < 0) break;
    }
    if (closed) ++r.stalled_dropped;
    ::close(fd);
  }
  stalled_fds_.clear();
  stop_ = true;
  for (std::thread& t : threads_) t.join();
  threads_.clear();
  r.events = events_;
  r.readers_dropped = readers_dropped_;
  r.healthz = static_cast<int64_t>(healthz_ms_.size());
  r.healthz_failed = healthz_failed_;
  r.healthz_p50_ms = Percentile(healthz_ms_, 0.5);
  r.healthz_p99_ms = Percentile(healthz_ms_, 0.99);
  r.healthz_max_ms =
      healthz_ms_.empty() ? 0 : *std::max_element(healthz_ms_.begin(), healthz_ms_.end());
  return r;
}

}  // namespace sed::bench
