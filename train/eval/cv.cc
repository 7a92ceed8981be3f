#include "sedmon/cv.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iomanip>
#include <map>
#include <ostream>
#include <random>
#include <set>

#include "sedmon/dataset.h"
#include "sedmon/model.h"
#include "sedmon/model_file.h"
#include "sedmon/torchscript_export.h"

namespace sed {
namespace {

// Fisher-Yates with our own index draws, so that the order depends only on the seed.
void Shuffle(std::vector<int>* v, uint64_t seed) {
  std::mt19937_64 rng(seed);
  for (size_t i = v->size(); i > 1; --i) {
    const size_t j = static_cast<size_t>(rng() % i);
    std::swap((*v)[i - 1], (*v)[j]);
  }
}

// Mean and sd of the defined (non-NaN) values; returns how many there were.
int MeanSd(const std::vector<double>& all, double* mean, double* sd) {
  std::vector<double> v;
  for (double x : all)
    if (!std::isnan(x)) v.push_back(x);
  *mean = 0;
  *sd = 0;
  for (double x : v) *mean += x / v.size();
  if (v.size() < 2) return static_cast<int>(v.size());
  double ss = 0;
  for (double x : v) ss += (x - *mean) * (x - *mean);
  *sd = std::sqrt(ss / (v.size() - 1));
  return static_cast<int>(v.size());
}

std::vector<float> ToFloats(const torch::Tensor& t) {
  torch::Tensor c = t.contiguous().to(torch::kFloat32);
  return std::vector<float>(c.data_ptr<float>(), c.data_ptr<float>() + c.numel());
}

std::vector<int8_t> LabelsOf(const std::vector<WindowRef>& w) {
  std::vector<int8_t> y;
  y.reserve(w.size());
  for (const WindowRef& r : w) y.push_back(r.label);
  return y;
}

std::vector<std::string> IdsOf(const std::vector<InteractionData>& corpus,
                               const std::vector<int>& idx) {
  std::vector<std::string> out;
  for (int i : idx) out.push_back(corpus[i].id);
  return out;
}

nlohmann::json ConfusionJson(const Confusion& c) {
  return {{"labels", {"engaged", "SED"}},
          {"matrix", {{c.tn, c.fp}, {c.fn, c.tp}}},
          {"tn", c.tn},
          {"fp", c.fp},
          {"fn", c.fn},
          {"tp", c.tp}};
}

double NanToZero(double x) { return std::isnan(x) ? 0.0 : x; }

nlohmann::json IntervalJson(const Interval& i) {
  return {{"estimate", NanToZero(i.estimate)}, {"lo", NanToZero(i.lo)}, {"hi", NanToZero(i.hi)}};
}

nlohmann::json IntervalsJson(const std::array<Interval, kNumBootstrapMetrics>& m) {
  nlohmann::json j = nlohmann::json::object();
  for (int k = 0; k < kNumBootstrapMetrics; ++k) j[kBootstrapMetricNames[k]] = IntervalJson(m[k]);
  return j;
}

// "0.648 [0.601, 0.702]"
std::string IntervalText(const Interval& i, bool sign = false) {
  char buf[64];
  std::snprintf(buf, sizeof buf, sign ? "%+.3f [%+.3f, %+.3f]" : "%.3f [%.3f, %.3f]", i.estimate,
                i.lo, i.hi);
  return buf;
}

nlohmann::json CollapseJson(const CollapseMeasures& c) {
  return {{"mode_share", c.mode_share},
          {"mode_p", c.mode_p},
          {"distinct_scores", c.distinct_scores},
          {"hidden_units", c.hidden_units},
          {"dead_units", c.dead_units},
          {"dead_unit_share",
           c.hidden_units > 0 ? static_cast<double>(c.dead_units) / c.hidden_units : 0.0},
          {"all_dead_share", c.all_dead_share},
          {"same_input_share", c.same_input_share},
          {"excess_share", c.excess_share()},
          {"collapsed", c.collapsed}};
}

nlohmann::json FoldBaselinesJson(const FoldResult& f) {
  nlohmann::json out = nlohmann::json::object();
  for (const BaselineResult& b : f.baselines) {
    nlohmann::json j = {{"accuracy", b.accuracy},
                        {"f1", b.f1},
                        {"auc", NanToZero(b.auc)},
                        {"threshold", b.choice.threshold}};
    if (!b.choice.feature.empty()) {
      j["feature"] = b.choice.feature;
      j["direction"] = b.choice.direction > 0 ? "higher is SED" : "lower is SED";
      j["train_auc"] = NanToZero(b.choice.train_auc);
    }
    out[b.choice.name] = j;
  }
  return out;
}

// How often each (feature, direction) was the best single feature, most often first.
std::vector<std::pair<std::string, int>> ChosenFeatures(const CvResult& r) {
  std::vector<std::pair<std::string, int>> out;
  for (const FoldResult& f : r.folds) {
    const BaselineFold& c = f.baselines[2].choice;
    const std::string key = c.feature + (c.direction > 0 ? " (+)" : " (-)");
    auto it = std::find_if(out.begin(), out.end(), [&](const auto& e) { return e.first == key; });
    if (it == out.end())
      out.push_back({key, 1});
    else
      ++it->second;
  }
  std::stable_sort(out.begin(), out.end(),
                   [](const auto& a, const auto& b) { return a.second > b.second; });
  return out;
}

// The scores of every test window for the bootstrap: the model (scorer 0) and each baseline, each
// decided at its own fold's threshold. AUC pairs windows of one fold model only with k folds (one
// stratum per run and fold), of one run with leave-one-out; with several seeds the seed is a
// replicate the bootstrap resamples beside the interactions.
ScoredWindows ScoredOf(const CvResult& r, int seeds) {
  const int folds = r.options.folds;
  ScoredWindows w;
  w.score.resize(1 + kNumBaselines);
  w.decision.resize(1 + kNumBaselines);
  const TieRule tie = models::TieRuleOf(r.options.hp);
  for (const PredictionRow& row : r.predictions) {
    const FoldResult& fr = r.folds[static_cast<size_t>(row.seed_index) * folds + row.fold];
    w.group.push_back(row.interaction);
    if (!r.options.leave_one_out)
      w.stratum.push_back(row.seed_index * folds + row.fold);
    else if (seeds > 1)
      w.stratum.push_back(row.seed_index);
    if (seeds > 1) w.replicate.push_back(row.seed_index);
    w.y.push_back(row.label);
    w.score[0].push_back(row.p_sed);
    w.decision[0].push_back(DecidesSed(row.p_sed, fr.threshold, tie));
    for (int b = 0; b < kNumBaselines; ++b) {
      w.score[1 + b].push_back(row.baseline_p[b]);
      w.decision[1 + b].push_back(
          DecidesSed(row.baseline_p[b], fr.baselines[b].choice.threshold, tie));
    }
  }
  return w;
}

// auc_for_intervals (the model's and each baseline's), the best baseline, the bootstrap.
void IntervalsOf(CvResult* result, int seeds) {
  const ScoredWindows w = ScoredOf(*result, seeds);
  const std::vector<double> ones(w.y.size(), 1.0);
  result->auc_for_intervals = WeightedMetrics(w, 0, ones)[kAuc];
  for (int b = 0; b < kNumBaselines; ++b)
    result->baselines[b].auc_for_intervals = WeightedMetrics(w, 1 + b, ones)[kAuc];
  result->best_baseline = 1;
  for (int b = 1; b < kNumBaselines; ++b) {
    if (result->baselines[b].auc_for_intervals >
        result->baselines[result->best_baseline].auc_for_intervals)
      result->best_baseline = b;
  }
  if (result->options.bootstrap_resamples > 0) {
    result->bootstrap =
        BootstrapIntervals(w, 1 + result->best_baseline, result->options.bootstrap_resamples,
                           result->options.seed * 977 + 13);
  }
}

SeedRun SeedRunOf(const CvResult& r) {
  SeedRun s;
  s.seed = r.options.seed;
  s.accuracy_mean = r.accuracy_mean;
  s.accuracy_sd = r.accuracy_sd;
  s.f1_mean = r.f1_mean;
  s.f1_sd = r.f1_sd;
  s.auc_mean = r.auc_mean;
  s.auc_sd = r.auc_sd;
  s.pooled_auc = r.pooled_auc;
  s.auc_for_intervals = r.auc_for_intervals;
  s.ece = r.ece;
  s.collapsed_folds = r.collapsed_folds;
  for (const FoldResult& f : r.folds) s.restarted_folds += f.restarts > 0 ? 1 : 0;
  s.test_ties = r.test_ties;
  s.bootstrap = r.bootstrap;
  s.best_baseline = r.best_baseline;
  return s;
}

}  // namespace

ModelInfo ModelMetadata(models::ModelKind kind, const WindowSpec& spec, const InputMapping& input,
                        const CorpusOptions& reading, const std::string& calibration,
                        uint64_t seed) {
  ModelInfo info;
  info.dialog = reading.dialog;
  info.provenance["data"] = CorpusReadingJson(reading);
  info.kind = models::ModelKindName(kind);
  info.spec = spec;
  info.window_blocks = spec.blocks();
  info.input = input;
  info.calibration.method = calibration;
  info.seed = seed;
  return info;
}

std::vector<int> AssignFolds(const std::vector<InteractionData>& corpus, int folds, uint64_t seed) {
  std::vector<int> labelled;
  for (int i = 0; i < static_cast<int>(corpus.size()); ++i) {
    if (corpus[i].has_labels) labelled.push_back(i);
  }
  Shuffle(&labelled, seed);
  std::vector<int> fold(corpus.size(), -1);
  for (size_t k = 0; k < labelled.size(); ++k) fold[labelled[k]] = static_cast<int>(k % folds);
  return fold;
}

namespace {
// Runs of equal values of `p` sorted: (most common value, its count, distinct values). NaN (a
// diverged network) counts as one value, reported as -1: sorting NaN with < is undefined.
struct ValueRuns {
  float mode = 0;
  size_t mode_count = 0, distinct = 0;
};
ValueRuns Runs(const std::vector<float>& p) {
  std::vector<float> v = p;
  for (float& x : v)
    if (std::isnan(x)) x = -1.0f;
  std::sort(v.begin(), v.end());
  ValueRuns r;
  for (size_t i = 0; i < v.size();) {
    size_t j = i;
    while (j < v.size() && v[j] == v[i]) ++j;
    if (j - i > r.mode_count) {
      r.mode_count = j - i;
      r.mode = v[i];
    }
    ++r.distinct;
    i = j;
  }
  return r;
}
}  // namespace

double ModeShare(const std::vector<float>& p) {
  if (p.empty()) return 0;
  return static_cast<double>(Runs(p).mode_count) / static_cast<double>(p.size());
}

CollapseMeasures MeasureCollapse(const std::vector<float>& p, const torch::Tensor& hidden,
                                 double collapse_share) {
  return MeasureCollapse(p, hidden, torch::Tensor(), collapse_share);
}

CollapseMeasures MeasureCollapse(const std::vector<float>& p, const torch::Tensor& hidden,
                                 const torch::Tensor& inputs, double collapse_share) {
  CollapseMeasures c;
  if (p.empty()) return c;
  const ValueRuns runs = Runs(p);
  if (inputs.defined() && inputs.size(0) == static_cast<int64_t>(p.size())) {
    // FNV-1a of each window's bytes, among the windows on the most common score.
    const torch::Tensor x = inputs.reshape({inputs.size(0), -1}).to(torch::kFloat32).contiguous();
    const int64_t row = x.size(1);
    const float* data = x.data_ptr<float>();
    std::map<uint64_t, int64_t> groups;
    int64_t largest = 0;
    for (size_t i = 0; i < p.size(); ++i) {
      const float v = std::isnan(p[i]) ? -1.0f : p[i];
      if (v != runs.mode) continue;
      uint64_t h = 1469598103934665603ull;
      const auto* b = reinterpret_cast<const unsigned char*>(data + static_cast<int64_t>(i) * row);
      for (size_t k = 0; k < static_cast<size_t>(row) * sizeof(float); ++k)
        h = (h ^ b[k]) * 1099511628211ull;
      largest = std::max(largest, ++groups[h]);
    }
    c.same_input_share = static_cast<double>(largest) / static_cast<double>(p.size());
  }
  c.mode_p = runs.mode;
  c.distinct_scores = static_cast<int64_t>(runs.distinct);
  c.mode_share = static_cast<double>(runs.mode_count) / static_cast<double>(p.size());
  if (hidden.defined() && hidden.dim() == 2 && hidden.size(0) > 0) {
    const torch::Tensor zero = hidden.eq(0);
    c.hidden_units = static_cast<int>(hidden.size(1));
    c.dead_units = static_cast<int>(zero.all(0).sum().item<int64_t>());
    c.all_dead_share = zero.all(1).to(torch::kFloat64).mean().item<double>();
  }
  c.collapsed = c.excess_share() >= collapse_share;
  return c;
}

const std::vector<double>& DefaultLrCGrid() {
  static const std::vector<double> grid = {1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1, 1.0, 10.0};
  return grid;
}

namespace {

// SplitOptions::lr_c_grid: every C against the same inner folds of `train`; fills the search.
Status ChooseLrC(const std::vector<InteractionData>& corpus, const std::vector<int>& train,
                 const Normalizer& stats, SplitOptions* options,
                 std::vector<std::pair<double, double>>* search) {
  std::vector<int> shuffled = train;
  Shuffle(&shuffled, options->hp.seed * 104729 + 17);
  const int k = std::min<int>(kLrCInnerFolds, static_cast<int>(shuffled.size()));
  if (k < 2) {
    return Status::InvalidArgument("--lr-c auto needs at least 2 training interactions, got " +
                                   std::to_string(shuffled.size()));
  }
  std::vector<std::vector<int>> inner(static_cast<size_t>(k));
  for (size_t i = 0; i < shuffled.size(); ++i) inner[i % k].push_back(shuffled[i]);
  // Each inner fold's windows, normalised once and reused for every C.
  std::vector<models::Dataset> data;
  std::vector<std::vector<int8_t>> labels;
  for (const auto& ids : inner) {
    const auto w = LabelledWindows(corpus, ids, options->spec);
    if (w.empty()) {
      return Status::InvalidArgument(
          "--lr-c auto: an inner fold of the training interactions has no labelled window");
    }
    data.push_back({Normalize(stats, GatherWindows(corpus, w, options->spec)), WindowLabels(w)});
    labels.push_back(LabelsOf(w));
  }
  double best_auc = -1;
  double best_c = options->hp.lr_c;
  for (double c : options->lr_c_grid) {
    models::HyperParams hp = options->hp;
    hp.lr_c = c;
    std::vector<float> p;
    std::vector<int8_t> y;
    for (int test = 0; test < k; ++test) {
      std::vector<torch::Tensor> xs, ys;
      for (int f = 0; f < k; ++f) {
        if (f == test) continue;
        xs.push_back(data[f].x);
        ys.push_back(data[f].y);
      }
      models::Dataset fit{torch::cat(xs), torch::cat(ys)};
      auto model = models::Train(models::ModelKind::kLogReg, hp, fit, data[test]);
      if (!model.ok()) return model.status().WithContext("--lr-c auto, C = " + std::to_string(c));
      auto proba = model->TryPredictProba(data[test].x);
      if (!proba.ok()) return proba.status();
      const std::vector<float> pt = ToFloats(*proba);
      p.insert(p.end(), pt.begin(), pt.end());
      y.insert(y.end(), labels[test].begin(), labels[test].end());
    }
    const double auc = RocAuc(p, y);
    search->push_back({c, auc});
    if (auc > best_auc) {  // strictly: a tie keeps the smaller C (the grid ascends)
      best_auc = auc;
      best_c = c;
    }
  }
  options->hp.lr_c = best_c;
  return Status::Ok();
}

}  // namespace

StatusOr<TrainedSplit> TrainOnSplit(const std::vector<InteractionData>& corpus,
                                    const std::vector<int>& train,
                                    const std::vector<int>& validation,
                                    const std::vector<int>& stats_from, const SplitOptions& options,
                                    const SplitProgressFn& progress) {
  TrainedSplit out;
  out.stats = FitNormalizer(corpus, stats_from);
  SplitOptions chosen = options;
  if (options.kind == models::ModelKind::kLogReg && !options.lr_c_grid.empty()) {
    SED_RETURN_IF_ERROR(ChooseLrC(corpus, train, out.stats, &chosen, &out.lr_c_search));
  }
  out.lr_c = chosen.hp.lr_c;
  const auto w_train = LabelledWindows(corpus, train, options.spec);
  const auto w_val = LabelledWindows(corpus, validation, options.spec);
  out.train_windows = static_cast<int64_t>(w_train.size());
  out.validation_windows = static_cast<int64_t>(w_val.size());
  if (w_train.empty() || w_val.empty()) {
    return Status::InvalidArgument(
        "no labelled window of " + std::to_string(options.spec.blocks()) +
        " usable blocks in the " + (w_train.empty() ? "training" : "validation") +
        " interactions (tau too long for this corpus?)");
  }
  models::Dataset d_val{Normalize(out.stats, GatherWindows(corpus, w_val, options.spec)),
                        WindowLabels(w_val)};
  {
    models::Dataset d_train{Normalize(out.stats, GatherWindows(corpus, w_train, options.spec)),
                            WindowLabels(w_train)};
    out.train_sed_fraction = d_train.y.to(torch::kFloat64).mean().item<double>();
    // A network whose validation scores collapse onto one value is trained again from another
    // initialisation (SplitOptions::restarts); decided on validation windows, never on test ones.
    const bool network = chosen.kind != models::ModelKind::kLogReg;
    for (int attempt = 0;; ++attempt) {
      models::HyperParams hp = chosen.hp;
      hp.seed = chosen.hp.seed + 1000003ull * static_cast<uint64_t>(attempt);
      if (progress) progress(nullptr);
      auto model =
          models::Train(chosen.kind, hp, d_train, d_val, [&](const models::EpochReport& e) {
            if (progress) progress(&e);
          });
      if (!model.ok()) return model.status();
      out.model = std::move(*model);
      if (!network) break;
      auto p = out.model.TryPredictProba(d_val.x);
      if (!p.ok()) return p.status();
      const double share =
          MeasureCollapse(ToFloats(*p), torch::Tensor(), d_val.x, options.collapse_share)
              .excess_share();
      out.attempt_validation_mode_share.push_back(share);
      if (share < options.collapse_share || attempt >= options.restarts) break;
      ++out.restarts;
    }
  }  // the training tensors are freed here
  auto p_val = out.model.TryPredictProba(d_val.x);
  if (!p_val.ok()) return p_val.status();
  out.validation_y = LabelsOf(w_val);
  out.validation_auc_raw = RocAuc(ToFloats(*p_val), out.validation_y);
  // A calibration that cannot be fitted (few validation interactions whose scores rank the
  // classes the wrong way) is not a reason to lose the training: the model stays uncalibrated,
  // and the caller decides what that means for its output.
  const char* kWayOut =
      " (with few validation interactions this can happen on any run; "
      "--calibration temperature|none avoids it)";
  if (options.calibration == "platt") {
    auto platt = models::FitPlatt(out.model, d_val);
    if (platt.ok())
      out.model.set_platt(platt->a, platt->b);
    else
      out.calibration = Status(platt.status().code(), platt.status().message() + kWayOut);
  } else if (options.calibration == "temperature") {
    auto temperature = models::FitTemperature(out.model, d_val);
    if (temperature.ok())
      out.model.set_temperature(*temperature);
    else
      out.calibration =
          Status(temperature.status().code(), temperature.status().message() + kWayOut);
  } else if (options.calibration != "none") {
    return Status::InvalidArgument("calibration must be platt, temperature or none, got '" +
                                   options.calibration + "'");
  }
  auto p_cal = out.model.TryPredictProba(d_val.x);
  if (!p_cal.ok()) return p_cal.status();
  out.validation_p = ToFloats(*p_cal);
  return out;
}

namespace {
StatusOr<CvResult> RunOnCorpus(const std::vector<InteractionData>& corpus, const CvOptions& options,
                               const CvProgressFn& progress, int seed_index, int seeds);
StatusOr<CvResult> RunSeeds(const std::vector<InteractionData>& corpus, const CvOptions& options,
                            const CvProgressFn& progress);
}  // namespace

StatusOr<CvResult> RunCrossValidation(const std::vector<InteractionData>& corpus,
                                      const CvOptions& options, const CvProgressFn& progress) {
  if (options.seeds < 1)
    return Status::InvalidArgument("--seeds: expected at least 1, got " +
                                   std::to_string(options.seeds));
  if (options.restarts < 0)
    return Status::InvalidArgument("--restarts: expected 0 or more, got " +
                                   std::to_string(options.restarts));
  if (!(options.collapse_share > 0.0 && options.collapse_share <= 1.0))
    return Status::InvalidArgument("--collapse-share: expected a share in (0, 1], got " +
                                   std::to_string(options.collapse_share));
  if (options.features.all()) return RunSeeds(corpus, options, progress);
  if (!options.export_folds_dir.empty()) {
    return Status::InvalidArgument(
        "--export-folds cannot write models trained on " + options.features.Describe() +
        ": a served model reads all 96 features from the robot, so the left-out ones would not "
        "be left out (drop --features / --streams to export)");
  }
  std::vector<InteractionData> restricted = corpus;
  ApplyFeatureSet(options.features, &restricted);
  return RunSeeds(restricted, options, progress);
}

namespace {
StatusOr<CvResult> RunOnCorpus(const std::vector<InteractionData>& corpus, const CvOptions& options,
                               const CvProgressFn& progress, int seed_index, int seeds) {
  SED_RETURN_IF_ERROR(options.spec.Validate());
  SED_RETURN_IF_ERROR(options.hp.Validate());
  std::vector<int> fold_of;
  int folds = options.folds;
  if (options.leave_one_out) {
    // An interaction without a labelled window would be a fold with nothing to test.
    fold_of.assign(corpus.size(), -1);
    folds = 0;
    for (int i = 0; i < static_cast<int>(corpus.size()); ++i) {
      if (corpus[i].has_labels && !LabelledWindows(corpus, {i}, options.spec).empty())
        fold_of[i] = folds++;
    }
    if (folds < 3) {
      return Status::InvalidArgument(
          "leave-one-out needs at least 3 interactions with a labelled window (one to test, one "
          "to validate, one to train), got " +
          std::to_string(folds));
    }
  } else {
    if (options.folds < 2) return Status::InvalidArgument("--folds must be at least 2");
    fold_of = AssignFolds(corpus, options.folds, options.FoldSeed());
    int labelled = 0;
    for (int f : fold_of) labelled += f >= 0 ? 1 : 0;
    if (labelled < options.folds + 1) {
      return Status::InvalidArgument(
          "cross-validation needs more labelled interactions than folds: " +
          std::to_string(labelled) + " labelled, " + std::to_string(options.folds) + " folds");
    }
  }
  CvResult result;
  result.options = options;
  result.options.folds = folds;
  std::vector<double> accs, f1s, aucs;
  std::vector<float> all_p;
  std::vector<int8_t> all_y;
  for (int f = 0; f < folds; ++f) {
    const auto start = std::chrono::steady_clock::now();
    FoldResult fr;
    fr.fold = f;
    std::vector<int> test, rest;
    for (int i = 0; i < static_cast<int>(corpus.size()); ++i) {
      if (fold_of[i] == f)
        test.push_back(i);
      else if (fold_of[i] >= 0)
        rest.push_back(i);
    }
    std::vector<int> shuffled = rest;
    Shuffle(&shuffled, options.FoldSeed() * 7919 + static_cast<uint64_t>(f) + 1);
    const int n_val = std::max(1, static_cast<int>(std::lround(options.validation_fraction *
                                                               static_cast<double>(rest.size()))));
    std::vector<int> val(shuffled.begin(), shuffled.begin() + n_val);
    std::vector<int> train(shuffled.begin() + n_val, shuffled.end());
    std::sort(val.begin(), val.end());
    std::sort(train.begin(), train.end());
    fr.train_ids = IdsOf(corpus, train);
    fr.validation_ids = IdsOf(corpus, val);
    fr.test_ids = IdsOf(corpus, test);

    const std::string where = "fold " + std::to_string(f + 1) + "/" + std::to_string(folds);
    const auto w_test = LabelledWindows(corpus, test, options.spec);
    fr.test_windows = static_cast<int64_t>(w_test.size());
    if (w_test.empty()) {
      return Status::InvalidArgument(where + ": no labelled window of " +
                                     std::to_string(options.spec.blocks()) +
                                     " usable blocks in the test interactions (tau too long?)");
    }
    SplitOptions so{options.kind, options.hp, options.spec, options.calibration, {}};
    so.hp.seed = options.seed + static_cast<uint64_t>(f);
    if (options.lr_c_auto) so.lr_c_grid = DefaultLrCGrid();
    so.restarts = options.restarts;
    so.collapse_share = options.collapse_share;
    // Statistics from the training folds only (training and validation interactions).
    auto split = TrainOnSplit(corpus, train, val, rest, so, [&](const models::EpochReport* e) {
      if (!progress) return;
      if (e == nullptr)
        progress({f, folds, "train", 0, so.hp.max_epochs, 0, 0, seed_index, seeds});
      else
        progress({f, folds, "epoch", e->epoch, e->max_epochs, e->train_loss, e->val_accuracy,
                  seed_index, seeds});
    });
    if (!split.ok()) return split.status().WithContext(where);
    fr.seed = options.seed;
    fr.restarts = split->restarts;
    fr.attempt_validation_mode_share = split->attempt_validation_mode_share;
    models::TrainedModel* model = &split->model;
    fr.stats = split->stats;
    fr.train_windows = split->train_windows;
    fr.validation_windows = split->validation_windows;
    fr.train_sed_fraction = split->train_sed_fraction;
    fr.lr_c = split->lr_c;
    fr.lr_c_search = split->lr_c_search;
    fr.validation_auc = split->validation_auc_raw;
    fr.calibration = options.calibration;
    if (!split->calibration.ok()) {
      fr.calibration = "failed: " + split->calibration.message();
      ++result.calibration_failed_folds;
    }
    fr.calib_a = model->calib_a();
    fr.calib_b = model->calib_b();
    fr.threshold = model->decision_threshold();
    fr.history = model->history();
    if (progress) progress({f, folds, "evaluate", 0, 0, 0, 0, seed_index, seeds});
    if (!options.export_folds_dir.empty()) {
      // A fold left uncalibrated is exported as what it is: calibration "none".
      ModelInfo info =
          ModelMetadata(options.kind, options.spec, options.input, options.reading,
                        fr.calibration_failed() ? "none" : options.calibration, so.hp.seed);
      if (fr.calibration_failed()) info.provenance["calibration_failed"] = fr.calibration;
      info.provenance["protocol"] = {{"name", options.protocol},
                                     {"validation_fraction", options.validation_fraction},
                                     {"calibration", options.calibration}};
      info.provenance["fold"] = f + 1;
      info.provenance["test_interactions"] = fr.test_ids;
      const std::string path = options.export_folds_dir + "/fold" + std::to_string(f + 1) + ".pt";
      Status s = models::ExportTorchScript(*model, models::ToTorch(fr.stats), info, path);
      if (!s.ok()) return s.WithContext(where);
    }
    // The test folds are scored by the function `fit` exports: this fold's TorchScript module,
    // built in memory, on raw windows (NaN and all), as `predict` and the daemon score them.
    auto module = models::BuildTorchScript(*model, models::ToTorch(fr.stats));
    if (!module.ok()) return module.status().WithContext(where);
    const torch::Tensor raw_test = GatherWindows(corpus, w_test, options.spec);
    auto p_test = RunTorchScript(*module, raw_test);
    if (!p_test.ok()) return p_test.status().WithContext(where);
    const std::vector<float> p = ToFloats(*p_test);
    {
      // Exact ties of the two logits (both ReLU outputs 0 with the relu2 head): how often the
      // tie rule decides (docs/models.md, "Ties").
      const torch::Tensor x_test = Normalize(fr.stats, raw_test);
      const torch::Tensor z = model->Logits(x_test);
      fr.test_ties = z.select(1, 1).eq(z.select(1, 0)).sum().item<int64_t>();
      result.test_ties += fr.test_ties;
      fr.collapse = MeasureCollapse(p, model->LastHidden(x_test), x_test, options.collapse_share);
      if (fr.collapse.collapsed) ++result.collapsed_folds;
    }
    const std::vector<int8_t> y = LabelsOf(w_test);
    // The model's rule decides the baselines' ties as well (their thresholds are midpoints
    // between scores, so they seldom meet one).
    const TieRule tie = model->tie_rule();
    const BalancedResult bal = BalancedEvaluation(p, y, fr.threshold, tie, options.balanced_draws,
                                                  options.seed * 31 + static_cast<uint64_t>(f));
    fr.accuracy = bal.accuracy;
    fr.f1 = bal.f1;
    fr.confusion = bal.confusion;
    fr.auc = RocAuc(p, y);
    fr.ece = ReliabilityDiagram(p, y).ece;
    // The baselines on the same test windows, with the same balanced draws.
    const auto w_rest = LabelledWindows(corpus, rest, options.spec);
    BaselineOptions bo;
    bo.lr = so.hp;
    bo.seed = options.seed * 131 + static_cast<uint64_t>(f);
    auto baselines = FoldBaselines(corpus, w_rest, w_test, fr.stats, options.spec, bo);
    if (!baselines.ok()) return baselines.status().WithContext(where);
    for (BaselineFold& b : *baselines) {
      const BalancedResult bb =
          BalancedEvaluation(b.test_p, y, b.threshold, tie, options.balanced_draws,
                             options.seed * 31 + static_cast<uint64_t>(f));
      BaselineResult br;
      br.accuracy = bb.accuracy;
      br.f1 = bb.f1;
      br.auc = RocAuc(b.test_p, y);
      br.choice = b;
      br.choice.test_p.clear();
      fr.baselines.push_back(std::move(br));
    }
    for (size_t k = 0; k < w_test.size(); ++k) {
      const WindowRef& w = w_test[k];
      const double t = corpus[w.interaction].blocks[w.end].start();
      PredictionRow row{w.interaction, t, t - options.spec.eta, w.label, p[k], f};
      for (int b = 0; b < kNumBaselines; ++b) row.baseline_p[b] = (*baselines)[b].test_p[k];
      result.predictions.push_back(row);
    }
    all_p.insert(all_p.end(), p.begin(), p.end());
    all_y.insert(all_y.end(), y.begin(), y.end());
    accs.push_back(fr.accuracy);
    f1s.push_back(fr.f1);
    aucs.push_back(fr.auc);
    result.confusion += fr.confusion;
    fr.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    result.folds.push_back(std::move(fr));
  }
  result.accuracy_folds = MeanSd(accs, &result.accuracy_mean, &result.accuracy_sd);
  MeanSd(f1s, &result.f1_mean, &result.f1_sd);
  result.auc_folds = MeanSd(aucs, &result.auc_mean, &result.auc_sd);
  result.pooled_auc = RocAuc(all_p, all_y);
  for (int b = 0; b < kNumBaselines; ++b) {
    CvResult::BaselineSummary sum;
    sum.name = kBaselineNames[b];
    std::vector<double> acc, f1, auc;
    for (const FoldResult& fr : result.folds) {
      acc.push_back(fr.baselines[b].accuracy);
      f1.push_back(fr.baselines[b].f1);
      auc.push_back(fr.baselines[b].auc);
    }
    MeanSd(acc, &sum.accuracy_mean, &sum.accuracy_sd);
    MeanSd(f1, &sum.f1_mean, &sum.f1_sd);
    MeanSd(auc, &sum.auc_mean, &sum.auc_sd);
    std::vector<float> pooled;
    pooled.reserve(result.predictions.size());
    for (const PredictionRow& row : result.predictions) pooled.push_back(row.baseline_p[b]);
    sum.pooled_auc = RocAuc(pooled, all_y);
    result.baselines.push_back(sum);
  }
  // Each window decided at its own fold's threshold, as the fold reported it. With k folds the AUC
  // pairs windows of one fold only: pooling ranks the scores of different fold models against
  // each other, and a fold left uncalibrated (raw scores near 0.5 beside calibrated ones near the
  // base rate) can pull a pooled AUC below every fold's own. Leave-one-out has no such choice (a
  // fold is one person), so it pools.
  IntervalsOf(&result, /*seeds=*/1);
  result.reliability = ReliabilityDiagram(all_p, all_y);
  result.ece = result.reliability.ece;
  result.roc = RocCurve(all_p, all_y);
  result.seed_runs = {SeedRunOf(result)};
  return result;
}

StatusOr<CvResult> RunSeeds(const std::vector<InteractionData>& corpus, const CvOptions& options,
                            const CvProgressFn& progress) {
  if (options.seeds == 1) {
    auto r = RunOnCorpus(corpus, options, progress, 0, 1);
    if (r.ok()) r->options.fold_seed = options.FoldSeed();
    return r;
  }
  std::vector<CvResult> runs;
  for (int k = 0; k < options.seeds; ++k) {
    CvOptions o = options;
    o.seed = options.seed + static_cast<uint64_t>(k);
    o.fold_seed = options.FoldSeed();
    o.seeds = 1;
    if (!options.export_folds_dir.empty()) {
      o.export_folds_dir = options.export_folds_dir + "/seed" + std::to_string(o.seed);
      std::error_code ec;
      std::filesystem::create_directories(o.export_folds_dir, ec);
      if (ec) return Status::IoError("--export-folds " + o.export_folds_dir + ": " + ec.message());
    }
    auto r = RunOnCorpus(corpus, o, progress, k, options.seeds);
    if (!r.ok()) return r.status().WithContext("seed " + std::to_string(o.seed));
    runs.push_back(std::move(*r));
  }
  CvResult out;
  out.options = options;
  out.options.folds = runs[0].options.folds;
  out.options.fold_seed = options.FoldSeed();
  const int folds = out.options.folds;
  std::vector<double> acc, f1, auc, pooled, afi, acc_sd, f1_sd, auc_sd;
  std::vector<float> all_p;
  std::vector<int8_t> all_y;
  for (int k = 0; k < options.seeds; ++k) {
    CvResult& r = runs[k];
    out.seed_runs.push_back(r.seed_runs.front());
    acc.push_back(r.accuracy_mean);
    f1.push_back(r.f1_mean);
    auc.push_back(r.auc_mean);
    pooled.push_back(r.pooled_auc);
    afi.push_back(r.auc_for_intervals);
    acc_sd.push_back(r.accuracy_sd);
    f1_sd.push_back(r.f1_sd);
    auc_sd.push_back(r.auc_sd);
    for (PredictionRow& row : r.predictions) {
      row.seed_index = k;
      all_p.push_back(row.p_sed);
      all_y.push_back(row.label);
      out.predictions.push_back(row);
    }
    for (FoldResult& fr : r.folds) out.folds.push_back(std::move(fr));
    out.confusion += r.confusion;
    out.test_ties += r.test_ties;
    out.calibration_failed_folds += r.calibration_failed_folds;
    out.collapsed_folds += r.collapsed_folds;
  }
  double unused = 0;
  MeanSd(acc, &out.accuracy_mean, &out.accuracy_seed_sd);
  MeanSd(f1, &out.f1_mean, &out.f1_seed_sd);
  MeanSd(auc, &out.auc_mean, &out.auc_seed_sd);
  MeanSd(pooled, &out.pooled_auc, &out.pooled_auc_seed_sd);
  MeanSd(afi, &unused, &out.auc_for_intervals_seed_sd);
  MeanSd(acc_sd, &out.accuracy_sd, &unused);
  MeanSd(f1_sd, &out.f1_sd, &unused);
  MeanSd(auc_sd, &out.auc_sd, &unused);
  out.accuracy_folds = runs[0].accuracy_folds;
  out.auc_folds = runs[0].auc_folds;
  for (int b = 0; b < kNumBaselines; ++b) {
    CvResult::BaselineSummary sum;
    sum.name = kBaselineNames[b];
    std::vector<double> am, as, fm, fs, um, us, pa;
    for (const CvResult& r : runs) {
      const CvResult::BaselineSummary& x = r.baselines[b];
      am.push_back(x.accuracy_mean);
      as.push_back(x.accuracy_sd);
      fm.push_back(x.f1_mean);
      fs.push_back(x.f1_sd);
      um.push_back(x.auc_mean);
      us.push_back(x.auc_sd);
      pa.push_back(x.pooled_auc);
    }
    MeanSd(am, &sum.accuracy_mean, &unused);
    MeanSd(as, &sum.accuracy_sd, &unused);
    MeanSd(fm, &sum.f1_mean, &unused);
    MeanSd(fs, &sum.f1_sd, &unused);
    MeanSd(um, &sum.auc_mean, &unused);
    MeanSd(us, &sum.auc_sd, &unused);
    MeanSd(pa, &sum.pooled_auc, &unused);
    out.baselines.push_back(sum);
  }
  (void)folds;
  IntervalsOf(&out, options.seeds);
  out.reliability = ReliabilityDiagram(all_p, all_y);
  out.ece = out.reliability.ece;
  out.roc = RocCurve(all_p, all_y);
  return out;
}
}  // namespace

nlohmann::json LrCSearchJson(const std::vector<std::pair<double, double>>& search) {
  nlohmann::json out = nlohmann::json::array();
  for (const auto& [c, auc] : search) out.push_back({{"c", c}, {"inner_auc", NanToZero(auc)}});
  return out;
}

namespace {
// Folds whose solver reached its tolerance (the networks' histories have no "converged").
int ConvergedFolds(const CvResult& r) {
  int n = 0;
  for (const FoldResult& f : r.folds) n += f.history.value("converged", false) ? 1 : 0;
  return n;
}

// The same count for the JSON; null for the networks.
nlohmann::json LogRegConvergedFolds(const CvResult& r) {
  if (r.options.kind != models::ModelKind::kLogReg) return nullptr;
  return ConvergedFolds(r);
}
}  // namespace

nlohmann::json CvResultToJson(const CvResult& r, const std::vector<InteractionData>& corpus) {
  (void)corpus;
  nlohmann::json folds = nlohmann::json::array();
  for (const FoldResult& f : r.folds) {
    folds.push_back({{"fold", f.fold},
                     {"accuracy", f.accuracy},
                     {"f1", f.f1},
                     {"auc", NanToZero(f.auc)},
                     {"ece", f.ece},
                     {"calibration", f.calibration},
                     {"lr_c", f.lr_c},
                     {"lr_c_search", LrCSearchJson(f.lr_c_search)},
                     {"calibration_params", {{"a", f.calib_a}, {"b", f.calib_b}}},
                     {"threshold", f.threshold},
                     {"test_ties", f.test_ties},
                     {"validation_auc", NanToZero(f.validation_auc)},
                     {"confusion", ConfusionJson(f.confusion)},
                     {"baselines", FoldBaselinesJson(f)},
                     {"train_windows", f.train_windows},
                     {"validation_windows", f.validation_windows},
                     {"test_windows", f.test_windows},
                     {"train_sed_fraction", f.train_sed_fraction},
                     {"train_interactions", f.train_ids},
                     {"validation_interactions", f.validation_ids},
                     {"test_interactions", f.test_ids},
                     {"seconds", f.seconds},
                     {"history", f.history},
                     {"seed", f.seed},
                     {"collapse", CollapseJson(f.collapse)},
                     {"collapsed", f.collapse.collapsed},
                     {"restarts", f.restarts},
                     {"attempt_validation_mode_share", f.attempt_validation_mode_share}});
  }
  nlohmann::json seed_runs = nlohmann::json::array();
  for (const SeedRun& s : r.seed_runs) {
    nlohmann::json j = {{"seed", s.seed},
                        {"accuracy", {{"mean", s.accuracy_mean}, {"sd", s.accuracy_sd}}},
                        {"f1", {{"mean", s.f1_mean}, {"sd", s.f1_sd}}},
                        {"auc", {{"mean", NanToZero(s.auc_mean)}, {"sd", s.auc_sd}}},
                        {"pooled_auc", NanToZero(s.pooled_auc)},
                        {"auc_for_intervals", NanToZero(s.auc_for_intervals)},
                        {"ece", s.ece},
                        {"test_ties", s.test_ties},
                        {"collapsed_folds", s.collapsed_folds},
                        {"restarted_folds", s.restarted_folds}};
    if (s.bootstrap.resamples > 0) {
      j["intervals"] = {{"resampled", "test interactions, with replacement (this seed only)"},
                        {"model", IntervalsJson(s.bootstrap.metrics[0])},
                        {"model_minus_best_baseline", IntervalsJson(s.bootstrap.difference[0])}};
      j["intervals"]["model_minus_best_baseline"]["baseline"] = kBaselineNames[s.best_baseline];
    }
    seed_runs.push_back(j);
  }
  const nlohmann::json between_seeds = {
      {"seeds", r.seed_runs.size()},
      {"what_varies",
       "training (initialisation, batch order, dropout), balanced draws, baselines' "
       "draws; folds and validation splits fixed by fold_seed"},
      {"accuracy", {{"mean", r.accuracy_mean}, {"sd", r.accuracy_seed_sd}}},
      {"f1", {{"mean", r.f1_mean}, {"sd", r.f1_seed_sd}}},
      {"auc", {{"mean", NanToZero(r.auc_mean)}, {"sd", r.auc_seed_sd}}},
      {"pooled_auc", {{"mean", NanToZero(r.pooled_auc)}, {"sd", r.pooled_auc_seed_sd}}},
      {"auc_for_intervals", {{"sd", r.auc_for_intervals_seed_sd}}},
      {"fold_sd", {{"accuracy", r.accuracy_sd}, {"f1", r.f1_sd}, {"auc", r.auc_sd}}}};
  nlohmann::json bins = nlohmann::json::array();
  for (const ReliabilityBin& b : r.reliability.bins) {
    bins.push_back({{"lo", b.lo},
                    {"hi", b.hi},
                    {"count", b.count},
                    {"mean_p", b.mean_p},
                    {"frac_positive", b.frac_positive}});
  }
  nlohmann::json baselines = nlohmann::json::object();
  for (const CvResult::BaselineSummary& b : r.baselines) {
    baselines[b.name] = {{"accuracy", {{"mean", b.accuracy_mean}, {"sd", b.accuracy_sd}}},
                         {"f1", {{"mean", b.f1_mean}, {"sd", b.f1_sd}}},
                         {"auc", {{"mean", b.auc_mean}, {"sd", b.auc_sd}}},
                         {"pooled_auc", NanToZero(b.pooled_auc)}};
  }
  nlohmann::json chosen = nlohmann::json::array();
  for (const auto& [feature, folds] : ChosenFeatures(r)) {
    chosen.push_back({{"feature", feature}, {"folds", folds}});
  }
  if (!r.baselines.empty()) {
    baselines["best_feature"]["chosen"] = chosen;
    baselines["best"] = r.baselines[r.best_baseline].name;
  }
  nlohmann::json intervals = nlohmann::json::object();
  if (r.bootstrap.resamples > 0) {
    intervals["resamples"] = r.bootstrap.resamples;
    intervals["level"] = 0.95;
    intervals["resampled"] = r.seed_runs.size() > 1
                                 ? "test interactions and training seeds, with replacement"
                                 : "test interactions, with replacement";
    intervals["seeds_resampled"] = r.seed_runs.size() > 1;
    intervals["auc_pairs"] = r.options.leave_one_out ? "pooled over the folds" : "within each fold";
    intervals["model"] = IntervalsJson(r.bootstrap.metrics[0]);
    for (int b = 0; b < kNumBaselines; ++b) {
      baselines[kBaselineNames[b]]["intervals"] = IntervalsJson(r.bootstrap.metrics[1 + b]);
    }
    intervals["model_minus_best_baseline"] = IntervalsJson(r.bootstrap.difference[0]);
    intervals["model_minus_best_baseline"]["baseline"] = r.baselines[r.best_baseline].name;
    intervals["beats_best_baseline"] = r.beats_best_baseline();
  }
  return {{"model", models::ModelKindName(r.options.kind)},
          {"tau", r.options.spec.tau},
          {"eta", r.options.spec.eta},
          {"folds_count", r.options.folds},
          {"fold_scheme", r.options.leave_one_out ? "leave-one-interaction-out" : "k-fold"},
          {"seed", r.options.seed},
          {"fold_seed", r.options.FoldSeed()},
          {"seeds_count", r.seed_runs.size()},
          {"seeds", seed_runs},
          {"between_seeds", between_seeds},
          {"restarts", r.options.restarts},
          {"collapse",
           {{"threshold", r.options.collapse_share},
            {"rule",
             "a fold is collapsed when at least `threshold` of its test windows get one same "
             "p(SED)"},
            {"collapsed_folds", r.collapsed_folds},
            {"folds", r.folds.size()}}},
          {"protocol", r.options.protocol},
          {"validation_fraction", r.options.validation_fraction},
          {"calibration", r.options.calibration},
          {"calibration_failed_folds", r.calibration_failed_folds},
          {"balanced_draws", r.options.balanced_draws},
          {"hyper_parameters", r.options.hp.ToJson()},
          {"data", CorpusReadingJson(r.options.reading)},
          {"features", r.options.features.ToJson()},
          {"accuracy",
           {{"mean", r.accuracy_mean},
            {"sd", r.accuracy_sd},
            {"folds", r.accuracy_folds},
            {"seed_sd", r.accuracy_seed_sd}}},
          {"f1",
           {{"mean", r.f1_mean},
            {"sd", r.f1_sd},
            {"folds", r.accuracy_folds},
            {"seed_sd", r.f1_seed_sd}}},
          {"auc",
           {{"mean", r.auc_mean},
            {"sd", r.auc_sd},
            {"folds", r.auc_folds},
            {"seed_sd", r.auc_seed_sd}}},
          {"pooled_auc", NanToZero(r.pooled_auc)},
          {"ece", r.ece},
          {"test_ties", r.test_ties},
          {"lr_converged_folds", LogRegConvergedFolds(r)},
          {"tie_rule", TieRuleName(models::TieRuleOf(r.options.hp))},
          {"reliability", bins},
          {"confusion", ConfusionJson(r.confusion)},
          {"baselines", baselines},
          {"intervals", intervals},
          {"folds", folds}};
}

void WritePredictionsCsv(const CvResult& r, const std::vector<InteractionData>& corpus,
                         std::ostream& out) {
  // With several seeds a window is scored once per seed: a `seed` column tells the runs apart.
  const bool seeds = r.seed_runs.size() > 1;
  out << "interaction,t,t_label,annotated,p_sed,fold" << (seeds ? ",seed\n" : "\n");
  out << std::setprecision(9);
  for (const PredictionRow& p : r.predictions) {
    out << corpus[p.interaction].id << ',' << p.t << ',' << p.t_label << ','
        << static_cast<int>(p.label) << ',' << p.p_sed << ',' << p.fold;
    if (seeds) out << ',' << r.seed_runs[p.seed_index].seed;
    out << '\n';
  }
}

namespace {
// Whether the solver reached its tolerance in each fold: a fold that stopped at its iteration
// limit is a model of the data and of the limit, and the report says which folds those are.
void PrintLogRegConvergence(const CvResult& r, std::ostream& out) {
  const int converged = ConvergedFolds(r);
  const std::string solver = r.folds.empty() ? "" : r.folds[0].history.value("solver", "");
  out << "logistic regression (" << solver << "): converged in " << converged << " of "
      << r.folds.size() << " folds";
  if (converged == static_cast<int>(r.folds.size())) {
    out << "\n";
    return;
  }
  out << "; the others stopped at the iteration limit (--lbfgs-max-iter / --liblinear-max-iter)\n";
  for (const FoldResult& f : r.folds) {
    if (f.history.value("converged", false)) continue;
    // liblinear's tolerance bounds the dual's projected gradient; L-BFGS's the primal gradient.
    const bool dual = f.history.contains("dual_max_violation");
    out << "  fold " << f.fold + 1 << ": " << f.history.value("iterations", 0) << " iterations, "
        << std::scientific << std::setprecision(2);
    if (dual) {
      out << "largest dual violation " << f.history.value("dual_max_violation", 0.0)
          << " (tolerance " << f.history.value("tolerance", 0.0) << "), primal max |gradient| "
          << f.history.value("grad_max_abs", 0.0);
    } else {
      out << "max |gradient| " << f.history.value("grad_max_abs", 0.0) << " (tolerance "
          << f.history.value("tolerance", 0.0) << ")";
    }
    out << std::fixed << std::setprecision(4) << "\n";
  }
}

}  // namespace

void PrintCvResult(const CvResult& r, std::ostream& out) {
  out << std::fixed << std::setprecision(4);
  out << models::ModelKindName(r.options.kind) << "  tau=" << std::setprecision(1)
      << r.options.spec.tau << " eta=" << r.options.spec.eta << "  "
      << (r.options.leave_one_out
              ? "leave-one-interaction-out (" + std::to_string(r.options.folds) + " folds)"
              : std::to_string(r.options.folds) + "-fold")
      << " cross-validation, p(SED) calibration: " << r.options.calibration << "\n"
      << std::setprecision(4);
  if (!r.options.features.all()) out << "features: " << r.options.features.Describe() << "\n";
  if (r.options.lr_c_auto) {
    out << "lr C per fold (inner " << kLrCInnerFolds << "-fold cross-validation of the training "
        << "interactions, highest AUC):";
    const std::vector<double>& grid = DefaultLrCGrid();
    int at_edge = 0;
    for (const FoldResult& f : r.folds) {
      out << " " << std::setprecision(4) << std::defaultfloat << f.lr_c;
      at_edge += f.lr_c == grid.front() || f.lr_c == grid.back() ? 1 : 0;
    }
    out << std::fixed << "\n";
    if (at_edge > 0) {
      out << "  (" << at_edge << " of " << r.folds.size()
          << " folds chose an end of the grid: the best C may lie beyond it)\n";
    }
  }
  const bool seeds = r.seed_runs.size() > 1;
  if (seeds) {
    out << r.seed_runs.size() << " seeds (" << r.seed_runs.front().seed << " to "
        << r.seed_runs.back().seed << ") on the same folds and validation splits (fold seed "
        << r.options.FoldSeed() << ")\n";
  }
  out << (seeds ? "seed  " : "") << "fold  train  val   test   accuracy  f1      auc     ece     "
      << "threshold  calibration  one-p  distinct  dead\n";
  for (const FoldResult& f : r.folds) {
    if (seeds) out << std::setw(4) << f.seed << "  ";
    out << std::setw(4) << f.fold + 1 << std::setw(7) << f.train_windows << std::setw(6)
        << f.validation_windows << std::setw(7) << f.test_windows << "  " << f.accuracy << "    "
        << f.f1 << "  " << f.auc << "  " << f.ece << "  " << std::setprecision(3) << std::setw(9)
        << std::left << f.threshold << "  " << std::setw(11)
        << (f.calibration_failed() ? "FAILED" : f.calibration) << std::right << std::setprecision(1)
        << std::setw(5) << 100 * f.collapse.mode_share << "%" << std::setw(10)
        << f.collapse.distinct_scores << "  "
        << (f.collapse.hidden_units > 0 ? std::to_string(f.collapse.dead_units) + "/" +
                                              std::to_string(f.collapse.hidden_units)
                                        : std::string("-"))
        << (f.collapse.collapsed ? "  COLLAPSED" : "") << std::setprecision(4) << "\n";
  }
  out << "(one-p: share of test windows on the most common p(SED); distinct: distinct p(SED); "
         "dead: last-hidden-layer units 0 on every test window)\n";
  if (r.collapsed_folds > 0) {
    out << "COLLAPSE: " << r.collapsed_folds << " of " << r.folds.size()
        << " folds give one same p(SED) to at least " << std::setprecision(0)
        << 100 * r.options.collapse_share << std::setprecision(4)
        << " % of their test windows beyond windows with identical inputs: their model gives those "
           "windows one score (a dead "
           "layer emitting its bias, or p(SED) saturated at 0 or 1), which their AUC can only "
           "rank as ties"
        << (r.options.restarts == 0 ? " (--restarts K re-initialises such a network)" : "") << "\n";
    for (const FoldResult& f : r.folds) {
      if (!f.collapse.collapsed) continue;
      out << "  " << (seeds ? "seed " + std::to_string(f.seed) + " " : "") << "fold " << f.fold + 1
          << ": " << std::setprecision(1) << 100 * f.collapse.mode_share
          << " % of test windows at p(SED) " << std::setprecision(4) << f.collapse.mode_p
          << " (identical inputs explain " << std::setprecision(1)
          << 100 * f.collapse.same_input_share << " %), " << std::setprecision(4) << ""
          << f.collapse.distinct_scores << " distinct scores";
      if (f.collapse.hidden_units > 0) {
        out << ", " << f.collapse.dead_units << " of " << f.collapse.hidden_units
            << " last-layer units dead, all of them 0 on " << std::setprecision(1)
            << 100 * f.collapse.all_dead_share << " % of windows" << std::setprecision(4);
      }
      out << "\n";
    }
  }
  for (const FoldResult& f : r.folds) {
    if (f.restarts == 0) continue;
    out << "restarted: " << (seeds ? "seed " + std::to_string(f.seed) + " " : "") << "fold "
        << f.fold + 1 << " re-initialised " << f.restarts
        << " time(s) (validation windows on one p(SED) beyond identical inputs, per attempt:";
    for (double share : f.attempt_validation_mode_share)
      out << " " << std::setprecision(1) << 100 * share << " %";
    out << std::setprecision(4) << ")\n";
  }
  if (r.calibration_failed_folds > 0) {
    out << "calibration failed on " << r.calibration_failed_folds << " of " << r.folds.size()
        << " folds: their scores are uncalibrated (threshold 0.5), their decisions the same as "
           "calibrated ones would be; the pooled ece mixes both\n";
    for (const FoldResult& f : r.folds) {
      if (f.calibration_failed())
        out << "  fold " << f.fold + 1 << ": calibration: " << f.calibration << "\n";
    }
  }
  if (r.options.kind == models::ModelKind::kLogReg) PrintLogRegConvergence(r, out);
  int64_t test_windows = 0;
  for (const FoldResult& f : r.folds) test_windows += f.test_windows;
  out << "protocol " << r.options.protocol << "; test windows whose two logits tie (decided "
      << (models::TieRuleOf(r.options.hp) == TieRule::kSed ? "SED" : "engaged")
      << ", --tie-rule): " << r.test_ties << " of " << test_windows << "\n";
  out << "mean  accuracy " << r.accuracy_mean << " +- " << r.accuracy_sd << "   f1 " << r.f1_mean
      << " +- " << r.f1_sd << "   auc " << r.auc_mean << " +- " << r.auc_sd << "   ece " << r.ece
      << "\n";
  const int n = r.options.folds;  // per seed
  if (r.accuracy_folds < n || r.auc_folds < n) {
    out << "  (over the " << r.auc_folds << " of " << n
        << " folds whose test windows hold both classes; the others have no AUC, accuracy or f1)\n";
  }
  out << "pooled auc " << r.pooled_auc << " (every test window of every fold"
      << (seeds ? "; mean over seeds" : "") << ")\n";
  if (seeds) {
    out << "per seed   accuracy          f1                auc               pooled auc  "
           "collapsed\n";
    for (const SeedRun& s : r.seed_runs) {
      out << std::setw(8) << s.seed << "   " << s.accuracy_mean << " +- " << s.accuracy_sd << "  "
          << s.f1_mean << " +- " << s.f1_sd << "  " << s.auc_mean << " +- " << s.auc_sd << "  "
          << s.pooled_auc << "      " << s.collapsed_folds << "\n";
    }
    out << "between seeds (sd of the " << r.seed_runs.size() << " runs' means)   accuracy "
        << r.accuracy_mean << " +- " << r.accuracy_seed_sd << "   f1 " << r.f1_mean << " +- "
        << r.f1_seed_sd << "   auc " << r.auc_mean << " +- " << r.auc_seed_sd << "\n"
        << "within a seed (fold sd, mean over seeds)        accuracy sd " << r.accuracy_sd
        << "   f1 sd " << r.f1_sd << "   auc sd " << r.auc_sd << "\n";
  }
  if (!r.baselines.empty()) {
    out << "baselines (the same test windows and draws; every choice made on the training folds)\n"
        << "  name          accuracy          f1                auc               pooled auc\n";
    for (const CvResult::BaselineSummary& b : r.baselines) {
      out << "  " << std::left << std::setw(12) << b.name << std::right << "  " << b.accuracy_mean
          << " +- " << b.accuracy_sd << "  " << b.f1_mean << " +- " << b.f1_sd << "  " << b.auc_mean
          << " +- " << b.auc_sd << "  " << b.pooled_auc << "\n";
    }
    out << "  best_feature chosen per fold:";
    for (const auto& [feature, folds] : ChosenFeatures(r)) {
      out << " " << feature << " x" << folds;
    }
    out << "\n";
    const CvResult::BaselineSummary& best = r.baselines[r.best_baseline];
    if (r.bootstrap.resamples == 0) {
      out << "model against the best baseline (" << best.name << "): auc " << r.auc_for_intervals
          << " vs " << best.auc_for_intervals << "\n";
    } else {
      std::set<int> interactions;
      for (const PredictionRow& p : r.predictions) interactions.insert(p.interaction);
      out << "95 % bootstrap intervals (" << r.bootstrap.resamples << " resamples of the "
          << interactions.size() << " test interactions"
          << (seeds ? " and, independently, of the " + std::to_string(r.seed_runs.size()) +
                          " training seeds (training randomness included)"
                    : std::string(" (one seed: training randomness not included)"))
          << "; "
          << (r.options.leave_one_out ? "auc pooled over the folds"
                                      : "auc over pairs of windows of one fold")
          << ", accuracy and f1 over every decision)\n"
          << "  name          auc                    balanced accuracy      f1\n";
      for (int s = 0; s <= kNumBaselines; ++s) {
        const auto& m = r.bootstrap.metrics[s];
        out << "  " << std::left << std::setw(12) << (s == 0 ? "model" : kBaselineNames[s - 1])
            << std::right << "  " << IntervalText(m[kAuc]) << "  "
            << IntervalText(m[kBalancedAccuracy]) << "  " << IntervalText(m[kF1]) << "\n";
      }
      const auto& d = r.bootstrap.difference[0];
      out << "  model - " << best.name << ": auc " << IntervalText(d[kAuc], true)
          << "  balanced accuracy " << IntervalText(d[kBalancedAccuracy], true) << "  f1 "
          << IntervalText(d[kF1], true) << "\n";
      out << "summary: the model " << (r.beats_best_baseline() ? "beats" : "does not beat")
          << " the best baseline (" << best.name << "): auc difference "
          << IntervalText(d[kAuc], true)
          << (r.beats_best_baseline() ? ", the interval above 0\n"
                                      : ", the interval not above 0\n");
    }
  }
  out << std::setprecision(0);
  out << "confusion (balanced test sets, summed over folds" << (seeds ? " and seeds" : "")
      << "; rows = truth)\n"
      << "              pred engaged  pred SED\n"
      << "  engaged     " << std::setw(12) << r.confusion.tn << std::setw(10) << r.confusion.fp
      << "\n"
      << "  SED         " << std::setw(12) << r.confusion.fn << std::setw(10) << r.confusion.tp
      << "\n";
  out << std::setprecision(4);
}

}  // namespace sed

