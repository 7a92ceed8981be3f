#include "sedmon/run_info.h"

#include <stdlib.h>

#include <ctime>
#include <thread>

namespace sed {
namespace {

nlohmann::json Loads(const RunStart& r) {
  if (r.load1 < 0) return nullptr;
  return {r.load1, r.load5, r.load15};
}

}  // namespace

RunStart RunStart::Now() {
  RunStart r;
  r.utc = std::chrono::system_clock::now();
  r.steady = std::chrono::steady_clock::now();
  double avg[3];
  if (getloadavg(avg, 3) == 3) r.load1 = avg[0], r.load5 = avg[1], r.load15 = avg[2];
  return r;
}

nlohmann::json RunJson(const RunStart& start, int train_threads) {
  const RunStart end = RunStart::Now();
  const std::time_t t = std::chrono::system_clock::to_time_t(start.utc);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char when[32];
  std::strftime(when, sizeof when, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return {
      {"commit", SedmonCommit()},
      {"started_utc", when},
      {"wall_seconds", std::chrono::duration<double>(end.steady - start.steady).count()},
      {"train_threads", train_threads},
      {"host_cores", std::thread::hardware_concurrency()},
      {"load_average", {{"minutes", {1, 5, 15}}, {"start", Loads(start)}, {"end", Loads(end)}}}};
}

}  // namespace sed
