#pragma once
// The paper's evaluation protocol (section 5.5): k-fold cross-validation split by interaction (no
// user in both training and test), single- and multi-party interactions together. In each fold:
//   1. 10% of the training interactions are held out for validation (early stopping, calibration);
//   2. imputation and normalisation statistics are fitted on the training folds' usable blocks only
//      (never on test data: tests/train/cv_test.cc proves it);
//   3. the model is trained, its p(SED) calibrated on the validation split (Platt by default). A
//      fold whose calibration cannot be fitted keeps its uncalibrated scores and says so
//      (FoldResult::calibration); its decisions are the same either way (docs/models.md);
//   4. the test windows are scored: accuracy and macro F1 on balanced test sets (averaged over
//      draws), AUC on the full test set, the balanced confusion matrix, calibration error;
//   5. the same test windows are scored by the baselines (train/eval/include/sedmon/baselines.h),
//   whose every choice is
//      made on the fold's training interactions (training and validation);
//   6. collapse is measured on the test windows (CollapseMeasures) and a fold past
//      CvOptions::collapse_share is flagged; with `restarts` a network whose validation scores
//      collapse is re-initialised (a fresh seed) before it is ever tested.
// Seeds (CvOptions::seeds): the whole cross-validation is repeated with seeds seed, seed + 1, ...
// on the same folds and validation splits (fold_seed), so the spread between the runs is the
// training's randomness (initialisation, batch order, dropout) and the balanced draws', nothing
// else; the result holds every run and the spread between them.
// Thread-safety: one call at a time per process (training sets torch's global thread count).

#include <array>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "sedmon/baselines.h"
#include "sedmon/bootstrap.h"
#include "sedmon/corpus.h"
#include "sedmon/feature_set.h"
#include "sedmon/hyper_params.h"
#include "sedmon/metrics.h"
#include "sedmon/model.h"
#include "sedmon/model_info.h"
#include "sedmon/windows.h"

