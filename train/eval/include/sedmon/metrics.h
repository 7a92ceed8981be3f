#pragma once
// The paper's evaluation metrics (section 5.5). About 90% of the windows are "engaged", so accuracy
// and F1 are computed on balanced test sets: all minority-class windows plus as many majority-class
// windows drawn at random without replacement, averaged over `draws` draws. F1 is the macro average
// over both classes (what the paper's numbers match). AUC is computed on the full test set.
// Thread-safety: pure functions.

#include <cstdint>
#include <vector>

#include "sedmon/model_info.h"

namespace sed {

struct Confusion {
  double tn = 0, fp = 0, fn = 0, tp = 0;  // rows: truth engaged (tn, fp), truth SED (fn, tp)
  double total() const { return tn + fp + fn + tp; }
  double Accuracy() const;
  double MacroF1() const;
  double BalancedAccuracy() const;  // mean of the two recalls
  Confusion& operator+=(const Confusion& o);
};

// Confusion of the decisions DecidesSed(p, threshold, tie) against labels y (0/1).
Confusion ConfusionAt(const std::vector<float>& p, const std::vector<int8_t>& y, double threshold,
                      TieRule tie);

// Area under the ROC curve (Mann-Whitney U with ties counted half). NaN if a class is absent.
double RocAuc(const std::vector<float>& p, const std::vector<int8_t>& y);

struct RocPoint {
  double fpr, tpr, threshold;
};
// The ROC curve's corner points, from (0,0) to (1,1).
std::vector<RocPoint> RocCurve(const std::vector<float>& p, const std::vector<int8_t>& y);

struct BalancedResult {
  double accuracy = 0, f1 = 0;  // means over draws
  Confusion confusion;          // mean over draws
  int draws = 0;
  int64_t per_class = 0;  // windows of each class in every draw
};
// REQUIRES: both classes present (otherwise returns NaN metrics).
BalancedResult BalancedEvaluation(const std::vector<float>& p, const std::vector<int8_t>& y,
                                  double threshold, TieRule tie, int draws, uint64_t seed);

// Reliability of p(SED): equal-width bins over [0, 1].
struct ReliabilityBin {
  double lo, hi;
  int64_t count = 0;
  double mean_p = 0, frac_positive = 0;
};
struct Reliability {
  std::vector<ReliabilityBin> bins;
  double ece = 0;  // expected calibration error: sum_b (n_b / N) |frac_positive_b - mean_p_b|
};
Reliability ReliabilityDiagram(const std::vector<float>& p, const std::vector<int8_t>& y,
                               int num_bins = 10);

}  // namespace sed
