#pragma once
// Reading an exported sedmon model (written by models/torchscript_export.h, `train_sed fit`): a
// TorchScript module with the extra file metadata.json. This is the runtime side, used by the
// daemon and offline prediction without any training code.
//   forward(x [B, T, 96] float, NaN where missing) -> p(SED) [B]
// Thread-safety: a LoadedModel serves one thread at a time.

#include <torch/script.h>

#include <nlohmann/json.hpp>
#include <string>

#include "infer/status.h"

namespace sed {

constexpr char kParamNaming[] = "sed-models-v1";   // parameter names, docs/models.md
constexpr char kMetadataFile[] = "metadata.json";  // TorchScript extra file

struct LoadedModel {
  torch::jit::Module module;
  nlohmann::json metadata;
};

// NotFound for a missing file; InvalidArgument for a file that is not a sedmon TorchScript model.
StatusOr<LoadedModel> LoadTorchScript(const std::string& path);

// raw_windows [B, T, F] (NaN where missing) -> p(SED) [B] float32.
StatusOr<torch::Tensor> RunTorchScript(LoadedModel& model, const torch::Tensor& raw_windows);

}  // namespace sed
