#pragma once
// Training on a whole corpus for export (`train_sed fit`) and offline prediction with an exported
// model (`train_sed predict`). fit holds out `validation_fraction` of the labelled interactions for
// early stopping and calibration, fits the normalisation on all labelled interactions (there is no
// test data here), trains, calibrates, and writes a self-contained TorchScript file whose
// metadata says everything the daemon needs (docs/models.md). predict runs that file over every
// full window of a corpus through the same feature pipeline: exactly the decisions the daemon
// makes. Thread-safety: one call at a time per process.

#include <nlohmann/json.hpp>
#include <ostream>
#include <string>
#include <vector>

#include "sedmon/corpus.h"
#include "sedmon/cv.h"
#include "sedmon/model.h"
#include "sedmon/window.h"
#include "sedmon/windows.h"

namespace sed {

struct ModelFile;  // sedmon/model_file.h (LibTorch): here only by reference

struct FitOptions {
  models::ModelKind kind = models::ModelKind::kLstm;
  models::HyperParams hp;
  WindowSpec spec;
  uint64_t seed = 1;
  std::string protocol = "sedmon";  // the preset the settings were resolved from
  double validation_fraction = 0.1;
  std::string calibration = "platt";
  // The corpus's columns and transforms (CorpusInputMapping), recorded in the model for the daemon.
  InputMapping input = InputMapping::Default();
  // How the corpus was read: the model records it (ModelInfo::dialog, provenance "data").
  CorpusOptions reading;
  // lr: C chosen by an inner cross-validation of the training interactions (SplitOptions).
  bool lr_c_auto = false;
  // Re-initialisations of a network whose validation scores collapse (SplitOptions::restarts).
  int restarts = 0;
};

struct FitResult {
  models::TrainedModel model;
  Normalizer stats;
  std::vector<std::string> train_ids, validation_ids;
  int64_t train_windows = 0, validation_windows = 0;
  // On the validation split, after calibration.
  double validation_accuracy = 0, validation_balanced_accuracy = 0, validation_f1 = 0,
         validation_auc = 0, validation_ece = 0;
  double lr_c = 0;                                     // the C trained with (lr)
  std::vector<std::pair<double, double>> lr_c_search;  // FitOptions::lr_c_auto: (C, inner AUC)
  nlohmann::json Metrics() const;
};

StatusOr<FitResult> FitModel(const std::vector<InteractionData>& corpus, const FitOptions& options,
                             const CvProgressFn& progress = {});

// A 64-bit FNV-1a fingerprint (hex) of the corpus as the pipeline saw it: interaction ids, block
// indices, features and labels. Two corpora with the same fingerprint gave the same training data.
std::string CorpusFingerprint(const std::vector<InteractionData>& corpus);

// Writes the model atomically with its metadata (feature names, block length, tau, eta, threshold,
// model kind, hyper-parameters, training metrics, corpus fingerprint, sedmon version), and, when
// given, the corpus folder's provenance (sedmon/corpus_provenance.h) and the run
// (sedmon/run_info.h).
Status ExportFitted(const FitResult& fit, const FitOptions& options,
                    const std::vector<InteractionData>& corpus, const std::string& corpus_dir,
                    const std::string& path, const nlohmann::json& corpus_provenance = nullptr,
                    const nlohmann::json& run = nullptr);

struct PredictionCsvRow {
  std::string interaction;
  double t, t_label;
  int8_t label;
  float p_sed;
  WindowProvenance provenance;  // as the daemon's Decision has it (sedmon/window.h)
};
// LoadModelFile for PredictCorpus, for a caller that includes no LibTorch: *info gets the file's
// metadata (what the corpus must be read with).
StatusOr<std::shared_ptr<ModelFile>> LoadModelForPredict(const std::string& path, ModelInfo* info);
// Every full window of the given interactions (all when empty), in time order.
StatusOr<std::vector<PredictionCsvRow>> PredictCorpus(ModelFile& model,
                                                      const std::vector<InteractionData>& corpus);
// interaction,t,t_label,annotated,p_sed, then the window's provenance as the daemon's decisions
// carry it (coverage_robot .. coverage_dialog, partial, late_samples: 0 offline). `annotated` is
// the annotators' label of the window (empty where none), not the model's decision (p_sed >= the
// model's threshold).
void WritePredictionRows(const std::vector<PredictionCsvRow>& rows, std::ostream& out);

}  // namespace sed
