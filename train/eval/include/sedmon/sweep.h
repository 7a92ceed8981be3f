#pragma once
// The tau x eta sweep of the paper's Table 2 (and, across models, its Figure 4). Each cell (model,
// tau, eta) is one cross-validation whose result is written atomically to its own file in the state
// folder, so that a stopped sweep resumes where it stopped, a Slurm job array or GNU parallel can
// run one cell per process (`--only TAU,ETA`, or `--cell-index K` / `--only` alone for
// $SLURM_ARRAY_TASK_ID: the K-th of SweepTables::Cells), and `--merge` combines whatever cells
// exist into the tables and pictures. A cell file records the settings it was computed with (model,
// hyper- parameters, folds, seed, corpus fingerprint); a file with other settings is not reused.
// Thread-safety: one sweep per state folder at a time per cell (distinct cells may run
// concurrently).

#include <nlohmann/json.hpp>
#include <ostream>
#include <string>
#include <vector>

#include "sedmon/cv.h"
#include "sedmon/plots.h"
#include "sedmon/status.h"

namespace sed {

// "0-6" (step 1), "0-3:0.5" (step 0.5), "1,2,5" or "5".
StatusOr<std::vector<double>> ParseRange(const std::string& text, const char* flag);

struct SweepCell {
  std::string model;
  double tau = 0, eta = 0;
  // accuracy, f1, auc ({mean, sd}), ece, confusion, roc, seconds, settings, corpus, run
  nlohmann::json result;
};

// The settings that must match for a cell file to be reused.
nlohmann::json CellSettings(const CvOptions& options, const std::string& corpus_fingerprint);
std::string CellFileName(const std::string& model, double tau, double eta);

// Runs one cell unless its file exists with the same settings; returns the cell. A computed cell
// records `corpus_provenance` (sedmon/corpus_provenance.h; not a setting: it names the corpus, the
// fingerprint identifies it) and its run (sedmon/run_info.h).
StatusOr<SweepCell> RunOrLoadCell(const std::vector<InteractionData>& corpus,
                                  const std::string& fingerprint, const CvOptions& options,
                                  const std::string& state_dir, bool* reused,
                                  const CvProgressFn& progress = {},
                                  const nlohmann::json& corpus_provenance = nullptr);

// Every cell file in the state folder.
StatusOr<std::vector<SweepCell>> LoadCells(const std::string& state_dir);

// A cell of the grid, before it is run.
struct SweepCellKey {
  std::string model;
  double tau = 0, eta = 0;
};

struct SweepTables {
  std::vector<std::string> models;
  std::vector<double> taus, etas;
  // The cells a sweep runs, in the order it runs them (model, then tau, then eta), without those
  // with eta > tau (a buffer longer than the window is not a cell). Element K is `--cell-index K`,
  // so a job array of Cells().size() tasks numbered from 0 covers the sweep.
  std::vector<SweepCellKey> Cells() const;
  // The cells of `cells` that are in this grid (a state folder holds every sweep's cells; a merge
  // of a subset reports that subset only).
  std::vector<SweepCell> Select(const std::vector<SweepCell>& cells) const;
  // The tables of the grid's cells (Select), with what the cells record of their corpus, protocol
  // and seeds ("corpora", "protocols", "seeds_min", "seeds_max") and of their runs ("runs").
  nlohmann::json ToJson(const std::vector<SweepCell>& cells) const;
};
// What the captions of a sweep's pictures say, from what its cells record.
CaptionFacts SweepCaptionFacts(const std::vector<SweepCell>& cells);
// Table 2 in text: for each model and metric, tau rows and eta columns (tau >= eta), "-" where a
// cell is missing.
void PrintTables(const std::vector<SweepCell>& cells, const SweepTables& grid, std::ostream& out);
// Heat maps per model and metric (only for a grid of at least two taus and two etas: a one-row
// grid is the lines picture, and its heat map would overwrite the full grid's of another merge into
// the same folder), metrics across eta per tau (all models, with the fold and seed sd as error
// bars), ROC curves of all models per (tau, eta) where more than one model exists. Every picture
// carries the caption of SweepCaptionFacts.
Status WriteSweepPlots(const std::vector<SweepCell>& cells, const SweepTables& grid,
                       const std::string& dir);

}  // namespace sed