namespace sed {
namespace {
StreamAblationRow AblationRow(const std::string& left_out, const CvResult& r) {
  StreamAblationRow row;
  row.left_out = left_out;
  row.features = r.options.features;
  row.auc = r.auc_for_intervals;
  row.accuracy_mean = r.accuracy_mean;
  row.f1_mean = r.f1_mean;
  row.has_interval = r.bootstrap.resamples > 0;
  if (row.has_interval) row.auc_interval = r.bootstrap.metrics[0][kAuc];
  return row;
}
}  // namespace

StatusOr<std::vector<StreamAblationRow>> RunStreamAblation(
    const std::vector<InteractionData>& corpus, const CvOptions& options, const CvResult& full,
    const AblationProgressFn& announce, const CvProgressFn& progress) {
  std::vector<StreamAblationRow> rows = {AblationRow("none", full)};
  std::vector<StreamId> streams = options.features.streams;
  if (streams.empty()) streams.assign(kAllStreams.begin(), kAllStreams.end());
  if (streams.size() < 2)
    return Status::InvalidArgument("--report-streams needs at least 2 streams to leave one out");
  for (size_t k = 0; k < streams.size(); ++k) {
    const std::string name = GetStreamInfo(streams[k]).name;
    if (announce) announce(static_cast<int>(k) + 1, static_cast<int>(streams.size()), name);
    CvOptions o = options;
    o.features = WithoutStream(options.features, streams[k]);
    auto r = RunCrossValidation(corpus, o, progress);
    if (!r.ok()) return r.status().WithContext("--report-streams, without " + name);
    rows.push_back(AblationRow(name, *r));
  }
  return rows;
}

void PrintStreamAblation(const std::vector<StreamAblationRow>& rows, std::ostream& out) {
  if (rows.empty()) return;
  out << "streams left out one at a time (same folds, seed and windows; auc over (SED, engaged) "
         "pairs of a fold, 95 % interval of each run's own bootstrap)\n"
      << "  left out    features  auc     95 % interval     auc - full  accuracy  f1\n";
  const double full = rows.front().auc;
  char line[200];
  for (const StreamAblationRow& r : rows) {
    char interval[48] = "-";
    if (r.has_interval)
      std::snprintf(interval, sizeof interval, "[%.4f, %.4f]", r.auc_interval.lo,
                    r.auc_interval.hi);
    std::snprintf(line, sizeof line, "  %-10s  %8d  %.4f  %-16s  %+.4f     %.4f    %.4f\n",
                  r.left_out.c_str(), r.features.used_count(), r.auc, interval, r.auc - full,
                  r.accuracy_mean, r.f1_mean);
    out << line;
  }
}

nlohmann::json StreamAblationJson(const std::vector<StreamAblationRow>& rows) {
  nlohmann::json out = nlohmann::json::array();
  const double full = rows.empty() ? 0.0 : rows.front().auc;
  for (const StreamAblationRow& r : rows) {
    nlohmann::json j = {
        {"left_out", r.left_out},           {"features", r.features.ToJson()},
        {"auc", NanToZero(r.auc)},          {"auc_minus_full", NanToZero(r.auc - full)},
        {"accuracy_mean", r.accuracy_mean}, {"f1_mean", r.f1_mean}};
    if (r.has_interval) j["auc_interval"] = IntervalJson(r.auc_interval);
    out.push_back(j);
  }
  return out;
}

}  // namespace sed
