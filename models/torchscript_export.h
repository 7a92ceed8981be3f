#pragma once
// A trained model as a self-contained TorchScript file that C++ torch::jit::load and Python
// torch.jit.load (same LibTorch version) both run:
//   forward(x [B, T, F] float, NaN where missing) -> p(SED) [B]
// It imputes NaN with the training mean, z-scores with the training mean and stddev, runs the model
// and returns softmax(logits / temperature)[:, 1]. `logits(x)` takes normalised windows -> [B, 2].
// Weights are the module's parameters under the flat names of models/networks.h ("Parameter naming
// v1" in docs/models.md); norm_mean, norm_std [F] and temperature [] are buffers. The extra file
// metadata.json holds the caller's metadata plus the reserved keys kind, hyper_params,
// window_blocks, features, temperature, param_naming, parameters (name -> shape), sedmon_version.
// Thread-safety: Export/Load are independent per call; a LoadedModel serves one thread at a time.

#include <torch/script.h>
#include <torch/torch.h>

#include <nlohmann/json.hpp>
#include <string>

#include "infer/model_file.h"
#include "infer/normalizer.h"
#include "infer/status.h"
#include "models/model.h"

namespace sed::models {

using sed::kMetadataFile;
using sed::kParamNaming;

// The module's buffers norm_mean and norm_std: sed::Normalizer's float32 statistics as tensors (its
// forward repeats Normalizer::Apply's float operations on them).
struct Normalizer {
  torch::Tensor mean;    // [F] float32, finite
  torch::Tensor stddev;  // [F] float32, finite and > 0
};
Normalizer ToTorch(const sed::Normalizer& normalizer);

// The TorchScript source of `model`'s methods (exposed for the docs and tests).
std::string TorchScriptSource(const TrainedModel& model);

// Builds the module in memory (no I/O).
StatusOr<torch::jit::Module> BuildTorchScript(const TrainedModel& model, const Normalizer& norm);

// Writes atomically (infer/atomic_file.h: a temporary beside `path`, fsync, rename, fsync of the
// folder). On error the previous file at `path` is left intact and the message names the path and
// the OS error.
// REQUIRES: metadata is a JSON object (or null).
Status ExportTorchScript(const TrainedModel& model, const Normalizer& norm,
                         const nlohmann::json& metadata, const std::string& path);

// Loading and running a file is the runtime's job (infer/model_file.h); the names are kept here.
using sed::LoadedModel;
using sed::LoadTorchScript;
using sed::RunTorchScript;

}  // namespace sed::models
