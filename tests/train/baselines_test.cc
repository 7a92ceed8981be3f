#include "sedmon/baselines.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <random>

#include "sedmon/cv.h"
#include "sedmon/features.h"
#include "sedmon/metrics.h"
#include "sedmon/synth.h"

namespace sed {
namespace {

TEST(BaselinesTest, BestBalancedThresholdSplitsTheClasses) {
  // SED scores 3, 4, 5; engaged 1, 2, 3.5: the best cut is between 2 and 3 (balanced accuracy 5/6
  // ties with the cut between 3.5 and 4; the lower one is kept).
  const std::vector<float> s = {1, 2, 3.5f, 3, 4, 5};
  const std::vector<int8_t> y = {0, 0, 0, 1, 1, 1};
  EXPECT_DOUBLE_EQ(BestBalancedThreshold(s, y), 2.5);
  // Perfectly separated: the midpoint.
  EXPECT_DOUBLE_EQ(BestBalancedThreshold({0, 1, 10, 11}, {0, 0, 1, 1}), 5.5);
  // One class only: no information, 0.5.
  EXPECT_DOUBLE_EQ(BestBalancedThreshold({1, 2}, {1, 1}), 0.5);
}

// The best single feature is chosen without looking at the test folds. A feature is planted to be
// perfect on the interactions of test fold 1 only (it equals their labels there) and noise
// everywhere else: a selection that looked at the test fold would take it on fold 1 (test AUC 1).
// On fold 1 it must not be chosen; on folds 2 and 3, whose training folds hold those interactions,
// it is (the control: the planted signal is strong enough to be seen where seeing it is allowed).
TEST(BaselinesTest, AFeaturePerfectOnOneTestFoldOnlyIsNotChosenThere) {
  const std::string dir = ::testing::TempDir() + "/sedmon_baselines_test_corpus";
  std::filesystem::remove_all(dir);
  SynthOptions so;
  so.interactions = 9;
  so.seed = 5;
  so.duration_scale = 0.25;
  ASSERT_TRUE(WriteSynthCorpus(so, dir, nullptr).ok());
  auto loaded = LoadCorpus(dir, CorpusOptions{});
  ASSERT_TRUE(loaded.ok()) << loaded.status().ToString();
  std::filesystem::remove_all(dir);
  std::vector<InteractionData> corpus = std::move(*loaded);

  CvOptions o;
  o.kind = models::ModelKind::kLogReg;
  o.spec = WindowSpec{0.0, 0.0};  // one block per window: its window mean is the block's value
  o.folds = 3;
  o.seed = 11;
  o.hp.lbfgs_max_iter = 100;
  const std::vector<int> fold_of = AssignFolds(corpus, o.folds, o.seed);
  const int planted = kNumBlockFeatures - 1;
  const std::string planted_name = BlockFeatureNames()[planted];
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<float> noise(0.0f, 1.0f);
  for (size_t i = 0; i < corpus.size(); ++i) {
    InteractionData& d = corpus[i];
    for (size_t k = 0; k < d.blocks.size(); ++k) {
      const int8_t label = d.has_labels ? d.labels.label[k] : kNoLabel;
      d.blocks[k].features[planted] = fold_of[i] == 0 ? (label == 1 ? 1.0f : 0.0f) : noise(rng);
    }
  }
  auto r = RunCrossValidation(corpus, o);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  ASSERT_EQ(r->folds.size(), 3u);

  const BaselineResult& f1 = r->folds[0].baselines[2];
  EXPECT_EQ(f1.choice.name, "best_feature");
  EXPECT_NE(f1.choice.feature, planted_name) << "chosen by looking at the test fold";
  EXPECT_LT(f1.auc, 1.0);
  // What the leak would have found: the planted feature is perfect on this test fold.
  std::vector<float> p;
  std::vector<int8_t> y;
  for (const PredictionRow& row : r->predictions) {
    if (row.fold != 0) continue;
    const auto& blocks = corpus[row.interaction].blocks;
    const Block& b =
        blocks[static_cast<size_t>(std::llround(row.t / kBlockSeconds) - blocks.front().index)];
    p.push_back(b.features[planted]);
    y.push_back(row.label);
  }
  EXPECT_EQ(RocAuc(p, y), 1.0);
  // The control: where the planted interactions are training data, the planted feature is seen
  // (fold 2 here; fold 3's training folds hold a real feature, sonar_front_mean, that separates
  // the classes even better on this small corpus: train AUC 0.96 against the plant's ~0.9).
  int planted_chosen = 0;
  for (int k : {1, 2}) {
    const BaselineFold& c = r->folds[k].baselines[2].choice;
    if (c.feature != planted_name) continue;
    ++planted_chosen;
    EXPECT_EQ(c.direction, 1);
    EXPECT_GT(c.train_auc, 0.75) << "fold " << k + 1;
  }
  EXPECT_GE(planted_chosen, 1) << "the planted feature is chosen nowhere: the test proves nothing";
  // The report holds all four, with the chosen feature's name and direction.
  const nlohmann::json j = CvResultToJson(*r, corpus);
  for (const char* name : kBaselineNames) {
    ASSERT_TRUE(j["baselines"].contains(name)) << name;
    EXPECT_TRUE(j["baselines"][name].contains("pooled_auc")) << name;
  }
  EXPECT_EQ(j["folds"][0]["baselines"]["best_feature"]["feature"], f1.choice.feature);
  EXPECT_EQ(j["folds"][1]["baselines"]["best_feature"]["feature"],
            r->folds[1].baselines[2].choice.feature);
  EXPECT_TRUE(j["folds"][1]["baselines"]["best_feature"].contains("direction"));
  EXPECT_EQ(j["folds"][0]["baselines"]["time"]["feature"], "seconds since start");
  // Chance is chance: a random score gives an AUC near 0.5 on these thousands of windows.
  EXPECT_NEAR(r->baselines[0].pooled_auc, 0.5, 0.05);
}

}  // namespace
}  // namespace sed
