#pragma once
// Time per training epoch of the paper's LSTM (ReLU, 32 then 2 units) in sedmon (LibTorch C++,
// models/) against the same model in Python PyTorch (tools/bench_train.py), on the same random
// data, batch size and threads, measured in one run: issue 4's goal (ours no slower), sed_bench
// part (d) and the bench_train binary. RunFusedTrainingBench times the GRU and LSTM with
// rnn_impl "libtorch" against "fused" (models/fused_rnn.h) in one process, on the same data.
// Thread-safety: one run at a time (it sets LibTorch's thread count).

#include <cstdint>
#include <string>
#include <vector>

#include "sedmon/status.h"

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

// One model kind and implementation of RunFusedTrainingBench.
struct FusedBenchRow {
  std::string kind, impl;       // "lstm" | "gru"; "libtorch" | "fused"
  std::vector<double> epoch_s;  // every timed epoch, all rounds (wall clock)
  double mean_s = 0;
  double cpu_mean_s = 0;  // process CPU time per epoch: what other jobs on the box distort least
  double last_train_loss = 0;  // of the last round: the two implementations train the same net
};

struct FusedBenchResult {
  std::vector<FusedBenchRow> rows;       // lstm libtorch, lstm fused, gru libtorch, gru fused
  double lstm_ratio = 0, gru_ratio = 0;  // libtorch / fused seconds per epoch: > 1, fused faster
  double lstm_cpu_ratio = 0, gru_cpu_ratio = 0;  // the same in CPU seconds
  std::string load_start, load_end;              // /proc/loadavg
};

// Trains each kind `rounds` times per implementation, alternating libtorch and fused so that both
// see the same machine load, `options.epochs` epochs each (python_* unused). `paper_cell` uses the
// paper preset's cell (hard_sigmoid gates, GRU reset_after false, dense head), else sedmon's.
StatusOr<FusedBenchResult> RunFusedTrainingBench(const TrainingBenchOptions& options, int rounds,
                                                 bool paper_cell);

}  // namespace sed::bench
