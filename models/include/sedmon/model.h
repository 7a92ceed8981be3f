#pragma once
// Training of the paper's four classifiers, their calibration, and the trained model in memory.
//
// Train() receives windows already imputed and normalised by the feature pipeline (no NaN):
//   lr:       L2 logistic regression, scikit-learn's objective C * sum_i w_{y_i} logloss_i +
//   |w|^2/2
//             (intercept not penalised), solved by L-BFGS (strong Wolfe) in float64 to convergence;
//   networks: RMSprop (Keras defaults), class-weighted cross entropy (Keras semantics: mean over
//   the
//             batch of w_{y_i} * nll_i), shuffled mini-batches, early stopping on the validation
//             metric with `patience`, the best epoch's weights restored.
// Results are identical for the same seed, data and thread count.
// Thread-safety: Train() sets torch's global seed and thread count: do not train concurrently in
// one process. A TrainedModel may be used for inference from one thread at a time; copies share the
// weights.

// Declarations only: at::Tensor is forward-declared, so that callers that do not touch tensors
// (train_sed's command line, the reports) compile without LibTorch's headers.
#include <ATen/core/ATen_fwd.h>

#include <cmath>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>

#include "sedmon/hyper_params.h"
#include "sedmon/model_info.h"
#include "sedmon/status.h"

namespace sed::models {

class SedNet;

// Windows and labels as tensors (sedmon/dataset.h, which needs LibTorch); here only by reference.
struct Dataset;

// Checks shapes, dtypes, labels and NaN; `what` names the dataset in the message.
Status ValidateDataset(const Dataset& d, const char* what);

// HyperParams::tie_rule as the decision rule (Validate() has checked its name).
inline TieRule TieRuleOf(const HyperParams& hp) {
  return hp.tie_rule == "engaged" ? TieRule::kEngaged : TieRule::kSed;
}

struct EpochReport {
  int epoch = 0;  // 1-based
  double train_loss = 0, val_loss = 0, val_accuracy = 0, val_balanced_accuracy = 0, seconds = 0;
  bool improved = false;
  int max_epochs = 0;
};
using ProgressFn = std::function<void(const EpochReport&)>;

class TrainedModel {
 public:
  TrainedModel() = default;  // empty: holds no network until assigned from Create or Train
  // A freshly initialised, untrained model (seeded by hp.seed) in evaluation mode.
  static StatusOr<TrainedModel> Create(ModelKind kind, const HyperParams& hp, int window_blocks,
                                       int features);

  ModelKind kind() const { return kind_; }
  int window_blocks() const { return window_blocks_; }
  int features() const { return features_; }
  const HyperParams& params() const { return hp_; }
  // lr: {"iterations", "grad_norm", "loss", "converged", ...}; networks: {"epochs": [...],
  // "best_epoch", "stopped_epoch", "best_metric"}.
  const nlohmann::json& history() const { return history_; }
  // Calibration: p(SED) = sigmoid(calib_a * (z_SED - z_engaged) + calib_b) from the logits z.
  // Temperature scaling is calib_a = 1 / T, calib_b = 0; Platt scaling fits both. The decision
  // threshold sigmoid(calib_b) is where the uncalibrated classes tie, so calibrating never changes
  // a decision, only the confidence reported with it.
  double temperature() const { return 1.0 / calib_a_; }
  void set_temperature(double t) {
    calib_a_ = 1.0 / t;
    calib_b_ = 0.0;
  }
  void set_platt(double a, double b) {
    calib_a_ = a;
    calib_b_ = b;
  }
  double calib_a() const { return calib_a_; }
  double calib_b() const { return calib_b_; }
  double decision_threshold() const { return 1.0 / (1.0 + std::exp(-calib_b_)); }
  TieRule tie_rule() const { return TieRuleOf(hp_); }

  // [N, T, F] -> [N, 2] logits, evaluation mode, no gradient, in chunks. Throws c10::Error on a bad
  // shape (use the Status variants below across library boundaries).
  at::Tensor Logits(const at::Tensor& x) const;
  // [N, T, F] -> [N, hidden2]: the last hidden layer's outputs (what the output layer, or with the
  // relu2 head the softmax, reads), evaluation mode, in chunks. Undefined tensor for lr.
  at::Tensor LastHidden(const at::Tensor& x) const;
  // [N] calibrated p(SED) = sigmoid(calib_a * (z1 - z0) + calib_b).
  at::Tensor PredictProba(const at::Tensor& x) const;
  StatusOr<at::Tensor> TryPredictProba(const at::Tensor& x) const;

  // The parameters by their flat export names (networks.h), detached, float32.
  std::vector<std::pair<std::string, at::Tensor>> NamedParameters() const;
  SedNet& net() const { return *net_; }

 private:
  friend StatusOr<TrainedModel> Train(ModelKind, const HyperParams&, const Dataset&, const Dataset&,
                                      const ProgressFn&);

  ModelKind kind_ = ModelKind::kLogReg;
  int window_blocks_ = 0, features_ = 0;
  HyperParams hp_;
  double calib_a_ = 1.0, calib_b_ = 0.0;
  nlohmann::json history_ = nlohmann::json::object();
  std::shared_ptr<SedNet> net_;
};

// REQUIRES for networks: a non-empty validation set of the same window shape (used for early
// stopping); lr ignores it. `progress` may be empty.
StatusOr<TrainedModel> Train(ModelKind kind, const HyperParams& hp, const Dataset& train,
                             const Dataset& validation, const ProgressFn& progress = {});

// The T > 0 minimising the mean NLL of softmax(logits / T) on `validation` (unweighted: the
// calibrated p(SED) is a probability under the data's own class frequencies). Clamped to
// [kMinTemperature, kMaxTemperature]. Does not modify the model: call set_temperature.
constexpr double kMinTemperature = 1e-2;
constexpr double kMaxTemperature = 1e2;
StatusOr<double> FitTemperature(const TrainedModel& model, const Dataset& validation);

// Platt scaling: the (a, b) minimising the mean NLL of sigmoid(a * (z1 - z0) + b) on `validation`
// (Newton's method in float64, a tiny L2 on a and b for separable data). Unlike a temperature it
// also removes the shift towards SED that class-weighted training gives the scores, so p(SED)
// matches the observed frequency. Does not modify the model: call set_platt.
struct PlattScaling {
  double a = 1.0, b = 0.0;
};
StatusOr<PlattScaling> FitPlatt(const TrainedModel& model, const Dataset& validation);

// Opt-in, process-wide: keeps glibc from returning large freed blocks to the OS after every batch
// (mmap threshold 256 MiB, trim threshold 1 GiB). Measured: LSTM epoch at batch 1024 on 100k
// windows 116 -> 29 us/window. Call once from main() before training; costs resident memory.
void TuneAllocatorForTraining();

// Class weights 'balanced' (N / (2 N_c)) from labels [N]; [1, 1] when disabled. float32 [2].
at::Tensor BalancedClassWeights(const at::Tensor& y);

}  // namespace sed::models
