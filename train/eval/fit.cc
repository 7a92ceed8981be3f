#include "sedmon/fit.h"

#include <cmath>
#include <cstdio>
#include <cstring>
#include <iomanip>
#include <random>

#include "sedmon/dataset.h"
#include "sedmon/features.h"
#include "sedmon/model_file.h"
#include "sedmon/torchscript_export.h"
#include "sedmon/version.h"

namespace sed {
namespace {

constexpr int64_t kPredictBatch = 4096;

void Shuffle(std::vector<int>* v, uint64_t seed) {
  std::mt19937_64 rng(seed);
  for (size_t i = v->size(); i > 1; --i) std::swap((*v)[i - 1], (*v)[rng() % i]);
}

struct Fnv {
  uint64_t h = 1469598103934665603ull;
  void Add(const void* data, size_t n) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (size_t i = 0; i < n; ++i) h = (h ^ p[i]) * 1099511628211ull;
  }
};

}  // namespace

nlohmann::json FitResult::Metrics() const {
  return {{"validation_accuracy", validation_accuracy},
          {"validation_balanced_accuracy", validation_balanced_accuracy},
          {"validation_f1", validation_f1},
          {"validation_auc", std::isnan(validation_auc) ? 0.0 : validation_auc},
          {"validation_ece", validation_ece},
          {"train_windows", train_windows},
          {"validation_windows", validation_windows},
          {"train_interactions", train_ids.size()},
          {"validation_interactions", validation_ids}};
}

StatusOr<FitResult> FitModel(const std::vector<InteractionData>& corpus, const FitOptions& options,
                             const CvProgressFn& progress) {
  SED_RETURN_IF_ERROR(options.spec.Validate());
  SED_RETURN_IF_ERROR(options.hp.Validate());
  std::vector<int> labelled;
  for (int i = 0; i < static_cast<int>(corpus.size()); ++i) {
    if (corpus[i].has_labels) labelled.push_back(i);
  }
  if (labelled.size() < 2) {
    return Status::InvalidArgument(
        "fit needs at least 2 labelled interactions (one for validation), got " +
        std::to_string(labelled.size()));
  }
  std::vector<int> shuffled = labelled;
  Shuffle(&shuffled, options.seed * 7919 + 1000003);
  const int n_val =
      std::max(1, static_cast<int>(std::lround(options.validation_fraction *
                                               static_cast<double>(labelled.size()))));
  std::vector<int> val(shuffled.begin(), shuffled.begin() + n_val);
  std::vector<int> train(shuffled.begin() + n_val, shuffled.end());
  std::sort(val.begin(), val.end());
  std::sort(train.begin(), train.end());
  SplitOptions so{options.kind, options.hp, options.spec, options.calibration, {}};
  so.hp.seed = options.seed;
  so.restarts = options.restarts;
  if (options.lr_c_auto) so.lr_c_grid = DefaultLrCGrid();
  auto split = TrainOnSplit(corpus, train, val, labelled, so, [&](const models::EpochReport* e) {
    if (!progress) return;
    if (e == nullptr)
      progress({0, 1, "train", 0, so.hp.max_epochs, 0, 0});
    else
      progress({0, 1, "epoch", e->epoch, e->max_epochs, e->train_loss, e->val_accuracy});
  });
  if (!split.ok()) return split.status();
  // A served model's confidence is part of its output: fit does not export one whose calibration
  // failed behind the user's back.
  if (!split->calibration.ok()) return split->calibration.WithContext("calibration");
  if (progress) progress({0, 1, "evaluate", 0, 0, 0, 0});
  FitResult r;
  r.model = std::move(split->model);
  r.stats = std::move(split->stats);
  for (int i : train) r.train_ids.push_back(corpus[i].id);
  for (int i : val) r.validation_ids.push_back(corpus[i].id);
  r.train_windows = split->train_windows;
  r.lr_c = split->lr_c;
  r.lr_c_search = split->lr_c_search;
  r.validation_windows = split->validation_windows;
  const double thr = r.model.decision_threshold();
  const Confusion c =
      ConfusionAt(split->validation_p, split->validation_y, thr, r.model.tie_rule());
  r.validation_accuracy = c.Accuracy();
  r.validation_balanced_accuracy = c.BalancedAccuracy();
  r.validation_f1 = c.MacroF1();
  r.validation_auc = RocAuc(split->validation_p, split->validation_y);
  r.validation_ece = ReliabilityDiagram(split->validation_p, split->validation_y).ece;
  return r;
}

