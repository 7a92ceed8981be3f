#include "sedmon/run_info.h"

#include <stdlib.h>

#include <ctime>
#include <thread>

#include "sedmon/runtime_info.h"

namespace sed {
namespace {

nlohmann::json Loads(const RunStart& r) {
  if (r.load1 < 0) return nullptr;
  return {r.load1, r.load5, r.load15};
}

// The same training differs with the BLAS kernel OpenBLAS picks for the CPU (it names it in its
// config, e.g. "Haswell"; OPENBLAS_CORETYPE overrides it): a result records the one it ran on.
nlohmann::json RuntimeJson(const RuntimeInfo& info) {
  return {{"torch", info.torch_version},       {"blas", BlasKindName(info.blas)},
          {"blas_library", info.blas_library}, {"blas_config", info.blas_config},
          {"blas_threads", info.blas_threads}, {"cell_kernel", info.cell_kernel}};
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
  return {{"commit", SedmonCommit()},
          {"started_utc", when},
          {"wall_seconds", std::chrono::duration<double>(end.steady - start.steady).count()},
          {"train_threads", train_threads},
          {"host_cores", std::thread::hardware_concurrency()},
          {"load_average", {{"minutes", {1, 5, 15}}, {"start", Loads(start)}, {"end", Loads(end)}}},
          {"runtime", RuntimeJson(DetectRuntime())}};
}

}  // namespace sed
