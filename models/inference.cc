// The trained model in memory: its creation, forward pass, calibrated probabilities and
// parameters.
#include <algorithm>

#include "metrics.h"
#include "networks.h"
#include "sedmon/model.h"

namespace sed::models {

StatusOr<TrainedModel> TrainedModel::Create(ModelKind kind, const HyperParams& hp,
                                            int window_blocks, int features) {
  SED_RETURN_IF_ERROR(hp.Validate());
  if (window_blocks < 1 || features < 1) {
    return Status::InvalidArgument("window_blocks and features must be >= 1");
  }
  if (kind == ModelKind::kGru && hp.rnn_bias == "single" && hp.gru_reset_after) {
    // Keras's GRU with reset_after=True has two bias vectors too: single names no Keras layer.
    return Status::InvalidArgument(
        "rnn_bias single: a GRU with the reset gate after W_hh (gru_reset_after true) has two "
        "bias vectors in Keras as well; use gru_reset_after false (Keras 2.2) or rnn_bias double");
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

torch::Tensor TrainedModel::LastHidden(const torch::Tensor& x) const {
  TORCH_CHECK(x.dim() == 3 && x.size(1) == window_blocks_ && x.size(2) == features_,
              "windows must be [N, ", window_blocks_, ", ", features_, "], got ", x.sizes());
  if (kind_ == ModelKind::kLogReg) return {};
  torch::NoGradGuard no_grad;
  net_->eval();
  auto xf = x.to(torch::kFloat32);
  const int64_t n = xf.size(0);
  std::vector<torch::Tensor> parts;
  for (int64_t s = 0; s < n; s += kEvalChunk) {
    parts.push_back(net_->last_hidden(xf.narrow(0, s, std::min(kEvalChunk, n - s))));
  }
  if (parts.empty()) return torch::zeros({0, hp_.hidden2});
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

}  // namespace sed::models