std::string CorpusFingerprint(const std::vector<InteractionData>& corpus) {
  Fnv f;
  for (const InteractionData& d : corpus) {
    f.Add(d.id.data(), d.id.size());
    for (const Block& b : d.blocks) {
      f.Add(&b.index, sizeof b.index);
      f.Add(b.features.data(), sizeof b.features);
    }
    if (d.has_labels) {
      f.Add(d.labels.usable.data(), d.labels.usable.size());
      f.Add(d.labels.label.data(), d.labels.label.size());
    }
  }
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(f.h));
  return hex;
}

Status ExportFitted(const FitResult& fit, const FitOptions& options,
                    const std::vector<InteractionData>& corpus, const std::string& corpus_dir,
                    const std::string& path, const nlohmann::json& corpus_provenance,
                    const nlohmann::json& run) {
  const models::Normalizer norm = models::ToTorch(fit.stats);
  ModelInfo info = ModelMetadata(options.kind, options.spec, options.input, options.reading,
                                 options.calibration, options.seed);
  info.provenance.update(nlohmann::json{
      {"protocol",
       {{"name", options.protocol},
        {"validation_fraction", options.validation_fraction},
        {"calibration", options.calibration}}},
      {"training_metrics", fit.Metrics()},
      {"normalisation", {{"fitted_on_blocks", fit.stats.blocks()}}},
      {"corpus",
       {{"path", corpus_dir},
        {"fingerprint", CorpusFingerprint(corpus)},
        {"interactions", corpus.size()}}},
  });
  if (corpus_provenance.is_object()) info.provenance["corpus"]["provenance"] = corpus_provenance;
  if (!run.is_null()) info.provenance["run"] = run;
  if (options.lr_c_auto) {
    info.provenance["lr_c_auto"] = {{"chosen", fit.lr_c},
                                    {"inner_folds", kLrCInnerFolds},
                                    {"search", LrCSearchJson(fit.lr_c_search)}};
  }
  return models::ExportTorchScript(fit.model, norm, info, path);
}

StatusOr<std::shared_ptr<ModelFile>> LoadModelForPredict(const std::string& path, ModelInfo* info) {
  SED_ASSIGN_OR_RETURN(ModelFile file, LoadModelFile(path));
  *info = file.info;
  return std::make_shared<ModelFile>(std::move(file));
}

StatusOr<std::vector<PredictionCsvRow>> PredictCorpus(ModelFile& model,
                                                      const std::vector<InteractionData>& corpus) {
  std::vector<PredictionCsvRow> rows;
  for (int i = 0; i < static_cast<int>(corpus.size()); ++i) {
    const std::vector<WindowRef> windows = AllWindows(corpus, i, model.info.spec);
    for (size_t s = 0; s < windows.size(); s += kPredictBatch) {
      const size_t e = std::min(windows.size(), s + static_cast<size_t>(kPredictBatch));
      std::vector<WindowRef> batch(windows.begin() + static_cast<std::ptrdiff_t>(s),
                                   windows.begin() + static_cast<std::ptrdiff_t>(e));
      auto p = model.Predict(GatherWindows(corpus, batch, model.info.spec));
      if (!p.ok()) return p.status().WithContext("interaction " + corpus[i].id);
      torch::Tensor pc = p->contiguous().to(torch::kFloat32);
      const float* pp = pc.data_ptr<float>();
      for (size_t k = 0; k < batch.size(); ++k) {
        const double t = corpus[i].blocks[batch[k].end].start();
        const int blocks = model.info.spec.blocks();
        rows.push_back(
            {corpus[i].id, t, t - model.info.spec.eta, batch[k].label, pp[k],
             ProvenanceOf(corpus[i].blocks.begin() + (batch[k].end - (blocks - 1)), blocks)});
      }
    }
  }
  return rows;
}

void WritePredictionRows(const std::vector<PredictionCsvRow>& rows, std::ostream& out) {
  out << "interaction,t,t_label,annotated,p_sed,coverage_robot,coverage_openface,"
         "coverage_opensmile,coverage_dialog,partial,late_samples\n"
      << std::setprecision(9);
  for (const PredictionCsvRow& r : rows) {
    out << r.interaction << ',' << r.t << ',' << r.t_label << ',';
    if (r.label >= 0) out << static_cast<int>(r.label);
    out << ',' << r.p_sed << std::setprecision(6);
    for (float c : r.provenance.coverage) out << ',' << c;
    out << ',' << (r.provenance.partial ? 1 : 0) << ',' << r.provenance.late << '\n'
        << std::setprecision(9);
  }
}

}  // namespace sed
