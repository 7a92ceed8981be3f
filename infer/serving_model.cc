#include "infer/serving_model.h"

#include <cmath>
#include <cstdio>
#include <vector>

#include "infer/features.h"

namespace sed {
namespace {

std::string Trim(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", x);
  return buf;
}

}  // namespace

StatusOr<ServingModel> LoadServingModel(const std::string& path) {
  ServingModel m;
  SED_ASSIGN_OR_RETURN(m.loaded, LoadTorchScript(path));
  const nlohmann::json& meta = m.loaded.metadata;
  auto need = [&](const char* key) -> Status {
    if (!meta.contains(key)) {
      return Status::InvalidArgument(path + ": metadata.json has no '" + key +
                                     "' (not a model written by train_sed fit?)");
    }
    return Status::Ok();
  };
  for (const char* key : {"feature_names", "block_seconds", "tau", "eta", "threshold", "kind"}) {
    SED_RETURN_IF_ERROR(need(key));
  }
  try {
    if (meta.at("feature_names").get<std::vector<std::string>>() != BlockFeatureNames()) {
      return Status::InvalidArgument(path + ": its feature names differ from this build's 96 (" +
                                     "trained by another sedmon feature schema)");
    }
    if (std::fabs(meta.at("block_seconds").get<double>() - kBlockSeconds) > 1e-9) {
      return Status::InvalidArgument(path + ": block length " +
                                     std::to_string(meta.at("block_seconds").get<double>()) +
                                     " s, this build integrates 0.5 s blocks");
    }
    SED_ASSIGN_OR_RETURN(
        m.spec, MakeWindowSpec(meta.at("tau").get<double>(), meta.at("eta").get<double>()));
    m.threshold = meta.at("threshold").get<double>();
    if (!meta.contains("input")) {
      return Status::InvalidArgument(
          path +
          ": metadata.json has no 'input' (the tools' columns and transforms): written by "
          "a sedmon before raw tool values were the protocol; export it again with "
          "train_sed fit");
    }
    StatusOr<InputMapping> input = InputMapping::FromJson(meta.at("input"));
    if (!input.ok()) return input.status().WithContext(path + ": metadata.json");
    m.input = std::move(*input);
    m.kind = meta.at("kind").get<std::string>();
    m.id = m.kind + "-tau" + Trim(meta.at("tau").get<double>()) + "-eta" +
           Trim(meta.at("eta").get<double>());
    if (meta.contains("corpus") && meta["corpus"].contains("fingerprint")) {
      m.id += "-" + meta["corpus"]["fingerprint"].get<std::string>();
    }
  } catch (const nlohmann::json::exception& e) {
    return Status::InvalidArgument(path + ": metadata.json: " + e.what());
  }
  return m;
}

}  // namespace sed
