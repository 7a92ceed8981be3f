#pragma once
// The daemon's counters in the Prometheus text exposition format (version 0.0.4), for the HTTP
// side's /metrics: one `# HELP` and `# TYPE` per family, counters ending in _total, every name
// prefixed `sedmon_`. A pure function of what it is given. Thread-safety: none needed.

#include <cstdint>
#include <string>

#include "sedmon/server.h"

namespace sed {

struct MetricsInput {
  ServerStats stats;
  std::string model_id, model_kind, scorer;
  double tau = 0, eta = 0, threshold = 0;
  uint64_t reloads_ok = 0, reloads_failed = 0;
  double uptime_seconds = 0;
};

std::string PrometheusText(const MetricsInput& in);

}  // namespace sed
