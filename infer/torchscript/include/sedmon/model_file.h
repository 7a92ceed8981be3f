#pragma once
// An exported sedmon model file (written by models/include/sedmon/torchscript_export.h, `train_sed
// fit`): a TorchScript module and, in its extra file metadata.json, the ModelInfo that says how to
// feed it. LoadModelFile is the one loader, used by the daemon
// (infer/scoring/include/sedmon/scorer.h), `train_sed predict` and the tools, without any training
// code; it refuses a file this build cannot serve (ModelInfo::FromJson).
//   forward(x [B, spec.blocks(), 96] float, NaN where missing) -> p(SED) [B]
// Thread-safety: a ModelFile serves one thread at a time (copies share the module).

#include <torch/script.h>

#include <string>

#include "sedmon/model_info.h"
#include "sedmon/status.h"

namespace sed {

// raw_windows [B, T, F] (NaN where missing) -> p(SED) [B] float32. Also for a module built in
// memory (train/eval/cv.cc scores its test folds with the function it would export).
StatusOr<torch::Tensor> RunTorchScript(torch::jit::Module& module,
                                       const torch::Tensor& raw_windows);

struct ModelFile {
  torch::jit::Module module;
  ModelInfo info;
  std::string path;  // where it was loaded from

  // raw windows [B, info.spec.blocks(), 96], NaN where missing -> p(SED) [B].
  StatusOr<torch::Tensor> Predict(const torch::Tensor& raw_windows) {
    return RunTorchScript(module, raw_windows);
  }
};

// NotFound for a missing file; InvalidArgument for a file that is not a sedmon TorchScript model or
// whose metadata this build cannot serve (the message names the file and the field).
StatusOr<ModelFile> LoadModelFile(const std::string& path);

}  // namespace sed
