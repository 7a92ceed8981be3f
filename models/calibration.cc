// Calibration of a trained model's scores: temperature scaling and Platt scaling.
#include <cmath>

#include "metrics.h"
#include "sedmon/dataset.h"
#include "sedmon/model.h"

namespace sed::models {

StatusOr<double> FitTemperature(const TrainedModel& model, const Dataset& validation) {
  SED_RETURN_IF_ERROR(ValidateDataset(validation, "calibration set"));
  try {
    auto z = model.Logits(validation.x).to(torch::kFloat64);
    auto zy = z.gather(1, validation.y.unsqueeze(1)).squeeze(1);
    // NLL(beta = 1/T) is convex in beta; its derivative mean(E_p[z] - z_y) is increasing.
    auto derivative = [&](double beta) {
      auto p = torch::softmax(z * beta, 1);
      return ((p * z).sum(1) - zy).mean().item<double>();
    };
    double lo = std::log(1.0 / kMaxTemperature), hi = std::log(1.0 / kMinTemperature);
    if (derivative(std::exp(hi)) <= 0) return kMinTemperature;
    if (derivative(std::exp(lo)) >= 0) return kMaxTemperature;
    for (int k = 0; k < 100; ++k) {
      const double mid = 0.5 * (lo + hi);
      (derivative(std::exp(mid)) > 0 ? hi : lo) = mid;
    }
    return 1.0 / std::exp(0.5 * (lo + hi));
  } catch (const c10::Error& e) {
    return FromTorch(e, "fitting the temperature");
  }
}

StatusOr<PlattScaling> FitPlatt(const TrainedModel& model, const Dataset& validation) {
  SED_RETURN_IF_ERROR(ValidateDataset(validation, "calibration set"));
  try {
    auto z = model.Logits(validation.x).to(torch::kFloat64);
    auto d = (z.select(1, 1) - z.select(1, 0)).contiguous();
    auto y = validation.y.to(torch::kFloat64).contiguous();
    const int64_t n = d.size(0);
    const double* dp = d.data_ptr<double>();
    const double* yp = y.data_ptr<double>();
    constexpr double kRidge = 1e-6;  // keeps the optimum finite when validation is separable
    double a = 1.0, b = 0.0;
    auto objective = [&](double a_, double b_) {
      double f = 0;
      for (int64_t i = 0; i < n; ++i) {
        const double s = a_ * dp[i] + b_;
        // log(1 + e^s) - y s, computed stably
        f += (s > 0 ? s + std::log1p(std::exp(-s)) : std::log1p(std::exp(s))) - yp[i] * s;
      }
      return f / n + 0.5 * kRidge * (a_ * a_ + b_ * b_);
    };
    double f = objective(a, b);
    for (int it = 0; it < 100; ++it) {
      double ga = 0, gb = 0, haa = 0, hab = 0, hbb = 0;
      for (int64_t i = 0; i < n; ++i) {
        const double p = 1.0 / (1.0 + std::exp(-(a * dp[i] + b)));
        const double r = p - yp[i], w = p * (1 - p);
        ga += r * dp[i];
        gb += r;
        haa += w * dp[i] * dp[i];
        hab += w * dp[i];
        hbb += w;
      }
      ga = ga / n + kRidge * a;
      gb = gb / n + kRidge * b;
      haa = haa / n + kRidge;
      hab /= n;
      hbb = hbb / n + kRidge;
      const double det = haa * hbb - hab * hab;
      if (!(det > 0)) break;
      double sa = -(hbb * ga - hab * gb) / det, sb = -(haa * gb - hab * ga) / det;
      // Backtracking keeps every step a descent step.
      double step = 1.0, f_new = objective(a + sa, b + sb);
      while (f_new > f && step > 1e-8) {
        step *= 0.5;
        f_new = objective(a + step * sa, b + step * sb);
      }
      if (f_new > f) break;
      a += step * sa;
      b += step * sb;
      const bool done = std::fabs(f - f_new) < 1e-12;
      f = f_new;
      if (done) break;
    }
    if (!(a > 0) || !std::isfinite(a) || !std::isfinite(b)) {
      return Status::FailedPrecondition(
          "Platt scaling: the validation windows give a non-increasing or undefined fit (a = " +
          std::to_string(a) + "): the model's scores do not rank SED above engaged there");
    }
    return PlattScaling{a, b};
  } catch (const c10::Error& e) {
    return FromTorch(e, "fitting Platt scaling");
  }
}

}  // namespace sed::models
