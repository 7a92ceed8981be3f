#include "sedmon/model.h"

#include <malloc.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <random>

#include "networks.h"
#include "sedmon/dataset.h"

namespace sed::models {
namespace {

constexpr int64_t kEvalChunk = 8192;          // rows per forward in evaluation
constexpr int64_t kLrChunk = 16384;           // rows per float64 block of the LR objective
constexpr int64_t kLrCacheBytes = 1LL << 30;  // keep a float64 copy of X up to this size

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

Status FromTorch(const c10::Error& e, const std::string& what) {
  return Status::Internal(what + ": " + e.what_without_backtrace());
}

struct Metrics {
  double loss = 0, accuracy = 0, balanced_accuracy = 0;
};

// Unweighted metrics of logits [N, 2] against labels [N].
Metrics Evaluate(const torch::Tensor& logits, const torch::Tensor& y) {
  Metrics m;
  m.loss = torch::nn::functional::cross_entropy(logits, y).item<double>();
  // The decision rule of test, predict and the daemon (p >= threshold): SED when z1 >= z0, so an
  // exact tie counts as SED here too (argmax, Keras's rule, would call it engaged).
  auto pred = logits.select(1, 1).ge(logits.select(1, 0)).to(torch::kInt64);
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

// The metric to maximise for early stopping.
double Score(const Metrics& m, const std::string& metric) {
  if (metric == "loss") return -m.loss;
  if (metric == "balanced_accuracy") return m.balanced_accuracy;
  return m.accuracy;
}

nlohmann::json FitLogReg(SedNet& net, const HyperParams& hp, const Dataset& train) {
  const int64_t n = train.x.size(0);
  const int64_t dim = train.x.numel() / n;
  auto x32 = train.x.reshape({n, dim});
  auto y64 = train.y.to(torch::kFloat64);
  auto sw = BalancedClassWeights(train.y).to(torch::kFloat64).index_select(0, train.y) * hp.lr_c;
  const bool cache = n * dim * 8 <= kLrCacheBytes;
  std::vector<torch::Tensor> xs, ys, sws;
  for (int64_t s = 0; s < n; s += kLrChunk) {
    const int64_t len = std::min(kLrChunk, n - s);
    auto xc = x32.narrow(0, s, len);
    xs.push_back(cache ? xc.to(torch::kFloat64) : xc);
    ys.push_back(y64.narrow(0, s, len));
    sws.push_back(sw.narrow(0, s, len));
  }
  auto w = torch::zeros({dim}, torch::kFloat64).requires_grad_(true);
  auto b = torch::zeros({1}, torch::kFloat64).requires_grad_(true);
  const double inv_n = 1.0 / static_cast<double>(n);
  int64_t evals = 0;
  // F = (C * sum_i sw_i logloss_i + |w|^2 / 2) / N, gradient set by hand (no autograd graph).
  auto closure = [&]() -> torch::Tensor {
    torch::NoGradGuard no_grad;
    ++evals;
    auto gw = w.detach().clone();
    double loss = 0.5 * w.detach().dot(w.detach()).item<double>(), gb = 0;
    for (size_t k = 0; k < xs.size(); ++k) {
      auto xc = xs[k].scalar_type() == torch::kFloat64 ? xs[k] : xs[k].to(torch::kFloat64);
      auto z = torch::addmv(b.detach(), xc, w.detach());
      loss += (sws[k] * (torch::softplus(z) - ys[k] * z)).sum().item<double>();
      auto r = sws[k] * (torch::sigmoid(z) - ys[k]);
      gw.addmv_(xc.t(), r);
      gb += r.sum().item<double>();
    }
    w.mutable_grad() = gw * inv_n;
    b.mutable_grad() = torch::full({1}, gb * inv_n, torch::kFloat64);
    return torch::tensor(loss * inv_n, torch::kFloat64);
  };
  torch::optim::LBFGS opt({w, b}, torch::optim::LBFGSOptions(1.0)
                                      .max_iter(hp.lbfgs_max_iter)
                                      .max_eval(hp.lbfgs_max_iter * 5 / 4 + 20)
                                      .tolerance_grad(hp.lbfgs_tol)
                                      .tolerance_change(1e-15)
                                      .history_size(10)
                                      .line_search_fn("strong_wolfe"));
  const auto start = std::chrono::steady_clock::now();
  opt.step(closure);
  int64_t iterations = 0;
  for (auto& kv : opt.state()) {
    iterations = static_cast<torch::optim::LBFGSParamState&>(*kv.second).n_iter();
  }
  const double loss = closure().item<double>();
  const double grad_max =
      std::max(w.grad().abs().max().item<double>(), b.grad().abs().item<double>());
  const double grad_norm =
      std::sqrt(w.grad().pow(2).sum().item<double>() + b.grad().pow(2).item<double>());
  {
    torch::NoGradGuard no_grad;
    for (auto& p : net.named_parameters()) {
      p.value().copy_(p.key() == "lr_w" ? w.detach() : b.detach());
    }
  }
  return {{"solver", "lbfgs-strong-wolfe-float64"},
          {"iterations", iterations},
          {"function_evals", evals},
          {"loss", loss},
          {"objective", "(C*sum_i w_yi*logloss_i + |w|^2/2)/N"},
          {"grad_norm", grad_norm},
          {"grad_max_abs", grad_max},
          {"converged", grad_max <= hp.lbfgs_tol},
          {"seconds", Seconds(start)}};
}

nlohmann::json FitNetwork(SedNet& net, const HyperParams& hp, const Dataset& train,
                          const Dataset& validation, int max_epochs, const ProgressFn& progress) {
  const int64_t n = train.x.size(0);
  auto cw = hp.class_weights ? BalancedClassWeights(train.y) : torch::ones({2});
  std::mt19937_64 rng(hp.seed);
  std::vector<int64_t> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::vector<torch::Tensor> params = net.parameters();
  torch::optim::RMSprop opt(
      params,
      torch::optim::RMSpropOptions(hp.learning_rate).alpha(hp.rmsprop_alpha).eps(hp.rmsprop_eps));
  std::vector<torch::Tensor> best;
  double best_score = -INFINITY;
  int best_epoch = 0, wait = 0, epoch = 0;
  nlohmann::json epochs = nlohmann::json::array();
  for (epoch = 1; epoch <= max_epochs; ++epoch) {
    const auto start = std::chrono::steady_clock::now();
    net.train();
    std::shuffle(order.begin(), order.end(), rng);
    auto perm = torch::from_blob(order.data(), {n}, torch::kInt64);
    double loss_sum = 0;
    int64_t batches = 0;
    for (int64_t s = 0; s < n; s += hp.batch_size) {
      auto idx = perm.narrow(0, s, std::min<int64_t>(hp.batch_size, n - s));
      auto xb = train.x.index_select(0, idx), yb = train.y.index_select(0, idx);
      auto logp = torch::log_softmax(net.forward(xb), 1);
      auto nll = -logp.gather(1, yb.unsqueeze(1)).squeeze(1);
      auto loss = (cw.index_select(0, yb) * nll).mean();
      opt.zero_grad();
      loss.backward();
      opt.step();
      loss_sum += loss.item<double>();
      ++batches;
    }
    net.eval();
    Metrics m;
    {
      torch::NoGradGuard no_grad;
      std::vector<torch::Tensor> parts;
      const int64_t nv = validation.x.size(0);
      for (int64_t s = 0; s < nv; s += kEvalChunk) {
        parts.push_back(net.forward(validation.x.narrow(0, s, std::min(kEvalChunk, nv - s))));
      }
      m = Evaluate(torch::cat(parts), validation.y);
    }
    const double score = Score(m, hp.early_stop_metric);
    EpochReport r;
    r.epoch = epoch;
    r.max_epochs = max_epochs;
    r.train_loss = loss_sum / std::max<int64_t>(batches, 1);
    r.val_loss = m.loss;
    r.val_accuracy = m.accuracy;
    r.val_balanced_accuracy = m.balanced_accuracy;
    r.improved = score > best_score;
    if (r.improved) {
      best_score = score;
      best_epoch = epoch;
      wait = 0;
      best.clear();
      for (auto& p : params) best.push_back(p.detach().clone());
    } else {
      ++wait;
    }
    r.seconds = Seconds(start);
    epochs.push_back({{"epoch", r.epoch},
                      {"train_loss", r.train_loss},
                      {"val_loss", r.val_loss},
                      {"val_accuracy", r.val_accuracy},
                      {"val_balanced_accuracy", r.val_balanced_accuracy},
                      {"seconds", r.seconds},
                      {"improved", r.improved}});
    if (progress) progress(r);
    if (!r.improved && wait >= hp.patience) break;
  }
  const int stopped = std::min(epoch, max_epochs);
  if (hp.restore_best_weights) {
    torch::NoGradGuard no_grad;
    for (size_t k = 0; k < params.size(); ++k) params[k].copy_(best[k]);
  }
  net.eval();
  // Keras's EarlyStopping keeps the weights of the epoch it stopped at unless told to restore.
  return {{"epochs", epochs},
          {"best_epoch", best_epoch},
          {"stopped_epoch", stopped},
          {"kept_epoch", hp.restore_best_weights ? best_epoch : stopped},
          {"early_stop_metric", hp.early_stop_metric},
          {"best_metric", hp.early_stop_metric == "loss" ? -best_score : best_score},
          {"restored_best_weights", hp.restore_best_weights}};
}

}  // namespace

Status ValidateDataset(const Dataset& d, const char* what) {
  const std::string name(what);
  if (!d.x.defined() || !d.y.defined()) return Status::InvalidArgument(name + ": x or y is empty");
  if (d.x.dim() != 3) {
    return Status::InvalidArgument(name + ": x must be [N, T, F], got " +
                                   std::to_string(d.x.dim()) + " dimensions");
  }
  if (d.x.scalar_type() != torch::kFloat32)
    return Status::InvalidArgument(name + ": x must be float32");
  if (d.y.dim() != 1 || d.y.size(0) != d.x.size(0)) {
    return Status::InvalidArgument(name +
                                   ": y must be [N] with N = " + std::to_string(d.x.size(0)));
  }
  if (d.y.scalar_type() != torch::kInt64)
    return Status::InvalidArgument(name + ": y must be int64");
  if (d.x.size(0) == 0) return Status::InvalidArgument(name + ": no windows");
  if (d.x.size(1) < 1 || d.x.size(2) < 1)
    return Status::InvalidArgument(name + ": T and F must be >= 1");
  if (d.y.lt(0).logical_or(d.y.gt(1)).any().item<bool>()) {
    return Status::InvalidArgument(name + ": labels must be 0 or 1");
  }
  if (torch::isnan(d.x).any().item<bool>() || torch::isinf(d.x).any().item<bool>()) {
    return Status::InvalidArgument(name + ": x holds NaN or infinity (impute before training)");
  }
  return Status::Ok();
}

void TuneAllocatorForTraining() {
  mallopt(M_MMAP_THRESHOLD, 256 << 20);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
}

torch::Tensor BalancedClassWeights(const torch::Tensor& y) {
  const double n = static_cast<double>(y.size(0));
  auto counts = torch::bincount(y, /*weights=*/{}, /*minlength=*/2).to(torch::kFloat64);
  auto w = (n / (2.0 * counts.clamp_min(1.0))).to(torch::kFloat32);
  return w;
}

StatusOr<TrainedModel> TrainedModel::Create(ModelKind kind, const HyperParams& hp,
                                            int window_blocks, int features) {
  SED_RETURN_IF_ERROR(hp.Validate());
  if (window_blocks < 1 || features < 1) {
    return Status::InvalidArgument("window_blocks and features must be >= 1");
  }
  try {
    torch::manual_seed(hp.seed);
    TrainedModel m;
    m.kind_ = kind;
    m.window_blocks_ = window_blocks;
    m.features_ = features;
    m.hp_ = hp;
    m.net_ = MakeNet(kind, hp, window_blocks, features);
    m.net_->eval();
    return m;
  } catch (const c10::Error& e) {
    return FromTorch(e, std::string("creating a ") + ModelKindName(kind) + " model");
  }
}

torch::Tensor TrainedModel::Logits(const torch::Tensor& x) const {
  TORCH_CHECK(x.dim() == 3 && x.size(1) == window_blocks_ && x.size(2) == features_,
              "windows must be [N, ", window_blocks_, ", ", features_, "], got ", x.sizes());
  torch::NoGradGuard no_grad;
  net_->eval();
  auto xf = x.to(torch::kFloat32);
  const int64_t n = xf.size(0);
  if (n == 0) return torch::zeros({0, 2});
  std::vector<torch::Tensor> parts;
  for (int64_t s = 0; s < n; s += kEvalChunk) {
    parts.push_back(net_->forward(xf.narrow(0, s, std::min(kEvalChunk, n - s))));
  }
  return torch::cat(parts);
}

torch::Tensor TrainedModel::PredictProba(const torch::Tensor& x) const {
  auto z = Logits(x);
  auto d = z.select(1, 1) - z.select(1, 0);
  return torch::sigmoid(d * calib_a_ + calib_b_).contiguous();
}

StatusOr<torch::Tensor> TrainedModel::TryPredictProba(const torch::Tensor& x) const {
  try {
    return PredictProba(x);
  } catch (const c10::Error& e) {
    return FromTorch(e, "predicting");
  }
}

std::vector<std::pair<std::string, torch::Tensor>> TrainedModel::NamedParameters() const {
  std::vector<std::pair<std::string, torch::Tensor>> out;
  for (const auto& p : net_->named_parameters(/*recurse=*/true)) {
    std::string name = p.key();
    std::replace(name.begin(), name.end(), '.', '_');
    out.emplace_back(name, p.value().detach().to(torch::kFloat32).clone());
  }
  return out;
}

StatusOr<TrainedModel> Train(ModelKind kind, const HyperParams& hp, const Dataset& train,
                             const Dataset& validation, const ProgressFn& progress) {
  SED_RETURN_IF_ERROR(hp.Validate());
  SED_RETURN_IF_ERROR(ValidateDataset(train, "training set"));
  const bool network = kind != ModelKind::kLogReg;
  if (network) {
    SED_RETURN_IF_ERROR(ValidateDataset(validation, "validation set"));
    if (validation.x.size(1) != train.x.size(1) || validation.x.size(2) != train.x.size(2)) {
      return Status::InvalidArgument("validation windows are not shaped like the training windows");
    }
  }
  try {
    torch::set_num_threads(hp.threads);
    SED_ASSIGN_OR_RETURN(TrainedModel m,
                         TrainedModel::Create(kind, hp, train.x.size(1), train.x.size(2)));
    torch::manual_seed(hp.seed);
    auto x = train.x.contiguous();
    if (network) {
      m.history_ = FitNetwork(*m.net_, hp, {x, train.y}, validation, hp.max_epochs, progress);
    } else {
      m.history_ = FitLogReg(*m.net_, hp, {x, train.y});
    }
    m.net_->eval();
    return m;
  } catch (const c10::Error& e) {
    return FromTorch(e, std::string("training ") + ModelKindName(kind));
  }
}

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
