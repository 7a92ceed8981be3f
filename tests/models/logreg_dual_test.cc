#include "logreg_dual.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

namespace sed::models {
namespace {

struct Problem {
  int64_t n = 0, dim = 0;
  std::vector<float> x;
  std::vector<int64_t> y;
  std::vector<double> cost;
};

// Two overlapping Gaussian classes, 1 in 5 positive, class-weighted costs as 'balanced' gives.
Problem MakeProblem(int64_t n, int64_t dim, double c, uint64_t seed) {
  Problem p;
  p.n = n;
  p.dim = dim;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, 1.0);
  int64_t positives = 0;
  for (int64_t i = 0; i < n; ++i) {
    const int64_t label = i % 5 == 0 ? 1 : 0;
    positives += label;
    p.y.push_back(label);
    for (int64_t k = 0; k < dim; ++k) {
      const double shift = label == 1 ? 0.8 / (1.0 + k) : 0.0;
      p.x.push_back(static_cast<float>(noise(rng) + shift + 0.3));
    }
  }
  const double w1 = n / (2.0 * positives), w0 = n / (2.0 * (n - positives));
  for (int64_t i = 0; i < n; ++i) p.cost.push_back(c * (p.y[i] == 1 ? w1 : w0));
  return p;
}

// Gradient of liblinear's primal |w|^2/2 + b^2/2 + sum_i cost_i logloss_i at (w, b), max |.|.
double PrimalGradientMax(const Problem& p, const LogRegDualResult& r) {
  std::vector<double> g(r.w);
  double gb = r.intercept;
  for (int64_t i = 0; i < p.n; ++i) {
    double z = r.intercept;
    for (int64_t k = 0; k < p.dim; ++k) z += r.w[k] * p.x[i * p.dim + k];
    const double resid = p.cost[i] * (1.0 / (1.0 + std::exp(-z)) - static_cast<double>(p.y[i]));
    for (int64_t k = 0; k < p.dim; ++k) g[k] += resid * p.x[i * p.dim + k];
    gb += resid;
  }
  double worst = std::fabs(gb);
  for (double v : g) worst = std::max(worst, std::fabs(v));
  return worst;
}

TEST(LogRegDualTest, ConvergesToThePrimalOptimum) {
  const Problem p = MakeProblem(/*n=*/600, /*dim=*/8, /*c=*/1.0, /*seed=*/3);
  LogRegDualOptions o;
  o.tol = 1e-8;
  const LogRegDualResult r = SolveLogRegDual(p.x.data(), p.n, p.dim, p.y.data(), p.cost.data(), o);
  EXPECT_TRUE(r.converged);
  EXPECT_LT(r.max_violation, 1e-8);
  EXPECT_LT(r.iterations, o.max_iter);
  // At the dual optimum, w = sum_i alpha_i y_i x_i solves the primal: its gradient vanishes.
  EXPECT_LT(PrimalGradientMax(p, r), 1e-5);
  EXPECT_GT(r.w[0], r.w[7]);  // the class shift is largest on the first feature
}

TEST(LogRegDualTest, TheOrderOfCoordinatesDoesNotMoveTheSolution) {
  const Problem p = MakeProblem(300, 5, 0.5, 9);
  LogRegDualOptions o;
  o.tol = 1e-9;
  const LogRegDualResult a = SolveLogRegDual(p.x.data(), p.n, p.dim, p.y.data(), p.cost.data(), o);
  o.seed = 77;
  const LogRegDualResult b = SolveLogRegDual(p.x.data(), p.n, p.dim, p.y.data(), p.cost.data(), o);
  for (int64_t k = 0; k < p.dim; ++k) EXPECT_NEAR(a.w[k], b.w[k], 1e-6);
  EXPECT_NEAR(a.intercept, b.intercept, 1e-6);
}

TEST(LogRegDualTest, StoppedEarlySaysSo) {
  const Problem p = MakeProblem(400, 6, 10.0, 4);
  LogRegDualOptions o;
  o.tol = 1e-12;
  o.max_iter = 2;
  const LogRegDualResult r = SolveLogRegDual(p.x.data(), p.n, p.dim, p.y.data(), p.cost.data(), o);
  EXPECT_FALSE(r.converged);
  EXPECT_EQ(r.iterations, 2);
  EXPECT_GT(r.max_violation, o.tol);
}

TEST(LogRegDualTest, OnlyTheInterceptCanFitAZeroDesign) {
  // Every x is 0: the intercept alone fits, at the optimum of its own penalised 1-d problem.
  Problem p = MakeProblem(200, 3, 1.0, 5);
  std::fill(p.x.begin(), p.x.end(), 0.0f);
  LogRegDualOptions o;
  o.tol = 1e-10;
  const LogRegDualResult one =
      SolveLogRegDual(p.x.data(), p.n, p.dim, p.y.data(), p.cost.data(), o);
  EXPECT_TRUE(one.converged);
  EXPECT_LT(PrimalGradientMax(p, one), 1e-6);
  // Balanced costs on a zero design: both classes weigh the same, so the optimum is b = 0.
  EXPECT_NEAR(one.intercept, 0.0, 1e-6);
  // 40 positives at cost 5 outweigh 160 negatives at cost 1: the intercept leans positive.
  for (double& c : p.cost) c = p.y[&c - p.cost.data()] == 1 ? 5.0 : 1.0;
  const LogRegDualResult skewed =
      SolveLogRegDual(p.x.data(), p.n, p.dim, p.y.data(), p.cost.data(), o);
  EXPECT_GT(skewed.intercept, 0.0);
  EXPECT_LT(PrimalGradientMax(p, skewed), 1e-6);
}

}  // namespace
}  // namespace sed::models
