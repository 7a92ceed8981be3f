#include "sedmon/torchscript_scorer.h"

#include <torch/script.h>

#include <string>
#include <vector>

namespace sed {

StatusOr<float> TorchScriptScorer::Score(const float* window, int64_t /*first_block*/,
                                         ScorerState* /*state*/) {
  std::lock_guard<std::mutex> lock(mu_);
  const int64_t blocks = model_.info.spec.blocks();
  // from_blob does not copy; the tensor lives only for this call, while window is valid.
  torch::Tensor x = torch::from_blob(const_cast<float*>(window), {1, blocks, kNumBlockFeatures},
                                     torch::TensorOptions().dtype(torch::kFloat32));
  SED_ASSIGN_OR_RETURN(torch::Tensor p, model_.Predict(x));
  if (p.numel() != 1) {
    return Status::Internal("model returned " + std::to_string(p.numel()) + " values for 1 window");
  }
  return p.to(torch::kFloat32).item<float>();
}

ModelTensors ReadModelTensors(const torch::jit::Module& module) {
  ModelTensors out;
  for (const auto& a : module.named_attributes(/*recurse=*/false)) {
    ModelTensor t;
    if (!a.value.isTensor()) {
      t.is_tensor = false;
    } else {
      const torch::Tensor v = a.value.toTensor().detach().contiguous();
      t.dtype = v.scalar_type() == torch::kFloat32 ? "float32"
                                                   : std::string(c10::toString(v.scalar_type()));
      t.shape = v.sizes().vec();
      if (v.scalar_type() == torch::kFloat32) {
        t.data.assign(v.data_ptr<float>(), v.data_ptr<float>() + v.numel());
      }
    }
    out.attributes.emplace(a.name, std::move(t));
  }
  for (const auto& p : module.named_parameters(/*recurse=*/true)) out.parameters.push_back(p.name);
  return out;
}

StatusOr<std::unique_ptr<FastScorer>> CreateFastScorer(const ModelFile& model) {
  try {
    return FastScorer::Create(model.info, ReadModelTensors(model.module));
  } catch (const c10::Error& e) {
    return Status::InvalidArgument("fast path: cannot read the module's tensors: " +
                                   std::string(e.what_without_backtrace()));
  }
}

}  // namespace sed
