#pragma once
// An exported model ready to serve: the TorchScript module, its metadata, and the window it
// expects. Loading checks that the model was trained on this build's feature schema (the 96 feature
// names in order, 500 ms blocks). Used by the daemon and by `train_sed predict`, so both decide the
// same. Thread-safety: Predict serves one thread at a time.

#include <string>

#include "infer/features.h"
#include "infer/model_file.h"
#include "infer/status.h"
#include "infer/window.h"

namespace sed {

struct ServingModel {
  LoadedModel loaded;
  WindowSpec spec;
  double threshold = 0.5;  // p_sed >= threshold -> label 1
  InputMapping input;      // the tools' columns and the transforms the model was trained with
  std::string kind;        // lr, dnn, gru, lstm
  std::string id;          // "<kind>-tau<tau>-eta<eta>-<corpus fingerprint>"

  // raw windows [B, spec.blocks(), 96], NaN where missing -> p(SED) [B].
  StatusOr<torch::Tensor> Predict(const torch::Tensor& raw_windows) {
    return RunTorchScript(loaded, raw_windows);
  }
};

StatusOr<ServingModel> LoadServingModel(const std::string& path);

}  // namespace sed
