#include "sedmon/model_info.h"

#include <gtest/gtest.h>

#include <set>
#include <string>

namespace sed {
namespace {

using nlohmann::json;

// A ModelInfo with every field away from its default, as fit and the export fill it.
ModelInfo FullInfo() {
  ModelInfo info;
  info.spec = WindowSpec{2.0, 1.0};
  info.input = InputMapping::Default();
  for (int f = 0; f < kNumRawFeatures; ++f) {  // an OpenFace scale other than the table's
    if (info.input[f].transform == Transform::kDivide) info.input.at(f).divisor = 4.0;
  }
  info.seed = 7;
  info.provenance = {{"corpus", {{"path", "/c"}, {"fingerprint", "00ff"}, {"interactions", 3}}},
                     {"training_metrics", {{"epochs", 2}}},
                     {"fold", 1}};
  info.kind = "lstm";
  info.window_blocks = info.spec.blocks();
  info.hyper_params = {{"hidden1", 32},
                       {"hidden2", 2},
                       {"activation", "tanh"},
                       {"dropout", 0.1},
                       {"recurrent_activation", "hard_sigmoid"},
                       {"gru_reset_after", false},
                       {"head", "dense"},
                       {"tie_rule", "engaged"}};
  info.architecture = {"tanh", 32, 2, "hard_sigmoid", false, "dense"};
  info.tie_rule = TieRule::kEngaged;
  info.temperature = 1.5;
  info.calibration = {1.25, -0.5, "platt"};
  info.threshold = 0.4375;
  info.parameters = {{"l1_w_ih", {128, 96}}, {"l1_b_ih", {128}}};
  info.sedmon_version = "9.9.9";
  return info;
}

StatusOr<ModelInfo> Read(const json& j) { return ModelInfo::FromJson(j, "m.pt"); }

void ExpectError(const json& j, const std::string& words) {
  StatusOr<ModelInfo> info = Read(j);
  ASSERT_FALSE(info.ok()) << "expected an error with: " << words;
  EXPECT_EQ(info.status().code(), StatusCode::kInvalidArgument);
  EXPECT_EQ(info.status().message().rfind("m.pt: ", 0), 0u) << info.status().message();
  EXPECT_NE(info.status().message().find(words), std::string::npos) << info.status().message();
}

TEST(ModelInfoTest, RoundTripIsEqual) {
  const ModelInfo info = FullInfo();
  StatusOr<ModelInfo> back = Read(info.ToJson());
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_TRUE(*back == info);
  // Through the text, as the file holds it.
  StatusOr<ModelInfo> parsed = Read(json::parse(info.ToJson().dump(2)));
  ASSERT_TRUE(parsed.ok()) << parsed.status().ToString();
  EXPECT_TRUE(*parsed == info);
  EXPECT_EQ(parsed->ToJson(), info.ToJson());
  ModelInfo other = info;
  other.calibration.method = "none";
  EXPECT_TRUE(other != info);
}

// The keys that readers outside C++ know (tests/python, tools, docs/models.md) stay as they were;
// dialog_features is the one added since (the DIALOG values' definition).
TEST(ModelInfoTest, WritesTheKeysMetadataJsonAlwaysHad) {
  ModelInfo info = FullInfo();
  info.provenance = json::object();
  const json j = info.ToJson();
  std::set<std::string> keys;
  for (auto it = j.begin(); it != j.end(); ++it) keys.insert(it.key());
  const std::set<std::string> expected = {"format",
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
  EXPECT_EQ(keys, expected);
  EXPECT_EQ(j["dialog_features"], "turn-elapsed");
  EXPECT_EQ(j["format"], "sedmon-model");
  EXPECT_EQ(j["model"], "lstm");
  EXPECT_EQ(j["param_naming"], kParamNaming);
  EXPECT_EQ(j["feature_names"], BlockFeatureNames());
  EXPECT_EQ(j["block_seconds"], kBlockSeconds);
  EXPECT_EQ(j["calibration"]["a"], 1.25);
  EXPECT_EQ(j["calibration"]["formula"], "p = sigmoid(a * (z1 - z0) + b)");
  EXPECT_EQ(j["output"], "p_sed [batch]");
  EXPECT_EQ(j["parameters"]["l1_w_ih"], json::array({128, 96}));
  EXPECT_EQ(j["hyper_params"]["dropout"], 0.1);
  // Provenance sits at the top level, where fit always wrote it.
  EXPECT_EQ(FullInfo().ToJson()["corpus"]["fingerprint"], "00ff");
}

TEST(ModelInfoTest, IdNamesKindWindowAndCorpus) {
  ModelInfo info = FullInfo();
  EXPECT_EQ(info.Id(), "lstm-tau2-eta1-00ff");
  info.spec = WindowSpec{5.0, 2.5};
  info.provenance = json::object();
  EXPECT_EQ(info.Id(), "lstm-tau5-eta2.5");
}

TEST(ModelInfoTest, EveryRequiredKeyMissingIsNamed) {
  const json full = FullInfo().ToJson();
  for (const char* key :
       {"feature_names", "block_seconds", "tau", "eta", "threshold", "kind", "format",
        "window_blocks", "features", "hyper_params", "temperature", "calibration",
        "calibration_method", "parameters", "seed", "sedmon_version"}) {
    SCOPED_TRACE(key);
    json j = full;
    j.erase(key);
    ExpectError(j, std::string("has no '") + key + "'");
  }
  for (const char* key : {"activation", "hidden1", "hidden2"}) {
    json j = full;
    j["hyper_params"].erase(key);
    ExpectError(j, std::string("has no 'hyper_params.") + key + "'");
  }
  for (const char* key : {"a", "b"}) {
    json j = full;
    j["calibration"].erase(key);
    ExpectError(j, std::string("has no 'calibration.") + key + "'");
  }
  {
    json j = full;
    j.erase("param_naming");
    ExpectError(j, "param_naming is not sed-models-v1");
  }
  {
    json j = full;
    j.erase("input");
    ExpectError(j, "no 'input'");
    ExpectError(j, "export it again with train_sed fit");
  }
  // Derived constants: a file without them is still read.
  for (const char* key : {"model", "output"}) {
    json j = full;
    j.erase(key);
    EXPECT_TRUE(Read(j).ok()) << key;
  }
}

TEST(ModelInfoTest, WhatThisBuildCannotServeIsRefused) {
  const json full = FullInfo().ToJson();
  {
    json j = full;
    j["feature_names"][3] = "AU99_r";
    ExpectError(j, "its feature names differ from this build's 96");
  }
  {
    json j = full;
    j["feature_names"].erase(j["feature_names"].size() - 1);
    ExpectError(j, "its feature names differ");
  }
  {
    json j = full;
    j["block_seconds"] = 1.0;
    ExpectError(j, "block length 1.000000 s, this build integrates 0.5 s blocks");
  }
  {
    json j = full;
    j["kind"] = "svm";
    ExpectError(j, "kind 'svm' is not one this build serves");
  }
  {
    json j = full;
    j["param_naming"] = "sed-models-v0";
    ExpectError(j, "param_naming is not sed-models-v1");
  }
  {
    json j = full;
    j["window_blocks"] = 11;
    ExpectError(j, "window_blocks 11 does not match tau 2 s (5 blocks)");
  }
  {
    json j = full;
    j["features"] = 95;
    ExpectError(j, "features 95 per block");
  }
  {
    json j = full;
    j["eta"] = 3.0;  // beyond tau
    ExpectError(j, "eta must not exceed tau");
  }
  {
    json j = full;
    j["format"] = "onnx";
    ExpectError(j, "format 'onnx'");
  }
  {
    json j = full;
    j["input"] = json::array();
    ExpectError(j, "metadata.json");
  }
}

// A model written before the paper's open choices were options has none of their keys: it was
// trained with sigmoid gates, GRU reset after W_hh and the relu2 head, and loads as such.
TEST(ModelInfoTest, AModelWithoutTheOpenChoicesLoadsWithTheOldValues) {
  json j = FullInfo().ToJson();
  for (const char* key : {"recurrent_activation", "gru_reset_after", "head"}) {
    j["hyper_params"].erase(key);
  }
  auto info = ModelInfo::FromJson(j, "old.pt");
  ASSERT_TRUE(info.ok()) << info.status().ToString();
  EXPECT_EQ(info->architecture.recurrent_activation, "sigmoid");
  EXPECT_TRUE(info->architecture.gru_reset_after);
  EXPECT_EQ(info->architecture.head, "relu2");
  j["hyper_params"]["gru_reset_after"] = "no";
  EXPECT_FALSE(ModelInfo::FromJson(j, "bad.pt").ok());
}

// A model before the tie rule was an option decided ties SED; the rule is the one DecidesSed
// applies (in the daemon's Session and in cv alike).
TEST(ModelInfoTest, TieRuleRoundTripsDefaultsToSedAndDecides) {
  json j = FullInfo().ToJson();
  EXPECT_EQ(j["hyper_params"]["tie_rule"], "engaged");
  auto back = ModelInfo::FromJson(j, "m.pt");
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->tie_rule, TieRule::kEngaged);
  j["hyper_params"].erase("tie_rule");
  back = ModelInfo::FromJson(j, "old.pt");
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->tie_rule, TieRule::kSed);
  j["hyper_params"]["tie_rule"] = "argmax";
  auto bad = ModelInfo::FromJson(j, "bad.pt");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("bad.pt"), std::string::npos) << bad.status().ToString();
  EXPECT_NE(bad.status().message().find("sed or engaged"), std::string::npos);
  EXPECT_TRUE(DecidesSed(0.5, 0.5, TieRule::kSed));
  EXPECT_FALSE(DecidesSed(0.5, 0.5, TieRule::kEngaged));
  EXPECT_TRUE(DecidesSed(0.5000001, 0.5, TieRule::kEngaged));
  EXPECT_FALSE(DecidesSed(0.4999999, 0.5, TieRule::kSed));
  EXPECT_EQ(*ParseTieRule(TieRuleName(TieRule::kEngaged)), TieRule::kEngaged);
  EXPECT_EQ(*ParseTieRule(TieRuleName(TieRule::kSed)), TieRule::kSed);
}

