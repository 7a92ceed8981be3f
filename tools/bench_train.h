#pragma once
// Time per training epoch of the paper's LSTM (ReLU, 32 then 2 units) in sedmon (LibTorch C++,
// models/) against the same model in Python PyTorch (tools/bench_train.py), on the same random
// data, batch size and threads, measured in one run: issue 4's goal (ours no slower), sed_bench
// part (d) and the bench_train binary. Thread-safety: one run at a time (it sets LibTorch's thread
// count).

#include <cstdint>
#include <string>
#include <vector>

#include "infer/status.h"

namespace sed::bench {

struct TrainingBenchOptions {
  int64_t windows = 100000;  // training windows; validation gets a tenth (at least 1000)
  int64_t blocks = 11;       // blocks per window (tau = 5 s)
  int batch = 32;
  int threads = 2;
  int epochs = 2;             // epochs timed, the first included
  std::string python_script;  // tools/bench_train.py
  std::string python = "/usr/bin/python3";
};

struct TrainingBenchResult {
  std::vector<double> ours_s, python_s;  // seconds per epoch
  double ours_mean_s = 0, python_mean_s = 0;
  double ratio = 0;  // python / ours: >= 1 means ours is no slower
};

StatusOr<TrainingBenchResult> RunTrainingBench(const TrainingBenchOptions& options);

}  // namespace sed::bench
