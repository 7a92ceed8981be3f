#pragma once
// A trained model as a self-contained TorchScript file that C++ torch::jit::load and Python
// torch.jit.load (same LibTorch version) both run:
//   forward(x [B, T, F] float, NaN where missing) -> p(SED) [B]
// It imputes NaN with the training mean, z-scores with the training mean and stddev, runs the model
// and returns softmax(logits / temperature)[:, 1]. `logits(x)` takes normalised windows -> [B, 2].
// Weights are the module's parameters under the flat names of models/networks.h ("Parameter naming
// v1" in docs/models.md); norm_mean, norm_std [F] and temperature [] are buffers. The extra file
// metadata.json is a ModelInfo (infer/scoring/include/sedmon/model_info.h): the caller's fields
// (window, input mapping, seed, calibration method, provenance) completed from the trained model
// (kind, hyper-parameters, calibration, threshold, temperature, parameter shapes, version).
// Thread-safety: Export/Build are independent per call; a ModelFile serves one thread at a time.

#include <torch/script.h>
#include <torch/torch.h>

#include <nlohmann/json.hpp>
#include <string>

#include "sedmon/model.h"
#include "sedmon/model_file.h"
#include "sedmon/model_info.h"
#include "sedmon/normalizer.h"
#include "sedmon/status.h"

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

// Writes atomically (infer/base/include/sedmon/atomic_file.h: a temporary beside `path`, fsync,
// rename, fsync of the folder). On error the previous file at `path` is left intact and the message
// names the path and the OS error. InvalidArgument when info.spec's window is not the model's.
Status ExportTorchScript(const TrainedModel& model, const Normalizer& norm, ModelInfo info,
                         const std::string& path);

// Loading and running a file is the runtime's job (infer/torchscript/include/sedmon/model_file.h);
// the names are kept here.
using sed::LoadModelFile;
using sed::ModelFile;
using sed::ModelInfo;
using sed::RunTorchScript;

}  // namespace sed::models
