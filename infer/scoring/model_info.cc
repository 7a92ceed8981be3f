#include "sedmon/model_info.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iterator>

namespace sed {
namespace {

using nlohmann::json;

constexpr char kOutput[] = "p_sed [batch]";
constexpr char kCalibrationFormula[] = "p = sigmoid(a * (z1 - z0) + b)";
constexpr const char* kKinds[] = {"lr", "dnn", "gru", "lstm"};
// The top-level keys ModelInfo writes; any other key read is provenance.
constexpr const char* kOwnedKeys[] = {"format",
                                      "input",
                                      "feature_names",
                                      "block_seconds",
                                      "tau",
                                      "eta",
                                      "window_blocks",
                                      "model",
                                      "calibration_method",
                                      "seed",
                                      "kind",
                                      "hyper_params",
                                      "features",
                                      "temperature",
                                      "calibration",
                                      "threshold",
                                      "param_naming",
                                      "parameters",
                                      "output",
                                      "sedmon_version",
                                      "dialog_features"};

std::string Trim(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", x);
  return buf;
}

// Typed reads of metadata.json fields; every error names the file and the field ("a.b" when
// nested), and a missing field says what the file probably is.
class Reader {
 public:
  explicit Reader(const std::string& where) : where_(where) {}

  Status Missing(const std::string& name) const {
    return Status::InvalidArgument(where_ + ": " + kMetadataFile + " has no '" + name +
                                   "' (not a model written by train_sed fit?)");
  }
  Status Wrong(const std::string& name, const std::string& expected, const json& got) const {
    return Status::InvalidArgument(where_ + ": " + kMetadataFile + " '" + name + "' must be " +
                                   expected + ", not " + got.type_name());
  }
  Status Invalid(const std::string& what) const {
    return Status::InvalidArgument(where_ + ": " + kMetadataFile + " " + what);
  }

  StatusOr<const json*> Find(const json& object, const std::string& prefix, const char* key) const {
    auto it = object.find(key);
    if (it == object.end()) return Missing(prefix + key);
    return &*it;
  }
  Status Number(const json& object, const std::string& prefix, const char* key, double* out) const {
    SED_ASSIGN_OR_RETURN(const json* v, Find(object, prefix, key));
    if (!v->is_number()) return Wrong(prefix + key, "a number", *v);
    *out = v->get<double>();
    return Status::Ok();
  }
  Status Integer(const json& object, const std::string& prefix, const char* key,
                 int64_t* out) const {
    SED_ASSIGN_OR_RETURN(const json* v, Find(object, prefix, key));
    if (!v->is_number_integer()) return Wrong(prefix + key, "an integer", *v);
    *out = v->get<int64_t>();
    return Status::Ok();
  }
  Status Unsigned(const json& object, const std::string& prefix, const char* key,
                  uint64_t* out) const {
    SED_ASSIGN_OR_RETURN(const json* v, Find(object, prefix, key));
    if (!v->is_number_unsigned()) return Wrong(prefix + key, "a non-negative integer", *v);
    *out = v->get<uint64_t>();
    return Status::Ok();
  }
  Status String(const json& object, const std::string& prefix, const char* key,
                std::string* out) const {
    SED_ASSIGN_OR_RETURN(const json* v, Find(object, prefix, key));
    if (!v->is_string()) return Wrong(prefix + key, "a string", *v);
    *out = v->get<std::string>();
    return Status::Ok();
  }
  StatusOr<const json*> Object(const json& object, const std::string& prefix,
                               const char* key) const {
    SED_ASSIGN_OR_RETURN(const json* v, Find(object, prefix, key));
    if (!v->is_object()) return Wrong(prefix + key, "an object", *v);
    return v;
  }

