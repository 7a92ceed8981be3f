#pragma once
// sed_bench part (o): what observers and the HTTP side cost the robots. Beside a fleet
// (tools/bench/bench_fleet.h), ObserverLoad runs `observers` read-only observers that read every
// event (the Observe message over TCP), `stalled` observers that subscribe and never read (their
// socket receive buffer is made small, so that the daemon's writes to them block at once), and a
// poller that GETs /healthz every healthz_interval_ms and times each answer (connect to close). One
// thread per observer and one for the poller: blocking sockets, few of them. ScrapeMetrics reads
// the daemon's GET /metrics (its counters, infer/server/metrics_text.cc), the source of the parts'
// verdicts on what the daemon did. Thread-safety: Start and Stop from one thread; the free
// functions are reentrant.

#include <atomic>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "sedmon/status.h"

namespace sed::bench {

struct ObserverLoadOptions {
  uint16_t port = 0;       // the daemon's TCP side
  uint16_t http_port = 0;  // 0: no /healthz poller
  int observers = 10;
  int stalled = 0;
  int healthz_interval_ms = 100;
};

struct ObserverLoadResult {
  int64_t events = 0;       // SessionEvents read, all reading observers
  int readers_dropped = 0;  // reading observers the daemon closed before Stop (should be 0)
  int stalled_dropped = 0;  // stalled observers the daemon closed before Stop
  int64_t healthz = 0, healthz_failed = 0;
  double healthz_p50_ms = 0, healthz_p99_ms = 0, healthz_max_ms = 0;
};

// Prometheus text -> sample -> value: "sedmon_decisions_total" for an unlabelled sample, labels
// as written for the others ("sedmon_errors_total{code=\"BAD_FRAME\"}"); comments and lines that
// are not "sample value" are skipped. Pure.
std::map<std::string, double> ParseMetricsText(const std::string& text);
// GET /metrics of the daemon's --http port on 127.0.0.1, parsed. An error when the answer is not a
// 200 within 5 s.
StatusOr<std::map<std::string, double>> ScrapeMetrics(uint16_t http_port);
// The value of `sample` in metrics; an error naming it when absent.
StatusOr<double> Metric(const std::map<std::string, double>& metrics, const std::string& sample);

class ObserverLoad {
 public:
  // Connects every observer and waits for each Welcome; then the poller starts.
  static StatusOr<std::unique_ptr<ObserverLoad>> Start(const ObserverLoadOptions& options);
  ~ObserverLoad();
  ObserverLoadResult Stop();

 private:
  ObserverLoad() = default;
  void Reader(int fd);
  void Poller(uint16_t http_port, int interval_ms);

  std::atomic<bool> stop_{false};
  std::vector<std::thread> threads_;
  std::vector<int> stalled_fds_;
  std::atomic<int64_t> events_{0};
  std::atomic<int> readers_dropped_{0};
  std::vector<double> healthz_ms_;  // the poller's, read after it joined
  int64_t healthz_failed_ = 0;
};

}  // namespace sed::bench
