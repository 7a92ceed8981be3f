#include "infer/scorer.h"

#include <torch/script.h>

#include <limits>
#include <vector>

namespace sed {
namespace {

constexpr int kWarmupCalls = 3;

}  // namespace

StatusOr<float> TorchScriptScorer::Score(const float* window) {
  std::lock_guard<std::mutex> lock(mu_);
  const int64_t blocks = model_.spec.blocks();
  // from_blob does not copy; the tensor lives only for this call, while window is valid.
  torch::Tensor x = torch::from_blob(const_cast<float*>(window), {1, blocks, kNumBlockFeatures},
                                     torch::TensorOptions().dtype(torch::kFloat32));
  SED_ASSIGN_OR_RETURN(torch::Tensor p, model_.Predict(x));
  if (p.numel() != 1) {
    return Status::Internal("model returned " + std::to_string(p.numel()) + " values for 1 window");
  }
  return p.to(torch::kFloat32).item<float>();
}

StatusOr<std::shared_ptr<const ServedModel>> LoadServedModel(const std::string& path) {
  SED_ASSIGN_OR_RETURN(ServingModel loaded, LoadServingModel(path));
  auto served = std::make_shared<ServedModel>();
  served->id = loaded.id;
  served->kind = loaded.kind;
  served->path = path;
  served->spec = loaded.spec;
  served->threshold = loaded.threshold;
  served->scorer = std::make_shared<TorchScriptScorer>(std::move(loaded));
  // TorchScript's profiling executor optimises a graph over its first calls (the first costs
  // ~100 ms here); pay that at load time, not on a robot's first decision. A model that cannot
  // score an all-missing window is refused here rather than on every decision.
  const std::vector<float> empty(static_cast<size_t>(served->spec.blocks()) * kNumBlockFeatures,
                                 std::numeric_limits<float>::quiet_NaN());
  for (int i = 0; i < kWarmupCalls; ++i) {
    StatusOr<float> p = served->scorer->Score(empty.data());
    if (!p.ok()) return p.status().WithContext(path + ": scoring a test window");
  }
  return std::shared_ptr<const ServedModel>(std::move(served));
}

}  // namespace sed
