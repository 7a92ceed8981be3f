#pragma once
// Baselines beside every cross-validated model: what a model must beat to be worth its parameters,
// scored on the same test windows of the same folds. With 20-40 people a single cue often beats a
// network that overfits, and a report without baselines hides that. Every choice a baseline makes
// (a direction, a feature, a threshold, weights) is made on the fold's training interactions only:
// choosing on the test fold would be a leak (tests/train/baselines_test.cc plants a feature that
// is perfect on one test fold only and checks it is not chosen there).
//   chance        a seeded uniform random score per window (expected AUC, accuracy, F1 0.5);
//   time          seconds since the interaction's first block at the labelled block;
//   best_feature  the window mean of one of the 96 block features (normalised with the fold's
//                 statistics), identity and direction chosen by training-fold AUC;
//   means_lr      logistic regression (the lr model's settings) on the window means of the 48 block
//                 means: 48 values instead of the window's blocks x 96.
// time and best_feature decide at the threshold that maximises balanced accuracy on the training
// windows; means_lr at p = 0.5 (class-weighted, like lr); chance at 0.5.
// Thread-safety: FoldBaselines trains a logistic regression (torch's global thread count): one
// call at a time per process.

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "sedmon/corpus.h"
#include "sedmon/hyper_params.h"
#include "sedmon/normalizer.h"
#include "sedmon/status.h"
#include "sedmon/windows.h"

namespace sed {

constexpr int kNumBaselines = 4;
// In this order everywhere (reports, PredictionRow::baseline_p).
extern const std::array<const char*, kNumBaselines> kBaselineNames;

struct BaselineFold {
  std::string name;
  // best_feature: the chosen block feature's name; time: "seconds since start"; others empty.
  std::string feature;
  int feature_index = -1;     // best_feature: index into BlockFeatureNames()
  int direction = 1;          // +1: a higher value means SED; -1: a lower one
  double train_auc = 0;       // time, best_feature: of the chosen direction on the training windows
  double threshold = 0.5;     // decide SED when the score >= threshold
  std::vector<float> test_p;  // the score of each test window, in the order given
};

struct BaselineOptions {
  models::HyperParams lr;  // means_lr: lr_c, lbfgs_*, class_weights, threads, seed
  uint64_t seed = 1;       // chance
};

// REQUIRES: both windows lists non-empty; `stats` fitted on the training interactions. Returns the
// kNumBaselines baselines in kBaselineNames order.
StatusOr<std::vector<BaselineFold>> FoldBaselines(const std::vector<InteractionData>& corpus,
                                                  const std::vector<WindowRef>& train,
                                                  const std::vector<WindowRef>& test,
                                                  const Normalizer& stats, const WindowSpec& spec,
                                                  const BaselineOptions& options);

// The threshold that maximises balanced accuracy of `score >= threshold` on (score, y): a midpoint
// between two distinct scores, or below the lowest. Exposed for tests.
double BestBalancedThreshold(const std::vector<float>& score, const std::vector<int8_t>& y);

}  // namespace sed
