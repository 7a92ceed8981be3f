#pragma once
// L2-regularised logistic regression solved in the dual by coordinate descent, with a guarded
// Newton step per coordinate (Yu, Huang and Lin 2011, "Dual coordinate descent methods for
// logistic regression and maximum entropy models", Algorithm 5): the method of liblinear's
// L2R_LR_DUAL, which scikit-learn runs for LogisticRegression(solver='liblinear', dual=True).
// Objective, as liblinear's: min |w|^2/2 + |b|^2/2 + sum_i cost_i * logloss_i, the intercept
// being the weight of an extra feature of value `bias` and so penalised like the others.
// Pure: arrays in, weights out; no LibTorch. Thread-safety: no shared state.

#include <cstdint>
#include <vector>

namespace sed::models {

struct LogRegDualOptions {
  double tol = 1e-4;    // stop when every coordinate's projected gradient is below this
  int max_iter = 1000;  // passes over the data (liblinear's iterations)
  uint64_t seed = 1;    // the order of the coordinates in each pass
  double bias = 1.0;    // the value of the intercept's feature (scikit-learn intercept_scaling)
};

struct LogRegDualResult {
  std::vector<double> w;     // dim weights
  double intercept = 0;      // b * bias: what is added to w.x
  int iterations = 0;        // passes done
  bool converged = false;    // max_violation < tol before max_iter passes
  double max_violation = 0;  // the last pass's largest |projected gradient|
  int64_t newton_steps = 0;  // inner Newton iterations, all passes
};

// x: n rows of dim values, row-major. y[i]: 0 or 1. cost[i] > 0 (C times the class weight).
// REQUIRES: n >= 1, dim >= 1.
LogRegDualResult SolveLogRegDual(const float* x, int64_t n, int64_t dim, const int64_t* y,
                                 const double* cost, const LogRegDualOptions& options);

}  // namespace sed::models