// Models before the DIALOG definition was recorded were trained on turn-elapsed values; an unknown
// definition is an error that names the field and the ones known.
TEST(ModelInfoTest, DialogFeaturesRoundTripAndDefault) {
  ModelInfo info = FullInfo();
  info.dialog = DialogFeatures::kUtteranceDuration;
  json j = info.ToJson();
  EXPECT_EQ(j["dialog_features"], "utterance-duration");
  auto back = ModelInfo::FromJson(j, "m.pt");
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->dialog, DialogFeatures::kUtteranceDuration);
  j.erase("dialog_features");
  back = ModelInfo::FromJson(j, "old.pt");
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(back->dialog, DialogFeatures::kTurnElapsed);
  j["dialog_features"] = "words";
  auto bad = ModelInfo::FromJson(j, "bad.pt");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("bad.pt"), std::string::npos) << bad.status().ToString();
  EXPECT_NE(bad.status().message().find("utterance-duration"), std::string::npos);
}

TEST(ModelInfoTest, WrongTypesNameTheField) {
  const json full = FullInfo().ToJson();
  auto expect = [&](const char* key, const json& value, const std::string& field) {
    json j = full;
    j[key] = value;
    ExpectError(j, "'" + field + "' must be");
  };
  expect("tau", "2", "tau");
  expect("threshold", json::object(), "threshold");
  expect("kind", 3, "kind");
  expect("window_blocks", 5.5, "window_blocks");
  expect("seed", -1, "seed");
  expect("hyper_params", json::array(), "hyper_params");
  expect("feature_names", "all", "feature_names");
  {
    json j = full;
    j["hyper_params"]["hidden1"] = "32";
    ExpectError(j, "'hyper_params.hidden1' must be an integer");
  }
  {
    json j = full;
    j["parameters"]["l1_b_ih"] = json::array({"128"});
    ExpectError(j, "'parameters.l1_b_ih' must be an array of integers");
  }
  {
    json j = full;
    j["corpus"]["fingerprint"] = 255;
    ExpectError(j, "'corpus.fingerprint' must be a string");
  }
  ExpectError(json::array(), "metadata.json is not a JSON object");
}

TEST(ModelInfoTest, UnknownKeysAreProvenance) {
  json j = FullInfo().ToJson();
  j["test_interactions"] = {"a", "b"};
  StatusOr<ModelInfo> info = Read(j);
  ASSERT_TRUE(info.ok()) << info.status().ToString();
  EXPECT_EQ(info->provenance["test_interactions"], json::array({"a", "b"}));
  EXPECT_EQ(info->provenance["fold"], 1);
  EXPECT_FALSE(info->provenance.contains("tau"));
  EXPECT_EQ(info->ToJson(), j);
}

}  // namespace
}  // namespace sed
