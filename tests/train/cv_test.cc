#include "sedmon/cv.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <algorithm>
#include <filesystem>
#include <set>
#include <sstream>

#include "sedmon/synth.h"

namespace sed {
namespace {

// A small synthetic corpus loaded once for the suite.
const std::vector<InteractionData>& SmallCorpus() {
  static const std::vector<InteractionData>* corpus = [] {
    const std::string dir = ::testing::TempDir() + "/sedmon_cv_test_corpus";
    std::filesystem::remove_all(dir);
    SynthOptions o;
    o.interactions = 9;
    o.seed = 5;
    o.duration_scale = 0.25;
    EXPECT_TRUE(WriteSynthCorpus(o, dir, nullptr).ok());
    auto loaded = LoadCorpus(dir, CorpusOptions{});
    EXPECT_TRUE(loaded.ok()) << loaded.status().ToString();
    std::filesystem::remove_all(dir);
    return new std::vector<InteractionData>(std::move(*loaded));
  }();
  return *corpus;
}

CvOptions LrOptions() {
  CvOptions o;
  o.kind = models::ModelKind::kLogReg;
  o.spec = WindowSpec{1.0, 0.5};
  o.folds = 3;
  o.seed = 11;
  o.hp.lbfgs_max_iter = 100;
  // Two validation interactions are too few for Platt scaling to be well defined on every fold of
  // this tiny corpus; the temperature is, and still proves that calibration never sees test data.
  o.calibration = "temperature";
  return o;
}

TEST(CvTest, FoldsSplitByInteractionAndCoverEveryLabelledOne) {
  const auto& corpus = SmallCorpus();
  auto r = RunCrossValidation(corpus, LrOptions());
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  ASSERT_EQ(r->folds.size(), 3u);
  std::set<std::string> tested;
  for (const FoldResult& f : r->folds) {
    std::set<std::string> train(f.train_ids.begin(), f.train_ids.end());
    train.insert(f.validation_ids.begin(), f.validation_ids.end());
    for (const std::string& id : f.test_ids) {
      EXPECT_EQ(train.count(id), 0u) << id << " is in both training and test of fold " << f.fold;
      EXPECT_TRUE(tested.insert(id).second) << id << " tested twice";
    }
    EXPECT_FALSE(f.validation_ids.empty());
  }
  EXPECT_EQ(tested.size(), corpus.size());
  // Every prediction row belongs to a test interaction of its fold.
  for (const PredictionRow& p : r->predictions) {
    const auto& ids = r->folds[p.fold].test_ids;
    EXPECT_NE(std::find(ids.begin(), ids.end(), corpus[p.interaction].id), ids.end());
    EXPECT_DOUBLE_EQ(p.t - p.t_label, 0.5);
  }
  EXPECT_GT(r->auc_mean, 0.5);
  // The intervals come with every run: their estimate is the pooled metric, their resamples the
  // test interactions (tests/train/bootstrap_test.cc).
  EXPECT_EQ(r->bootstrap.resamples, 1000);
  // With k folds the interval's AUC pairs windows of one fold only: the fold AUCs weighted by
  // their (SED, engaged) pairs.
  double num = 0, pairs = 0;
  for (const FoldResult& f : r->folds) {
    double n1 = 0, n0 = 0;
    for (const PredictionRow& p : r->predictions)
      if (p.fold == f.fold) (p.label ? n1 : n0) += 1;
    num += f.auc * n1 * n0;
    pairs += n1 * n0;
  }
  EXPECT_NEAR(r->auc_for_intervals, num / pairs, 1e-9);
  EXPECT_NEAR(r->bootstrap.metrics[0][kAuc].estimate, r->auc_for_intervals, 1e-12);
  // The pooled reliability and ROC are still there beside them.
  EXPECT_GT(r->ece, 0.0);
  EXPECT_GT(r->roc.size(), 2u);
  const nlohmann::json j = CvResultToJson(*r, corpus);
  EXPECT_TRUE(j["intervals"]["model"].contains("balanced_accuracy"));
  EXPECT_EQ(j["intervals"]["model_minus_best_baseline"]["baseline"], j["baselines"]["best"]);
  EXPECT_EQ(j["intervals"]["beats_best_baseline"], r->beats_best_baseline());
}

// No statistic of a fold may depend on its test interactions: replacing the test data of fold 0 by
// garbage must leave fold 0's normalisation, training and calibration exactly as they were, while
// the same change to a training interaction does change them (so this test can fail).
TEST(CvTest, NoStatisticIsComputedWithTestData) {
  const auto& corpus = SmallCorpus();
  const CvOptions o = LrOptions();
  auto base = RunCrossValidation(corpus, o);
  ASSERT_TRUE(base.ok()) << base.status().ToString();
  const FoldResult& f0 = base->folds[0];

  auto corrupt = [&](const std::vector<std::string>& ids) {
    std::vector<InteractionData> c = corpus;
    for (InteractionData& d : c) {
      if (std::find(ids.begin(), ids.end(), d.id) == ids.end()) continue;
      for (Block& b : d.blocks) {
        for (float& v : b.features) v = v * 1000.0f + 1e4f;
      }
    }
    return c;
  };
  auto test_corrupted = RunCrossValidation(corrupt(f0.test_ids), o);
  ASSERT_TRUE(test_corrupted.ok());
  const FoldResult& g0 = test_corrupted->folds[0];
  EXPECT_EQ(g0.stats.mean64(), f0.stats.mean64());
  EXPECT_EQ(g0.stats.stddev64(), f0.stats.stddev64());
  auto without_timing = [](nlohmann::json h) {
    h.erase("seconds");
    return h.dump();
  };
  EXPECT_EQ(without_timing(g0.history), without_timing(f0.history));
  EXPECT_EQ(g0.calib_a, f0.calib_a);
  EXPECT_EQ(g0.calib_b, f0.calib_b);
  EXPECT_EQ(g0.test_windows, f0.test_windows);

  auto train_corrupted = RunCrossValidation(corrupt({f0.train_ids.front()}), o);
  ASSERT_TRUE(train_corrupted.ok());
  EXPECT_NE(train_corrupted->folds[0].stats.mean64(), f0.stats.mean64());
}

// A fold whose Platt scaling cannot be fitted keeps its uncalibrated scores, says why and how to
// avoid it, and the run goes on. The failure is made certain, not hoped for: the validation
// interactions of a fold whose Platt fit succeeded get their labels flipped. Logistic regression
// does not look at validation data, so the fold's model is unchanged, and the flipped labels'
// optimum is exactly (-a, -b): a < 0, which FitPlatt refuses.
TEST(CvTest, AFoldWhoseCalibrationFailsKeepsItsUncalibratedScores) {
  CvOptions o = LrOptions();
  o.calibration = "platt";
  auto base = RunCrossValidation(SmallCorpus(), o);
  ASSERT_TRUE(base.ok()) << base.status().ToString();
  int k = 0;
  while (k < 3 && base->folds[k].calibration_failed()) ++k;
  ASSERT_LT(k, 3) << "no fold's Platt fit succeeded on the unflipped corpus";
  EXPECT_GT(base->folds[k].calib_a, 0.0);
  const std::vector<std::string> val = base->folds[k].validation_ids;
  std::vector<InteractionData> flipped = SmallCorpus();
  for (InteractionData& d : flipped) {
    if (std::find(val.begin(), val.end(), d.id) == val.end()) continue;
    for (int8_t& l : d.labels.label)
      if (l == 0 || l == 1) l = static_cast<int8_t>(1 - l);
  }
  auto r = RunCrossValidation(flipped, o);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  const FoldResult& fk = r->folds[k];
  ASSERT_TRUE(fk.calibration_failed()) << fk.calibration;
  EXPECT_NE(fk.calibration.find("Platt scaling"), std::string::npos) << fk.calibration;
  EXPECT_NE(fk.calibration.find("--calibration temperature|none"), std::string::npos)
      << fk.calibration;
  EXPECT_EQ(fk.calib_a, 1.0);
  EXPECT_EQ(fk.calib_b, 0.0);
  EXPECT_EQ(fk.threshold, 0.5);
  EXPECT_GE(r->calibration_failed_folds, 1);
  // Its scores are exactly those of the same run without calibration, and so its decisions.
  o.calibration = "none";
  auto none = RunCrossValidation(flipped, o);
  ASSERT_TRUE(none.ok());
  ASSERT_EQ(none->predictions.size(), r->predictions.size());
  for (size_t i = 0; i < r->predictions.size(); ++i) {
    if (r->predictions[i].fold != k) continue;
    ASSERT_EQ(r->predictions[i].p_sed, none->predictions[i].p_sed) << i;
  }
  EXPECT_EQ(fk.accuracy, none->folds[k].accuracy);
  // The reports say it.
  const nlohmann::json j = CvResultToJson(*r, flipped);
  EXPECT_EQ(j["folds"][k]["calibration"], fk.calibration);
  EXPECT_EQ(j["calibration_failed_folds"], r->calibration_failed_folds);
  std::ostringstream text;
  PrintCvResult(*r, text);
  EXPECT_NE(
      text.str().find("fold " + std::to_string(k + 1) + ": calibration: failed: Platt scaling"),
      std::string::npos)
      << text.str();
}

// Leave-one-interaction-out on 12 interactions: 12 folds, each testing one interaction that is in
// neither its training nor its validation split, the validation split drawn from the other 11.
TEST(CvTest, LeaveOneOutTestsEachInteractionAloneOnAModelThatNeverSawIt) {
  static const std::vector<InteractionData>* twelve = [] {
    const std::string dir = ::testing::TempDir() + "/sedmon_cv_test_loo";
    std::filesystem::remove_all(dir);
    SynthOptions o;
    o.interactions = 12;
    o.seed = 3;
    o.duration_scale = 0.15;
    EXPECT_TRUE(WriteSynthCorpus(o, dir, nullptr).ok());
    auto loaded = LoadCorpus(dir, CorpusOptions{});
    EXPECT_TRUE(loaded.ok()) << loaded.status().ToString();
    std::filesystem::remove_all(dir);
    return new std::vector<InteractionData>(std::move(*loaded));
  }();
  CvOptions o = LrOptions();
  o.calibration = "platt";  // the default: a fold it cannot fit is reported, not fatal
  o.leave_one_out = true;
  o.folds = 3;  // ignored
  auto r = RunCrossValidation(*twelve, o);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  ASSERT_EQ(r->folds.size(), 12u);
  EXPECT_EQ(r->options.folds, 12);
  std::set<std::string> tested;
  for (const FoldResult& f : r->folds) {
    ASSERT_EQ(f.test_ids.size(), 1u);
    EXPECT_TRUE(tested.insert(f.test_ids[0]).second);
    EXPECT_EQ(f.train_ids.size() + f.validation_ids.size(), 11u);
    EXPECT_EQ(f.validation_ids.size(), 1u);  // round(10 % of 11)
    for (const auto& ids : {f.train_ids, f.validation_ids})
      EXPECT_EQ(std::find(ids.begin(), ids.end(), f.test_ids[0]), ids.end()) << f.fold;
  }
  EXPECT_EQ(tested.size(), 12u);
  EXPECT_GT(r->pooled_auc, 0.6);
  EXPECT_GE(r->auc_folds, 1);
  const nlohmann::json j = CvResultToJson(*r, *twelve);
  EXPECT_EQ(j["fold_scheme"], "leave-one-interaction-out");
  EXPECT_EQ(j["folds_count"], 12);
  std::ostringstream text;
  PrintCvResult(*r, text);
  EXPECT_NE(text.str().find("leave-one-interaction-out (12 folds)"), std::string::npos);
}

TEST(CvTest, SameSeedSameResult) {
  const auto& corpus = SmallCorpus();
  auto a = RunCrossValidation(corpus, LrOptions());
  auto b = RunCrossValidation(corpus, LrOptions());
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->accuracy_mean, b->accuracy_mean);
  EXPECT_EQ(a->auc_mean, b->auc_mean);
  ASSERT_EQ(a->predictions.size(), b->predictions.size());
  for (size_t i = 0; i < a->predictions.size(); ++i) {
    EXPECT_EQ(a->predictions[i].p_sed, b->predictions[i].p_sed);
  }
}

TEST(CvTest, RejectsBadWindowsAndTooFewInteractions) {
  CvOptions o = LrOptions();
  o.spec = WindowSpec{1.0, 1.5};
  EXPECT_EQ(RunCrossValidation(SmallCorpus(), o).status().code(), StatusCode::kInvalidArgument);
  o = LrOptions();
  o.folds = 20;
  Status s = RunCrossValidation(SmallCorpus(), o).status();
  EXPECT_NE(s.message().find("more labelled interactions than folds"), std::string::npos)
      << s.message();
}

TEST(FeatureSetTest, ParsesNamesAndCountsTheFeaturesUsed) {
  auto all = ParseFeatureSet("all", "");
  ASSERT_TRUE(all.ok());
  EXPECT_TRUE(all->all());
  auto means = ParseFeatureSet("means", "");
  ASSERT_TRUE(means.ok());
  EXPECT_EQ(means->used_count(), kNumRawFeatures);
  const auto used = means->Used();
  EXPECT_TRUE(used[feat::kAU12]);
  EXPECT_FALSE(used[kNumRawFeatures + feat::kAU12]);
  // Given in any order, kept in stream order: openface (22) and dialog (3), means and variances.
  auto two = ParseFeatureSet("all", "dialog,openface");
  ASSERT_TRUE(two.ok());
  EXPECT_EQ(two->used_count(), 2 * (22 + 3));
  EXPECT_EQ(two->ToJson()["streams"], nlohmann::json({"openface", "dialog"}));
  EXPECT_FALSE(two->Used()[feat::kSonarFront]);
  EXPECT_EQ(WithoutStream(*two, StreamId::kDialog).used_count(), 2 * 22);
  EXPECT_EQ(WithoutStream(*all, StreamId::kRobot).used_count(), kNumBlockFeatures - 2 * 7);
  EXPECT_NE(ParseFeatureSet("var", "").status().message().find("'all' or 'means'"),
            std::string::npos);
  EXPECT_NE(ParseFeatureSet("all", "face").status().message().find("unknown stream 'face'"),
            std::string::npos);
  EXPECT_FALSE(ParseFeatureSet("all", "robot,robot").ok());
}

// A left-out feature is missing for the model and the baselines alike: the folds' normalisers see
// it nowhere, the best single feature is never one of them, and the scores change.
TEST(CvTest, FeatureSetHidesTheLeftOutFeaturesFromModelAndBaselines) {
  const auto& corpus = SmallCorpus();
  CvOptions o = LrOptions();
  o.bootstrap_resamples = 0;
  auto full = RunCrossValidation(corpus, o);
  ASSERT_TRUE(full.ok()) << full.status().ToString();
  auto set = ParseFeatureSet("means", "openface");
  ASSERT_TRUE(set.ok());
  o.features = *set;
  auto part = RunCrossValidation(corpus, o);
  ASSERT_TRUE(part.ok()) << part.status().ToString();
  const auto used = set->Used();
  const auto& names = BlockFeatureNames();
  for (const FoldResult& f : part->folds) {
    for (int k = 0; k < kNumBlockFeatures; ++k) {
      if (used[k]) continue;
      // Missing everywhere: mean 0, stddev 1 (infer/features/include/sedmon/normalizer.h), whatever
      // the corpus holds.
      EXPECT_EQ(f.stats.mean64()[k], 0.0) << names[k];
      EXPECT_EQ(f.stats.stddev64()[k], 1.0) << names[k];
    }
    ASSERT_STREQ(kBaselineNames[2], "best_feature");
    const BaselineFold& best = f.baselines[2].choice;
    ASSERT_GE(best.feature_index, 0);
    EXPECT_TRUE(used[best.feature_index]) << best.feature;
  }
  ASSERT_EQ(part->predictions.size(), full->predictions.size());  // the same windows
  bool differs = false;
  for (size_t i = 0; i < part->predictions.size(); ++i)
    differs = differs || part->predictions[i].p_sed != full->predictions[i].p_sed;
  EXPECT_TRUE(differs);
  std::ostringstream text;
  PrintCvResult(*part, text);
  EXPECT_NE(text.str().find("features: means of openface (22 of 96 block features)"),
            std::string::npos)
      << text.str();
  // A served model reads every feature from the robot: no export of a restricted one.
  o.export_folds_dir = ::testing::TempDir();
  EXPECT_NE(RunCrossValidation(corpus, o).status().message().find("--export-folds"),
            std::string::npos);
}

// --lr-c auto keeps, per fold, the C of the grid with the highest inner AUC, and trains with it:
// fold 1's scores are those of a run with that C fixed.
TEST(CvTest, LrCAutoTrainsWithTheBestInnerCrossValidatedC) {
  const auto& corpus = SmallCorpus();
  CvOptions o = LrOptions();
  o.bootstrap_resamples = 0;
  o.lr_c_auto = true;
  o.hp.lbfgs_max_iter = 25;  // 8 values x 3 inner folds per fold: kept short
  auto r = RunCrossValidation(corpus, o);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  for (const FoldResult& f : r->folds) {
    ASSERT_EQ(f.lr_c_search.size(), DefaultLrCGrid().size());
    auto best = std::max_element(f.lr_c_search.begin(), f.lr_c_search.end(),
                                 [](const auto& a, const auto& b) { return a.second < b.second; });
    EXPECT_EQ(f.lr_c, best->first);
  }
  CvOptions fixed = LrOptions();
  fixed.bootstrap_resamples = 0;
  fixed.hp.lbfgs_max_iter = 25;
  fixed.hp.lr_c = r->folds[0].lr_c;
  auto g = RunCrossValidation(corpus, fixed);
  ASSERT_TRUE(g.ok());
  ASSERT_EQ(g->predictions.size(), r->predictions.size());
  int compared = 0;
  for (size_t i = 0; i < r->predictions.size(); ++i) {
    if (r->predictions[i].fold != 0) continue;
    EXPECT_EQ(r->predictions[i].p_sed, g->predictions[i].p_sed);
    ++compared;
  }
  EXPECT_GT(compared, 0);
}

// A small network run: 2 epochs of a DNN, enough for the seed to matter.
CvOptions DnnOptions() {
  CvOptions o = LrOptions();
  o.kind = models::ModelKind::kDnn;
  o.hp.max_epochs = 2;
  o.hp.patience = 0;
  o.hp.threads = 1;
  o.bootstrap_resamples = 200;
  o.balanced_draws = 3;
  return o;
}

// --seeds 3: three runs on the same folds and validation splits, each the run one seed would give
// with the folds of the first, and the spread between them in the result and the JSON.
TEST(CvTest, SeedsRepeatTheCrossValidationOnTheSameFolds) {
  const auto& corpus = SmallCorpus();
  CvOptions o = DnnOptions();
  o.seeds = 3;
  auto r = RunCrossValidation(corpus, o);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  ASSERT_EQ(r->seed_runs.size(), 3u);
  ASSERT_EQ(r->folds.size(), 9u);
  for (int k = 0; k < 3; ++k) {
    EXPECT_EQ(r->seed_runs[k].seed, 11u + k);
    for (int f = 0; f < 3; ++f) {
      const FoldResult& a = r->folds[f];
      const FoldResult& b = r->folds[3 * k + f];
      EXPECT_EQ(b.seed, 11u + k);
      EXPECT_EQ(b.fold, f);
      EXPECT_EQ(a.test_ids, b.test_ids);
      EXPECT_EQ(a.validation_ids, b.validation_ids);
    }
  }
  // The second seed alone, on the first seed's folds, is the second run exactly.
  CvOptions one = DnnOptions();
  one.seed = 12;
  one.fold_seed = 11;
  auto second = RunCrossValidation(corpus, one);
  ASSERT_TRUE(second.ok()) << second.status().ToString();
  EXPECT_EQ(second->accuracy_mean, r->seed_runs[1].accuracy_mean);
  EXPECT_EQ(second->auc_mean, r->seed_runs[1].auc_mean);
  // Training differs between seeds: the runs' AUCs are not all the same, and the sd between
  // seeds is the sd of the runs' means.
  std::vector<double> aucs;
  for (const SeedRun& s : r->seed_runs) aucs.push_back(s.auc_mean);
  double mean = (aucs[0] + aucs[1] + aucs[2]) / 3, ss = 0;
  for (double a : aucs) ss += (a - mean) * (a - mean);
  EXPECT_GT(ss, 0.0);
  EXPECT_NEAR(r->auc_mean, mean, 1e-12);
  EXPECT_NEAR(r->auc_seed_sd, std::sqrt(ss / 2), 1e-12);
  EXPECT_EQ(r->predictions.size(), 3 * second->predictions.size());

  const nlohmann::json j = CvResultToJson(*r, corpus);
  ASSERT_EQ(j["seeds"].size(), 3u);
  EXPECT_EQ(j["seeds_count"], 3);
  EXPECT_EQ(j["fold_seed"], 11);
  EXPECT_EQ(j["seeds"][1]["seed"], 12);
  EXPECT_DOUBLE_EQ(j["seeds"][1]["auc"]["mean"].get<double>(), aucs[1]);
  EXPECT_DOUBLE_EQ(j["between_seeds"]["auc"]["sd"].get<double>(), r->auc_seed_sd);
  EXPECT_DOUBLE_EQ(j["auc"]["seed_sd"].get<double>(), r->auc_seed_sd);
  EXPECT_EQ(j["folds"].size(), 9u);
  EXPECT_EQ(j["folds"][4]["seed"], 12);
  EXPECT_TRUE(j["intervals"]["seeds_resampled"].get<bool>());
  EXPECT_TRUE(j["seeds"][0].contains("intervals"));
  std::ostringstream text;
  PrintCvResult(*r, text);
  EXPECT_NE(text.str().find("3 seeds (11 to 13) on the same folds"), std::string::npos)
      << text.str();
  EXPECT_NE(text.str().find("between seeds"), std::string::npos);
  EXPECT_NE(text.str().find("training seeds (training randomness included)"), std::string::npos);
  std::ostringstream csv;
  WritePredictionsCsv(*r, corpus, csv);
  EXPECT_EQ(csv.str().rfind("interaction,t,t_label,annotated,p_sed,fold,seed\n", 0), 0u);

  o.seeds = 0;
  EXPECT_NE(RunCrossValidation(corpus, o).status().message().find("--seeds"), std::string::npos);
}

TEST(CvTest, ModeShareAndCollapseMeasures) {
  EXPECT_EQ(ModeShare({}), 0.0);
  EXPECT_DOUBLE_EQ(ModeShare({0.1f, 0.2f, 0.2f, 0.3f}), 0.5);
  // Units: 0 dead on every window, 1 alive on one window; both 0 on windows 0 and 2.
  const torch::Tensor h =
      torch::tensor({0.0f, 0.0f, 0.0f, 2.0f, 0.0f, 0.0f, 0.0f, 1.0f}).view({4, 2});
  const CollapseMeasures c = MeasureCollapse({0.3f, 0.6f, 0.3f, 0.5f}, h, 0.5);
  EXPECT_DOUBLE_EQ(c.mode_share, 0.5);
  EXPECT_FLOAT_EQ(c.mode_p, 0.3f);
  EXPECT_EQ(c.distinct_scores, 3);
  EXPECT_EQ(c.hidden_units, 2);
  EXPECT_EQ(c.dead_units, 1);
  EXPECT_DOUBLE_EQ(c.all_dead_share, 0.5);
  EXPECT_TRUE(c.collapsed);
  EXPECT_FALSE(MeasureCollapse({0.3f, 0.6f, 0.3f, 0.5f}, h, 0.51).collapsed);
}

// An absurd learning rate kills the network: its folds are flagged collapsed in the result, the
// text and the JSON; logistic regression on the same folds is not. --restarts re-initialises the
// collapsed networks and says so.
TEST(CvTest, ACollapsedNetworkIsFlaggedAndRestarted) {
  const auto& corpus = SmallCorpus();
  auto lr = RunCrossValidation(corpus, LrOptions());
  ASSERT_TRUE(lr.ok());
  EXPECT_EQ(lr->collapsed_folds, 0);
  for (const FoldResult& f : lr->folds) {
    EXPECT_LT(f.collapse.excess_share(), 0.1) << f.fold;
    EXPECT_EQ(f.collapse.hidden_units, 0);
  }
  CvOptions o = DnnOptions();
  o.hp.learning_rate = 1e4;
  o.bootstrap_resamples = 0;
  auto r = RunCrossValidation(corpus, o);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_GT(r->collapsed_folds, 0);
  const nlohmann::json j = CvResultToJson(*r, corpus);
  EXPECT_EQ(j["collapse"]["collapsed_folds"], r->collapsed_folds);
  std::ostringstream text;
  PrintCvResult(*r, text);
  EXPECT_NE(text.str().find("COLLAPSE: "), std::string::npos) << text.str();
  for (size_t k = 0; k < r->folds.size(); ++k) {
    const FoldResult& f = r->folds[k];
    EXPECT_EQ(j["folds"][k]["collapsed"].get<bool>(), f.collapse.collapsed);
    EXPECT_EQ(f.collapse.hidden_units, 2);
    EXPECT_EQ(f.restarts, 0);
    if (!f.collapse.collapsed) continue;
    EXPECT_GE(f.collapse.excess_share(), 0.1);
    EXPECT_NE(text.str().find("fold " + std::to_string(f.fold + 1) + ": "), std::string::npos);
  }
  o.restarts = 2;
  auto again = RunCrossValidation(corpus, o);
  ASSERT_TRUE(again.ok()) << again.status().ToString();
  std::ostringstream text2;
  PrintCvResult(*again, text2);
  int restarted = 0;
  for (const FoldResult& f : again->folds) {
    ASSERT_EQ(f.attempt_validation_mode_share.size(), static_cast<size_t>(f.restarts) + 1);
    // Restarted exactly while the validation scores collapsed, at most twice.
    for (int a = 0; a < f.restarts; ++a) {
      EXPECT_GE(f.attempt_validation_mode_share[a], 0.1);
    }
    if (f.restarts < 2) {
      EXPECT_LT(f.attempt_validation_mode_share.back(), 0.1);
    }
    restarted += f.restarts > 0 ? 1 : 0;
  }
  EXPECT_GT(restarted, 0);
  EXPECT_NE(text2.str().find("re-initialised"), std::string::npos) << text2.str();
  o.restarts = -1;
  EXPECT_NE(RunCrossValidation(corpus, o).status().message().find("--restarts"), std::string::npos);
}

// A network killed by an absurd learning rate outputs 0 and 0 from its relu2 head on many windows:
// their logits tie and p(SED) is the threshold. The tie rule decides them: SED under `sed`,
// engaged under `engaged`, in every fold's confusion, and the JSON names the rule.
TEST(CvTest, TheTieRuleDecidesTiedWindows) {
  const auto& corpus = SmallCorpus();
  CvOptions o = DnnOptions();
  o.hp.learning_rate = 1e4;
  o.hp.max_epochs = 1;
  o.calibration = "none";
  o.bootstrap_resamples = 0;
  int fully_tied = 0;
  for (const char* rule : {"sed", "engaged"}) {
    o.hp.tie_rule = rule;
    auto r = RunCrossValidation(corpus, o);
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    EXPECT_EQ(CvResultToJson(*r, corpus)["tie_rule"], rule);
    EXPECT_GT(r->test_ties, 0) << rule;
    for (const FoldResult& f : r->folds) {
      if (f.test_ties != f.test_windows) continue;  // every test window tied
      ++fully_tied;
      if (std::string(rule) == "sed") {
        EXPECT_EQ(f.confusion.tn + f.confusion.fn, 0.0) << "fold " << f.fold;
      } else {
        EXPECT_EQ(f.confusion.tp + f.confusion.fp, 0.0) << "fold " << f.fold;
      }
    }
  }
  EXPECT_GT(fully_tied, 0) << "no fold had every test window tied: the test shows nothing";
}

}  // namespace
}  // namespace sed