 private:
  const std::string& where_;
};

bool IsStringArray(const json& j) {
  if (!j.is_array()) return false;
  for (const json& e : j) {
    if (!e.is_string()) return false;
  }
  return true;
}

bool IsIntegerArray(const json& j) {
  if (!j.is_array()) return false;
  for (const json& e : j) {
    if (!e.is_number_integer()) return false;
  }
  return true;
}

}  // namespace

const char* TieRuleName(TieRule rule) { return rule == TieRule::kEngaged ? "engaged" : "sed"; }

StatusOr<TieRule> ParseTieRule(const std::string& name) {
  if (name == "sed") return TieRule::kSed;
  if (name == "engaged") return TieRule::kEngaged;
  return Status::InvalidArgument("tie rule '" + name + "': expected sed or engaged");
}

std::string ModelInfo::Id() const {
  std::string id = kind + "-tau" + Trim(spec.tau) + "-eta" + Trim(spec.eta);
  // FromJson made sure a fingerprint, when there is one, is a string.
  if (provenance.is_object() && provenance.contains("corpus") && provenance["corpus"].is_object() &&
      provenance["corpus"].contains("fingerprint")) {
    id += "-" + provenance["corpus"]["fingerprint"].get<std::string>();
  }
  return id;
}

json ModelInfo::ToJson() const {
  json j = provenance.is_object() ? provenance : json::object();
  json hp = hyper_params.is_object() ? hyper_params : json::object();
  hp["activation"] = architecture.activation;
  hp["hidden1"] = architecture.hidden1;
  hp["hidden2"] = architecture.hidden2;
  hp["recurrent_activation"] = architecture.recurrent_activation;
  hp["gru_reset_after"] = architecture.gru_reset_after;
  hp["head"] = architecture.head;
  hp["tie_rule"] = TieRuleName(tie_rule);
  json shapes = json::object();
  for (const auto& [name, shape] : parameters) shapes[name] = shape;
  j["format"] = format;
  j["input"] = input.ToJson();
  j["dialog_features"] = DialogFeaturesName(dialog);
  j["feature_names"] = BlockFeatureNames();
  j["block_seconds"] = kBlockSeconds;
  j["tau"] = spec.tau;
  j["eta"] = spec.eta;
  j["window_blocks"] = window_blocks;
  j["features"] = features;
  j["kind"] = kind;
  j["model"] = kind;
  j["hyper_params"] = std::move(hp);
  j["temperature"] = temperature;
  j["calibration"] = {{"a", calibration.a}, {"b", calibration.b}, {"formula", kCalibrationFormula}};
  j["calibration_method"] = calibration.method;
  j["threshold"] = threshold;
  j["param_naming"] = kParamNaming;
  j["parameters"] = std::move(shapes);
  j["output"] = kOutput;
  j["seed"] = seed;
  j["sedmon_version"] = sedmon_version;
  return j;
}

StatusOr<ModelInfo> ModelInfo::FromJson(const json& j, const std::string& where) {
  const Reader r(where);
  if (!j.is_object()) {
    return Status::InvalidArgument(where + ": " + kMetadataFile + " is not a JSON object");
  }
  // The checks come in the order they always came, so that a file gets the message it got before.
  if (j.value("param_naming", "") != kParamNaming) {
    return r.Invalid(std::string("param_naming is not ") + kParamNaming);
  }
  for (const char* key : {"feature_names", "block_seconds", "tau", "eta", "threshold", "kind"}) {
    if (!j.contains(key)) return r.Missing(key);
  }
  ModelInfo info;
  const json& names = j.at("feature_names");
  if (!IsStringArray(names)) return r.Wrong("feature_names", "an array of strings", names);
  if (names.get<std::vector<std::string>>() != BlockFeatureNames()) {
    return Status::InvalidArgument(where + ": its feature names differ from this build's 96 (" +
                                   "trained by another sedmon feature schema)");
  }
  double block_seconds = 0;
  SED_RETURN_IF_ERROR(r.Number(j, "", "block_seconds", &block_seconds));
  if (std::fabs(block_seconds - kBlockSeconds) > 1e-9) {
    return Status::InvalidArgument(where + ": block length " + std::to_string(block_seconds) +
                                   " s, this build integrates 0.5 s blocks");
  }
  double tau = 0, eta = 0;
  SED_RETURN_IF_ERROR(r.Number(j, "", "tau", &tau));
  SED_RETURN_IF_ERROR(r.Number(j, "", "eta", &eta));
  StatusOr<WindowSpec> spec = MakeWindowSpec(tau, eta);
  if (!spec.ok()) return spec.status().WithContext(where + ": " + kMetadataFile);
  info.spec = *spec;
  SED_RETURN_IF_ERROR(r.Number(j, "", "threshold", &info.threshold));
  if (!j.contains("input")) {
    return Status::InvalidArgument(
        where +
        ": metadata.json has no 'input' (the tools' columns and transforms): written by "
        "a sedmon before raw tool values were the protocol; export it again with "
        "train_sed fit");
  }
  StatusOr<InputMapping> input = InputMapping::FromJson(j.at("input"));
  if (!input.ok()) return input.status().WithContext(where + ": " + kMetadataFile);
  info.input = std::move(*input);
  if (j.contains("dialog_features")) {
    std::string name;
    SED_RETURN_IF_ERROR(r.String(j, "", "dialog_features", &name));
    StatusOr<DialogFeatures> dialog = ParseDialogFeatures(name);
    if (!dialog.ok()) return dialog.status().WithContext(where + ": " + kMetadataFile);
    info.dialog = *dialog;
  }
  SED_RETURN_IF_ERROR(r.String(j, "", "kind", &info.kind));
  if (std::find(std::begin(kKinds), std::end(kKinds), info.kind) == std::end(kKinds)) {
    return r.Invalid("kind '" + info.kind + "' is not one this build serves (lr, dnn, gru, lstm)");
  }

  SED_RETURN_IF_ERROR(r.String(j, "", "format", &info.format));
  if (info.format != kModelFormat) {
    return r.Invalid("format '" + info.format + "', expected " + kModelFormat);
  }
  int64_t window_blocks = 0, features = 0;
  SED_RETURN_IF_ERROR(r.Integer(j, "", "window_blocks", &window_blocks));
  if (window_blocks != info.spec.blocks()) {
    return r.Invalid("window_blocks " + std::to_string(window_blocks) + " does not match tau " +
                     Trim(tau) + " s (" + std::to_string(info.spec.blocks()) + " blocks)");
  }
  info.window_blocks = static_cast<int>(window_blocks);
  SED_RETURN_IF_ERROR(r.Integer(j, "", "features", &features));
  if (features != kNumBlockFeatures) {
    return r.Invalid("features " + std::to_string(features) + " per block, this build has " +
                     std::to_string(kNumBlockFeatures));
  }
  info.features = static_cast<int>(features);
  SED_ASSIGN_OR_RETURN(const json* hp, r.Object(j, "", "hyper_params"));
  info.hyper_params = *hp;
  SED_RETURN_IF_ERROR(r.String(*hp, "hyper_params.", "activation", &info.architecture.activation));
  SED_RETURN_IF_ERROR(r.Integer(*hp, "hyper_params.", "hidden1", &info.architecture.hidden1));
  SED_RETURN_IF_ERROR(r.Integer(*hp, "hyper_params.", "hidden2", &info.architecture.hidden2));
  if (hp->contains("recurrent_activation")) {
    SED_RETURN_IF_ERROR(r.String(*hp, "hyper_params.", "recurrent_activation",
                                 &info.architecture.recurrent_activation));
  }
  if (hp->contains("head")) {
    SED_RETURN_IF_ERROR(r.String(*hp, "hyper_params.", "head", &info.architecture.head));
  }
  if (hp->contains("gru_reset_after")) {
    if (!(*hp)["gru_reset_after"].is_boolean()) {
      return r.Invalid("'hyper_params.gru_reset_after' must be true or false");
    }
    info.architecture.gru_reset_after = (*hp)["gru_reset_after"].get<bool>();
  }
  if (hp->contains("tie_rule")) {
    std::string name;
    SED_RETURN_IF_ERROR(r.String(*hp, "hyper_params.", "tie_rule", &name));
    StatusOr<TieRule> rule = ParseTieRule(name);
    if (!rule.ok()) return rule.status().WithContext(where + ": " + kMetadataFile);
    info.tie_rule = *rule;
  }
  SED_RETURN_IF_ERROR(r.Number(j, "", "temperature", &info.temperature));
  SED_ASSIGN_OR_RETURN(const json* calibration, r.Object(j, "", "calibration"));
  SED_RETURN_IF_ERROR(r.Number(*calibration, "calibration.", "a", &info.calibration.a));
  SED_RETURN_IF_ERROR(r.Number(*calibration, "calibration.", "b", &info.calibration.b));
  SED_RETURN_IF_ERROR(r.String(j, "", "calibration_method", &info.calibration.method));
  SED_ASSIGN_OR_RETURN(const json* shapes, r.Object(j, "", "parameters"));
  for (auto it = shapes->begin(); it != shapes->end(); ++it) {
    if (!IsIntegerArray(it.value())) {
      return r.Wrong("parameters." + it.key(), "an array of integers", it.value());
    }
    info.parameters[it.key()] = it.value().get<std::vector<int64_t>>();
  }
  SED_RETURN_IF_ERROR(r.Unsigned(j, "", "seed", &info.seed));
  SED_RETURN_IF_ERROR(r.String(j, "", "sedmon_version", &info.sedmon_version));

  for (auto it = j.begin(); it != j.end(); ++it) {
    if (std::find_if(std::begin(kOwnedKeys), std::end(kOwnedKeys),
                     [&](const char* k) { return it.key() == k; }) == std::end(kOwnedKeys)) {
      info.provenance[it.key()] = it.value();
    }
  }
  // Id() reads the corpus fingerprint.
  if (info.provenance.contains("corpus") && info.provenance["corpus"].is_object() &&
      info.provenance["corpus"].contains("fingerprint") &&
      !info.provenance["corpus"]["fingerprint"].is_string()) {
    return r.Wrong("corpus.fingerprint", "a string", info.provenance["corpus"]["fingerprint"]);
  }
  return info;
}

bool operator==(const ModelInfo& a, const ModelInfo& b) {
  return a.format == b.format && a.spec.tau == b.spec.tau && a.spec.eta == b.spec.eta &&
         a.input == b.input && a.dialog == b.dialog && a.seed == b.seed &&
         a.provenance == b.provenance && a.kind == b.kind && a.window_blocks == b.window_blocks &&
         a.features == b.features && a.hyper_params == b.hyper_params &&
         a.architecture == b.architecture && a.temperature == b.temperature &&
         a.calibration == b.calibration && a.threshold == b.threshold && a.tie_rule == b.tie_rule &&
         a.parameters == b.parameters && a.sedmon_version == b.sedmon_version;
}

}  // namespace sed
