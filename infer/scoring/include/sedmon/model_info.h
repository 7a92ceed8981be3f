#pragma once
// What an exported model says about itself: the typed contents of the metadata.json inside a model
// file (docs/models.md). ToJson is the one writer (models/include/sedmon/torchscript_export.h) and
// FromJson the one reader (infer/torchscript/include/sedmon/model_file.h), so a key is named in one
// place; FromJson refuses a file this build cannot serve (other feature schema or block length,
// unknown kind, no input mapping) with a message naming the file and the field. No LibTorch: the
// file's module is ModelFile's business. Thread-safety: a value.

#include <cstdint>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "sedmon/features.h"
#include "sedmon/status.h"
#include "sedmon/window.h"

namespace sed {

constexpr char kModelFormat[] = "sedmon-model";    // metadata.json "format"
constexpr char kParamNaming[] = "sed-models-v1";   // parameter names, docs/models.md
constexpr char kMetadataFile[] = "metadata.json";  // TorchScript extra file

// What the scorers need of the hyper-parameters to rebuild the network
// (infer/scoring/include/sedmon/fast_scorer.h).
struct Architecture {
  std::string activation;  // relu, tanh
  int64_t hidden1 = 0, hidden2 = 0;
  // The paper's open choices (models/include/sedmon/hyper_params.h); a file written before they
  // were options has none of these keys and used these values.
  std::string recurrent_activation = "sigmoid";  // GRU/LSTM gates: sigmoid, hard_sigmoid
  bool gru_reset_after = true;
  std::string head = "relu2";  // relu2, dense
  bool operator==(const Architecture& o) const {
    return activation == o.activation && hidden1 == o.hidden1 && hidden2 == o.hidden2 &&
           recurrent_activation == o.recurrent_activation && gru_reset_after == o.gru_reset_after &&
           head == o.head;
  }
};

// What decides a window whose p(SED) equals the threshold exactly (both logits equal, e.g. when a
// ReLU head outputs 0 and 0): kSed decides SED (p >= threshold), kEngaged decides engaged
// (p > threshold), as Keras's argmax does with SED as class 1 (docs/models.md, "Ties").
enum class TieRule { kSed, kEngaged };
const char* TieRuleName(TieRule rule);  // "sed", "engaged"
StatusOr<TieRule> ParseTieRule(const std::string& name);
// The one decision rule of validation, test, predict and the daemon.
inline bool DecidesSed(double p, double threshold, TieRule rule) {
  return rule == TieRule::kSed ? p >= threshold : p > threshold;
}

// p = sigmoid(a * (z1 - z0) + b), fitted on the validation split by `method`.
struct Calibration {
  double a = 1, b = 0;
  std::string method;  // "platt", "temperature", "none" (the key calibration_method)
  bool operator==(const Calibration& o) const { return a == o.a && b == o.b && method == o.method; }
};

struct ModelInfo {
  // Filled by whoever trains (train_sed fit, cv --export-folds).
  std::string format = kModelFormat;
  WindowSpec spec;                               // tau, eta
  InputMapping input = InputMapping::Default();  // the tools' columns and transforms
  // What the DIALOG values mean ("dialog_features"; absent in models before it: turn-elapsed).
  DialogFeatures dialog = DialogFeatures::kTurnElapsed;
  uint64_t seed = 0;
  // Free-form: what training adds (corpus, training_metrics, normalisation, fold, ...). Its keys
  // are written at the top level of metadata.json beside the others, which take precedence.
  nlohmann::json provenance = nlohmann::json::object();

  // Filled by models::ExportTorchScript from the trained model.
  std::string kind;  // lr, dnn, gru, lstm (written as "kind" and "model")
  int window_blocks = 0;
  int features = kNumBlockFeatures;
  // As models::HyperParams::ToJson wrote it (that type is above this library); its activation,
  // hidden1 and hidden2 are `architecture`, which ToJson writes back over them.
  nlohmann::json hyper_params = nlohmann::json::object();
  Architecture architecture;
  double temperature = 1;
  Calibration calibration;
  double threshold = 0.5;            // label 1: DecidesSed(p, threshold, tie_rule)
  TieRule tie_rule = TieRule::kSed;  // hyper_params.tie_rule (absent in older files: sed)
  std::map<std::string, std::vector<int64_t>> parameters;  // name -> shape
  std::string sedmon_version;

  // "<kind>-tau<tau>-eta<eta>[-<corpus fingerprint>]": what the daemon serves it as.
  std::string Id() const;

  // Also writes this build's feature_names and block_seconds, param_naming, and the constant
  // "output" and calibration "formula".
  nlohmann::json ToJson() const;
  // The reverse; `where` (the file) starts every message. Keys it does not own go to provenance.
  static StatusOr<ModelInfo> FromJson(const nlohmann::json& j, const std::string& where);
};

bool operator==(const ModelInfo& a, const ModelInfo& b);
inline bool operator!=(const ModelInfo& a, const ModelInfo& b) { return !(a == b); }

}  // namespace sed
