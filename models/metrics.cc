#include "metrics.h"

namespace sed::models {

Metrics Evaluate(const torch::Tensor& logits, const torch::Tensor& y, TieRule tie) {
  Metrics m;
  m.loss = torch::nn::functional::cross_entropy(logits, y).item<double>();
  // The decision rule of test, predict and the daemon: p = threshold exactly where z1 == z0.
  const torch::Tensor z1 = logits.select(1, 1), z0 = logits.select(1, 0);
  auto pred = (tie == TieRule::kSed ? z1.ge(z0) : z1.gt(z0)).to(torch::kInt64);
  auto hit = pred.eq(y);
  m.accuracy = hit.to(torch::kFloat64).mean().item<double>();
  double recall_sum = 0;
  int classes = 0;
  for (int c = 0; c < 2; ++c) {
    auto mask = y.eq(c);
    const int64_t n = mask.sum().item<int64_t>();
    if (n == 0) continue;
    recall_sum += static_cast<double>(hit.logical_and(mask).sum().item<int64_t>()) / n;
    ++classes;
  }
  m.balanced_accuracy = classes ? recall_sum / classes : 0.0;
  return m;
}

double EarlyStopScore(const Metrics& m, const std::string& metric) {
  if (metric == "loss") return -m.loss;
  if (metric == "balanced_accuracy") return m.balanced_accuracy;
  return m.accuracy;
}

}  // namespace sed::models
