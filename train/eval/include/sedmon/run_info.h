#pragma once
// What a run of cv, sweep or fit was, for its JSON report's `run` object: the sedmon commit it was
// built from, when it started (UTC), its wall time, the threads it trained with, the host's cores,
// and the load average at its start and end (a result timed on a busy machine says so).
// Thread-safety: RunStart is a value; RunJson only reads it.

#include <chrono>
#include <nlohmann/json.hpp>
#include <string>

namespace sed {

// `git rev-parse --short HEAD` of the source tree at build time, "-dirty" appended when the tree
// had changes to tracked files, "unknown" when the source was not a git checkout. Generated at
// every build into one small target (train/eval/CMakeLists.txt), so a new commit needs no full
// rebuild.
const char* SedmonCommit();

struct RunStart {
  std::chrono::system_clock::time_point utc;
  std::chrono::steady_clock::time_point steady;
  double load1 = -1, load5 = -1, load15 = -1;  // -1: getloadavg failed
  static RunStart Now();
};

// {"commit", "started_utc" (ISO 8601), "wall_seconds", "train_threads", "host_cores",
//  "load_average": {"start": [1, 5, 15 min], "end": [...]},
//  "runtime": {"torch", "blas", "blas_library", "blas_config", "blas_threads", "cell_kernel"}}
// with the end taken now. "runtime" is sedmon/runtime_info.h's: OpenBLAS's config names the kernel
// it chose for the CPU, which changes the last bits of training and so its figures.
nlohmann::json RunJson(const RunStart& start, int train_threads);

}  // namespace sed