namespace sed {

struct CvOptions {
  std::string protocol = "sedmon";  // the preset the settings were resolved from
                                    // (train/eval/include/sedmon/protocol.h)
  models::ModelKind kind = models::ModelKind::kLstm;
  models::HyperParams hp;
  WindowSpec spec;
  int folds = 3;
  // Leave-one-interaction-out: every labelled interaction with a labelled window is a fold of its
  // own (in name order) and `folds` is ignored (set to their number in CvResult::options). The
  // validation split is drawn from the other interactions, as in k-fold.
  bool leave_one_out = false;
  // 95 % intervals of the pooled AUC, balanced accuracy and F1 of the model and each baseline, and
  // of the paired difference model - best baseline, from this many resamples of the test
  // interactions (train/eval/include/sedmon/bootstrap.h); 0 = none.
  int bootstrap_resamples = 1000;
  // Training (initialisation, batch order, dropout), balanced draws, baselines, bootstrap.
  uint64_t seed = 1;
  // Fold assignment and validation split; unset: `seed` (the single seed of before --fold-seed).
  std::optional<uint64_t> fold_seed;
  uint64_t FoldSeed() const { return fold_seed ? *fold_seed : seed; }
  // The whole cross-validation once per seed seed, seed + 1, ..., seed + seeds - 1, every run on
  // the folds of FoldSeed() (with seeds > 1 and no fold_seed: the first seed's).
  int seeds = 1;
  // A network whose share of validation windows on its most common p(SED) (beyond identical input
  // windows: CollapseMeasures::excess_share) reaches collapse_share is re-initialised with another
  // seed (seed + 1000003 * attempt) and trained again, at most this many times; the fold says how
  // many it took (FoldResult::restarts). 0: never (the paper).
  int restarts = 0;
  // A fold is flagged collapsed when this share of its test windows (or more), beyond windows with
  // identical inputs, get one same p(SED) (CollapseMeasures): a network whose last layer is dead
  // for them emits its bias.
  double collapse_share = 0.1;
  double validation_fraction = 0.1;
  int balanced_draws = 10;
  // "platt" (default), "temperature" or "none". Decisions are taken at the model's threshold, where
  // the uncalibrated classes tie (0.5 without calibration), so calibration changes no decision.
  std::string calibration = "platt";
  // Set: each fold's model is also written as DIR/fold<k>.pt (k from 1), the module its test
  // windows were scored with, with fit's metadata: `train_sed predict` with it on the fold's test
  // interactions gives the fold's predictions (tests/python/cv_predict_test.py).
  std::string export_folds_dir;
  InputMapping input = InputMapping::Default();  // recorded in exported fold models
  // How the corpus was read: recorded in the report ("data") and in exported fold models.
  CorpusOptions reading;
  // The block features the models and baselines see (train/eval/include/sedmon/feature_set.h); the
  // others are set missing in a copy of the corpus. Not with export_folds_dir (the module would
  // read them live).
  FeatureSet features;
  // Logistic regression's C chosen per fold by an inner cross-validation over the fold's training
  // interactions (SplitOptions::lr_c_grid), instead of hp.lr_c.
  bool lr_c_auto = false;
};

struct PredictionRow {
  int interaction;  // index into the corpus
  double t, t_label;
  int8_t label;
  float p_sed;
  int fold;
  std::array<float, kNumBaselines> baseline_p{};  // kBaselineNames order
  int seed_index = 0;  // CvOptions::seeds: which run (0 = the first seed)
};

// How far a fold's network collapsed onto few outputs, measured on its test windows.
struct CollapseMeasures {
  double mode_share = 0;        // share of the windows on the most common p(SED)
  double mode_p = 0;            // that p(SED)
  int64_t distinct_scores = 0;  // distinct p(SED) values
  // The last hidden layer (its outputs are what the output layer, or with the relu2 head the
  // softmax, reads): units exactly 0 on every window, and the share of windows on which every
  // unit is 0 (the net then emits its bias). hidden_units 0: no hidden layer (lr).
  int hidden_units = 0, dead_units = 0;
  double all_dead_share = 0;
  // Windows with identical inputs get the same score from any model (e.g. windows whose streams
  // are all missing, imputed alike): the largest group of identical input windows among those on
  // the most common p(SED), as a share of all windows. The excess, mode_share - same_input_share,
  // is what the network itself merged.
  double same_input_share = 0;
  double excess_share() const { return mode_share - same_input_share; }
  bool collapsed = false;  // excess_share() >= CvOptions::collapse_share
};
// `p` the windows' p(SED); `hidden` [N, H] the last hidden layer's outputs (undefined: none);
// `inputs` [N, ...] the windows the scores were computed from (undefined: all taken as distinct).
CollapseMeasures MeasureCollapse(const std::vector<float>& p, const at::Tensor& hidden,
                                 double collapse_share);
CollapseMeasures MeasureCollapse(const std::vector<float>& p, const at::Tensor& hidden,
                                 const at::Tensor& inputs, double collapse_share);
// The share of `p` on its most common value (0 when empty).
double ModeShare(const std::vector<float>& p);

// One baseline on one fold's test windows, decided and drawn as the model is.
struct BaselineResult {
  BaselineFold choice;  // what was chosen on the training folds (test_p emptied once stored)
  double accuracy = 0, f1 = 0, auc = 0;
};

struct FoldResult {
  int fold = 0;
  std::vector<std::string> train_ids, validation_ids, test_ids;
  int64_t train_windows = 0, validation_windows = 0, test_windows = 0;
  double train_sed_fraction = 0;
  double accuracy = 0, f1 = 0, auc = 0, ece = 0, seconds = 0;
  double calib_a = 1, calib_b = 0, threshold = 0.5;
  double validation_auc = 0;  // of the uncalibrated scores, on the validation split
  // The method applied ("platt", "temperature", "none"), or "failed: <reason>" when it could not be
  // fitted: the fold then reports its uncalibrated scores (calib_a 1, calib_b 0, threshold 0.5).
  std::string calibration;
  bool calibration_failed() const { return calibration.rfind("failed", 0) == 0; }
  int64_t test_ties = 0;                  // test windows whose two logits are equal (decided SED)
  Confusion confusion;                    // balanced, mean over draws
  std::vector<BaselineResult> baselines;  // kBaselineNames order
  double lr_c = 0;                        // the C trained with (lr)
  std::vector<std::pair<double, double>> lr_c_search;  // CvOptions::lr_c_auto: (C, inner AUC)
  Normalizer stats;                                    // fitted on the training interactions
  nlohmann::json history;
  uint64_t seed = 0;  // the run's seed (CvOptions::seed + k); training used seed + fold
  CollapseMeasures collapse;
  // Re-initialisations (CvOptions::restarts) and the validation mode share of every attempt.
  int restarts = 0;
  std::vector<double> attempt_validation_mode_share;
};

// One run of a multi-seed cross-validation (CvOptions::seeds), summarised.
struct SeedRun {
  uint64_t seed = 0;
  double accuracy_mean = 0, accuracy_sd = 0, f1_mean = 0, f1_sd = 0, auc_mean = 0, auc_sd = 0;
  double pooled_auc = 0, auc_for_intervals = 0, ece = 0;
  int collapsed_folds = 0, restarted_folds = 0;
  int64_t test_ties = 0;
  BootstrapResult bootstrap;  // this run's own intervals (interactions only)
  int best_baseline = 1;
};

struct CvResult {
  CvOptions options;
  std::vector<FoldResult> folds;
  // Means over the folds where the metric is defined (a test fold without one of the classes has
  // no AUC, accuracy or F1: common with leave-one-out); `*_folds` says over how many.
  double accuracy_mean = 0, accuracy_sd = 0, f1_mean = 0, f1_sd = 0, auc_mean = 0, auc_sd = 0;
  int accuracy_folds = 0, auc_folds = 0;
  double pooled_auc = 0;  // over every test window of every fold
  struct BaselineSummary {
    std::string name;
    double accuracy_mean = 0, accuracy_sd = 0, f1_mean = 0, f1_sd = 0, auc_mean = 0, auc_sd = 0;
    double pooled_auc = 0;
    double auc_for_intervals = 0;  // as CvResult::auc_for_intervals
  };
  std::vector<BaselineSummary> baselines;  // kBaselineNames order
  // The AUC the intervals are about: over (SED, engaged) pairs of one fold (k-fold; pairs weighted
  // alike, so folds count by their pairs), pooled over the folds with leave-one-out.
  double auc_for_intervals = 0;
  // The baseline other than chance with the highest auc_for_intervals: the one the model is
  // compared with. Chosen on the test results, which favours the baseline, not the model.
  int best_baseline = 1;
  // Scorer 0 is the model, scorer 1 + b baseline b; differences against the best baseline.
  // Empty (resamples 0) when options.bootstrap_resamples is 0.
  BootstrapResult bootstrap;
  // The model beats the best baseline: the AUC difference's interval lies above 0.
  bool beats_best_baseline() const {
    return bootstrap.resamples > 0 && bootstrap.difference[0][kAuc].lo > 0;
  }
  double ece = 0;         // over all test predictions
  int64_t test_ties = 0;  // summed over folds
  int calibration_failed_folds = 0;
  Confusion confusion;      // summed over folds
  int collapsed_folds = 0;  // FoldResult::collapse.collapsed
  // CvOptions::seeds > 1: `folds` and `predictions` hold every run (FoldResult::seed,
  // PredictionRow::seed_index), the confusion and ties are summed over them, reliability and roc
  // pooled over them; the means are the mean of the runs' means and the *_sd the mean of their
  // fold sds, beside *_seed_sd, the sd of the runs' means; the bootstrap resamples the seeds with
  // the interactions. One entry per run (one with one seed).
  std::vector<SeedRun> seed_runs;
  double accuracy_seed_sd = 0, f1_seed_sd = 0, auc_seed_sd = 0, pooled_auc_seed_sd = 0,
         auc_for_intervals_seed_sd = 0;
  std::vector<PredictionRow> predictions;
  Reliability reliability;
  std::vector<RocPoint> roc;  // pooled test predictions
};

// Fold of each labelled interaction (by index into corpus); -1 for unlabelled ones. Deterministic
// in (seed, ids): interactions are shuffled then dealt round-robin.
std::vector<int> AssignFolds(const std::vector<InteractionData>& corpus, int folds, uint64_t seed);

struct CvProgress {
  int fold, folds;
  const char* stage;  // "train", "epoch", "evaluate"
  int epoch, max_epochs;
  double train_loss, val_accuracy;
  int seed_index = 0, seeds = 1;  // CvOptions::seeds: which run
};
using CvProgressFn = std::function<void(const CvProgress&)>;

// One training run as the protocol does it, shared by cv (per fold) and fit (whole corpus): fit the
// statistics on `stats_from`, make the labelled windows of `train` and `validation`, train with
// early stopping on validation, calibrate on validation. `progress(nullptr)` announces the start,
// then one call per epoch.
struct SplitOptions {
  models::ModelKind kind;
  models::HyperParams hp;
  WindowSpec spec;
  std::string calibration = "platt";
  // Logistic regression only, when not empty: hp.lr_c is replaced by the value of this grid with
  // the highest AUC over an inner kLrCInnerFolds-fold cross-validation by interaction of `train`
  // (ties: the smaller C, the stronger penalty). The inner folds use the split's normaliser.
  std::vector<double> lr_c_grid;
  int restarts = 0;  // CvOptions::restarts (networks only)
  double collapse_share = 0.1;
};
// TrainedSplit::lr_c_search as reports and model files write it: [{c, inner_auc}].
nlohmann::json LrCSearchJson(const std::vector<std::pair<double, double>>& search);
// --lr-c auto: C from 1e-6 to 10, a decade apart.
const std::vector<double>& DefaultLrCGrid();
constexpr int kLrCInnerFolds = 3;
struct TrainedSplit {
  models::TrainedModel model;
  Normalizer stats;
  int64_t train_windows = 0, validation_windows = 0;
  double train_sed_fraction = 0;
  double validation_auc_raw = 0;    // uncalibrated scores
  std::vector<float> validation_p;  // calibrated (uncalibrated when calibration failed)
  std::vector<int8_t> validation_y;
  // With SplitOptions::lr_c_grid: each C with its inner-cross-validation AUC, and the C kept.
  std::vector<std::pair<double, double>> lr_c_search;
  double lr_c = 0;
  // Not ok: the calibration could not be fitted and the model is left uncalibrated (a = 1, b = 0),
  // which changes no decision. The message names the way out (--calibration temperature|none).
  // cv records it per fold; fit, whose file is served, refuses to export without it.
  Status calibration;
  // SplitOptions::restarts: how many re-initialisations it took, every attempt's share of
  // validation windows on one p(SED) (the last is the model's).
  int restarts = 0;
  std::vector<double> attempt_validation_mode_share;
};
using SplitProgressFn = std::function<void(const models::EpochReport*)>;
StatusOr<TrainedSplit> TrainOnSplit(const std::vector<InteractionData>& corpus,
                                    const std::vector<int>& train,
                                    const std::vector<int>& validation,
                                    const std::vector<int>& stats_from, const SplitOptions& options,
                                    const SplitProgressFn& progress = {});

// What every model file train_sed writes (fit, cv --export-folds) says about how it was trained,
// for models::ExportTorchScript to complete: the window, the tools' input mapping (the daemon's
// transforms), the DIALOG definition and the rest of the corpus reading (provenance "data"), the
// kind, the calibration method, the seed.
ModelInfo ModelMetadata(models::ModelKind kind, const WindowSpec& spec, const InputMapping& input,
                        const CorpusOptions& reading, const std::string& calibration,
                        uint64_t seed);

StatusOr<CvResult> RunCrossValidation(const std::vector<InteractionData>& corpus,
                                      const CvOptions& options, const CvProgressFn& progress = {});

// The JSON report: top-level accuracy, f1, auc ({mean, sd}), confusion, folds, plus options.
nlohmann::json CvResultToJson(const CvResult& r, const std::vector<InteractionData>& corpus);
// interaction,t,t_label,annotated,p_sed,fold (`annotated`: the annotators' label of the window),
// then `seed` with several seeds (a window is scored once per seed)
void WritePredictionsCsv(const CvResult& r, const std::vector<InteractionData>& corpus,
                         std::ostream& out);
// A short human summary (one line per fold, then mean +- sd and the confusion matrix).
void PrintCvResult(const CvResult& r, std::ostream& out);

// cv --report-streams: the same cross-validation (folds, seed, windows) once per stream left out
// of options.features, beside `full`, the run with all of them. Each row's interval is its own
// run's bootstrap; the difference to the full run is of the point estimates (not paired).
struct StreamAblationRow {
  std::string left_out;  // "none" for the full run, else the stream's name
  FeatureSet features;
  double auc = 0;  // CvResult::auc_for_intervals
  Interval auc_interval;
  double accuracy_mean = 0, f1_mean = 0;
  bool has_interval = false;
};
using AblationProgressFn = std::function<void(int k, int n, const std::string& left_out)>;
StatusOr<std::vector<StreamAblationRow>> RunStreamAblation(
    const std::vector<InteractionData>& corpus, const CvOptions& options, const CvResult& full,
    const AblationProgressFn& announce, const CvProgressFn& progress);
void PrintStreamAblation(const std::vector<StreamAblationRow>& rows, std::ostream& out);
nlohmann::json StreamAblationJson(const std::vector<StreamAblationRow>& rows);

}  // namespace sed
