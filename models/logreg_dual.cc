#include "logreg_dual.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <random>

namespace sed::models {
namespace {

constexpr int kMaxInnerNewton = 100;  // Newton steps per coordinate (liblinear's max_inner_iter)
constexpr double kNewtonShrink =
    0.1;  // a step that leaves (0, C) shrinks z instead (the paper's xi)

double Dot(const double* w, const float* x, int64_t dim) {
  double s = 0;
  for (int64_t k = 0; k < dim; ++k) s += w[k] * static_cast<double>(x[k]);
  return s;
}

}  // namespace

LogRegDualResult SolveLogRegDual(const float* x, int64_t n, int64_t dim, const int64_t* y,
                                 const double* cost, const LogRegDualOptions& o) {
  LogRegDualResult r;
  std::vector<double> w(static_cast<size_t>(dim) + 1, 0.0);  // the last: the intercept's weight
  // alpha[2i] is the dual variable, alpha[2i+1] = C_i - alpha[2i], kept apart so that neither
  // loses precision near a bound (liblinear's layout).
  std::vector<double> alpha(2 * static_cast<size_t>(n)), xsq(static_cast<size_t>(n));
  std::vector<int64_t> order(static_cast<size_t>(n));
  for (int64_t i = 0; i < n; ++i) {
    const float* xi = x + i * dim;
    const double c = cost[i], yi = y[i] == 1 ? 1.0 : -1.0;
    alpha[2 * i] = std::min(0.001 * c, 1e-8);
    alpha[2 * i + 1] = c - alpha[2 * i];
    double s = o.bias * o.bias;
    for (int64_t k = 0; k < dim; ++k) s += static_cast<double>(xi[k]) * xi[k];
    xsq[i] = s;
    const double step = yi * alpha[2 * i];
    for (int64_t k = 0; k < dim; ++k) w[k] += step * xi[k];
    w[dim] += step * o.bias;
    order[i] = i;
  }
  std::mt19937_64 rng(o.seed);
  double inner_eps = 1e-2;
  const double inner_eps_min = std::min(1e-8, o.tol);
  while (r.iterations < o.max_iter) {
    std::shuffle(order.begin(), order.end(), rng);
    int64_t newton = 0;
    double worst = 0;
    for (const int64_t i : order) {
      const float* xi = x + i * dim;
      const double yi = y[i] == 1 ? 1.0 : -1.0, c = cost[i];
      const double a = xsq[i], b = yi * (Dot(w.data(), xi, dim) + w[dim] * o.bias);
      // Minimise g(z) = z log z + (C - z) log(C - z) + a/2 (z - z0)^2 + sign b (z - z0) over the
      // variable (alpha or C - alpha) whose move is the smaller one.
      int64_t i1 = 2 * i, i2 = 2 * i + 1;
      double sign = 1;
      if (0.5 * a * (alpha[i2] - alpha[i1]) + b < 0) {
        std::swap(i1, i2);
        sign = -1;
      }
      const double z0 = alpha[i1];
      double z = z0;
      if (c - z < 0.5 * c) z *= 0.1;
      double gp = a * (z - z0) + sign * b + std::log(z / (c - z));
      worst = std::max(worst, std::fabs(gp));
      int inner = 0;
      while (inner <= kMaxInnerNewton && std::fabs(gp) >= inner_eps) {
        const double gpp = a + c / (c - z) / z;
        const double next = z - gp / gpp;
        z = next <= 0 ? z * kNewtonShrink : next;
        gp = a * (z - z0) + sign * b + std::log(z / (c - z));
        ++inner;
      }
      newton += inner;
      if (inner > 0) {
        alpha[i1] = z;
        alpha[i2] = c - z;
        const double step = sign * (z - z0) * yi;
        for (int64_t k = 0; k < dim; ++k) w[k] += step * xi[k];
        w[dim] += step * o.bias;
      }
    }
    ++r.iterations;
    r.newton_steps += newton;
    r.max_violation = worst;
    if (worst < o.tol) {
      r.converged = true;
      break;
    }
    // Few Newton steps in this pass: the inner problems are nearly solved, ask for more precision.
    if (newton <= n / 10) inner_eps = std::max(inner_eps_min, 0.1 * inner_eps);
  }
  r.intercept = w[dim] * o.bias;
  w.resize(static_cast<size_t>(dim));
  r.w = std::move(w);
  return r;
}

}  // namespace sed::models
