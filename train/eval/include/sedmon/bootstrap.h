#pragma once
// Bootstrap intervals for cross-validated scores, resampling interactions, not windows: the windows
// of one person are strongly correlated, so resampling windows would give intervals far too narrow
// for a study of 20-40 people. Each resample draws as many interactions as the test folds hold,
// with replacement; a window counts as often as its interaction was drawn. The metrics are pooled
// over all test windows (each interaction is tested exactly once in cross-validation):
//   auc                Mann-Whitney over every (SED, engaged) pair of the same stratum, ties half
//                      (cv's k-fold: the stratum is the fold, so scores of different fold models
//                      are never ranked against each other; one stratum: the pooled AUC);
//   balanced_accuracy  mean of the two recalls of the decisions;
//   f1                 macro F1 of the decisions with the engaged windows weighted down to as many
//                      as the SED ones: the expected value of the balanced test sets' F1.
// Several scorers (a model and its baselines) are resampled together, so the difference between
// two of them is paired: the same interactions in every resample. Intervals are the 2.5 and 97.5
// percentiles. With `replicate` (cv --seeds: the training seed each window was scored under), the
// seeds are resampled too, with replacement and independently of the interactions: a window
// counts (times its interaction was drawn) x (times its seed was drawn), so the interval holds
// the training randomness as well as the choice of people. Deterministic in the seed.
// Thread-safety: pure functions.

#include <array>
#include <cstdint>
#include <vector>

namespace sed {

struct Interval {
  double estimate = 0, lo = 0, hi = 0;  // the metric on the sample itself; the 95 % percentiles
};

enum BootstrapMetric { kAuc = 0, kBalancedAccuracy, kF1, kNumBootstrapMetrics };
extern const std::array<const char*, kNumBootstrapMetrics> kBootstrapMetricNames;

struct ScoredWindows {
  std::vector<int> group;      // the interaction of each window (any ids)
  std::vector<int> stratum;    // optional (empty: one stratum), ids 0..S-1: AUC pairs within one
  std::vector<int> replicate;  // optional (empty: one), ids 0..R-1: resampled beside the groups
  std::vector<int8_t> y;       // 0 / 1
  std::vector<std::vector<float>> score;       // [scorer][window]
  std::vector<std::vector<uint8_t>> decision;  // [scorer][window]: 1 = SED
};

struct BootstrapResult {
  int resamples = 0;
  // [scorer][metric]
  std::vector<std::array<Interval, kNumBootstrapMetrics>> metrics;
  // [scorer][metric]: scorer minus `reference` (the reference's own row is all zero).
  std::vector<std::array<Interval, kNumBootstrapMetrics>> difference;
};

// REQUIRES: every vector of `w` as long as w.y; resamples >= 1. A resample in which a class is
// absent gives NaN for AUC and is left out of that metric's percentiles.
BootstrapResult BootstrapIntervals(const ScoredWindows& w, int reference, int resamples,
                                   uint64_t seed);

// The pooled metrics of each scorer with window weights (exposed for tests).
std::array<double, kNumBootstrapMetrics> WeightedMetrics(const ScoredWindows& w, int scorer,
                                                         const std::vector<double>& weight);

}  // namespace sed
