#pragma once
// What the files of sed_models share and do not export: the evaluation metrics of early stopping
// (metrics.cc), the chunk size of every evaluation forward pass (fit.cc's validation and
// TrainedModel::Logits) and the conversion of LibTorch's exceptions into a Status.
// Thread-safety: pure functions of their arguments.

#include <torch/torch.h>

#include <string>

#include "sedmon/model_info.h"
#include "sedmon/status.h"

namespace sed::models {

constexpr int64_t kEvalChunk = 8192;  // rows per forward in evaluation

inline Status FromTorch(const c10::Error& e, const std::string& what) {
  return Status::Internal(what + ": " + e.what_without_backtrace());
}

struct Metrics {
  double loss = 0, accuracy = 0, balanced_accuracy = 0;
};

// Unweighted metrics of logits [N, 2] against labels [N], deciding SED when z1 > z0, and when
// z1 == z0 as `tie` says (the model's decision rule, sedmon/model_info.h DecidesSed).
Metrics Evaluate(const torch::Tensor& logits, const torch::Tensor& y, TieRule tie);

// The metric to maximise for early stopping: "loss", "balanced_accuracy", else accuracy.
double EarlyStopScore(const Metrics& m, const std::string& metric);

}  // namespace sed::models
