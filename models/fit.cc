// The two fits (L-BFGS logistic regression, RMSprop networks with early stopping), Train and the
// dataset checks they share with calibration.cc.
#include <malloc.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <numeric>
#include <random>

#include "logreg_dual.h"
#include "metrics.h"
#include "networks.h"
#include "sedmon/dataset.h"
#include "sedmon/model.h"

namespace sed::models {
namespace {

constexpr int64_t kLrChunk = 16384;           // rows per float64 block of the LR objective
constexpr int64_t kLrCacheBytes = 1LL << 30;  // keep a float64 copy of X up to this size

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

// C times sample i's class weight, float64 (both solvers; --no-class-weights gives C for all).
torch::Tensor SampleCosts(const HyperParams& hp, const torch::Tensor& y) {
  auto cw = hp.class_weights ? BalancedClassWeights(y) : torch::ones({2});
  return cw.to(torch::kFloat64).index_select(0, y) * hp.lr_c;
}

// liblinear's objective by dual coordinate descent. Beside the dual's own stopping figure, the
// primal gradient's max |.| / N of the objective it solves, comparable with the L-BFGS report.
nlohmann::json FitLogRegDual(SedNet& net, const HyperParams& hp, const Dataset& train) {
  const int64_t n = train.x.size(0);
  const int64_t dim = train.x.numel() / n;
  auto x32 = train.x.reshape({n, dim}).contiguous();
  auto y = train.y.contiguous();
  auto cost = SampleCosts(hp, train.y).contiguous();
  LogRegDualOptions o;
  o.tol = hp.liblinear_tol;
  o.max_iter = hp.liblinear_max_iter;
  o.seed = hp.seed;
  const auto start = std::chrono::steady_clock::now();
  const LogRegDualResult r = SolveLogRegDual(x32.data_ptr<float>(), n, dim, y.data_ptr<int64_t>(),
                                             cost.data_ptr<double>(), o);
  const double seconds = Seconds(start);
  torch::NoGradGuard no_grad;
  auto w = torch::from_blob(const_cast<double*>(r.w.data()), {dim}, torch::kFloat64).clone();
  const double b = r.intercept;
  auto x64 = x32.to(torch::kFloat64);  // one float64 copy for the loss and the gradient
  auto z = torch::addmv(torch::full({1}, b, torch::kFloat64), x64, w);
  auto y64 = train.y.to(torch::kFloat64);
  auto resid = cost * (torch::sigmoid(z) - y64);
  const double inv_n = 1.0 / static_cast<double>(n);
  auto gw = (w + torch::mv(x64.t(), resid)) * inv_n;
  const double gb = (b + resid.sum().item<double>()) * inv_n;  // bias feature 1: b is its weight
  const double loss = (0.5 * (w.dot(w).item<double>() + b * b) +
                       (cost * (torch::softplus(z) - y64 * z)).sum().item<double>()) *
                      inv_n;
  for (auto& p : net.named_parameters()) {
    p.value().copy_(p.key() == "lr_w" ? w.to(p.value().scalar_type())
                                      : torch::full({1}, b, p.value().scalar_type()));
  }
  return {{"solver", "liblinear-dual-cd"},
          {"iterations", r.iterations},
          {"newton_steps", r.newton_steps},
          {"loss", loss},
          {"objective", "(C*sum_i w_yi*logloss_i + (|w|^2 + b^2)/2)/N"},
          {"dual_max_violation", r.max_violation},
          {"tolerance", hp.liblinear_tol},
          {"grad_max_abs", std::max(gw.abs().max().item<double>(), std::fabs(gb))},
          {"converged", r.converged},
          {"seconds", seconds}};
}

nlohmann::json FitLogReg(SedNet& net, const HyperParams& hp, const Dataset& train) {
  if (hp.lr_solver == "liblinear") return FitLogRegDual(net, hp, train);
  const int64_t n = train.x.size(0);
  const int64_t dim = train.x.numel() / n;
  auto x32 = train.x.reshape({n, dim});
  auto y64 = train.y.to(torch::kFloat64);
  auto sw = SampleCosts(hp, train.y);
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
          {"tolerance", hp.lbfgs_tol},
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
      m = Evaluate(torch::cat(parts), validation.y, TieRuleOf(hp));
    }
    const double score = EarlyStopScore(m, hp.early_stop_metric);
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

}  // namespace sed::models
