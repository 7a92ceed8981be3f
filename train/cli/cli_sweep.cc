// train_sed sweep: the tau x eta table of the paper (Table 2), resumable and splittable per cell.
#include <cstdlib>
#include <iostream>
#include <sstream>

#include "cli.h"
#include "cli_common.h"
#include "sedmon/cli_main.h"
#include "sedmon/corpus_provenance.h"
#include "sedmon/fit.h"
#include "sedmon/run_info.h"
#include "sedmon/sweep.h"

namespace sed::cli {
namespace {

struct SweepFlags {
  CorpusFlags corpus;
  ModelFlags model;
  SeedFlags seeds;
  std::string models = "lstm", taus = "0-6", etas = "0-5", state = "sweep", json, plots, only;
  int cell_index = -1;
  bool merge = false, list_cells = false;
  int folds = 3, draws = 10;
};

std::vector<std::string> SplitModels(const std::string& s) {
  if (s == "all") return {"lr", "dnn", "gru", "lstm"};
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string m;
  while (std::getline(ss, m, ',')) out.push_back(m);
  return out;
}

std::string Num(double x) {
  std::ostringstream out;
  out << x;
  return out.str();
}

// The K-th cell of the grid, K from --cell-index or, for `--only` alone, $SLURM_ARRAY_TASK_ID.
StatusOr<SweepCellKey> CellByIndex(const SweepTables& grid, int flag_index) {
  std::string what = "--cell-index " + std::to_string(flag_index);
  long index = flag_index;
  if (flag_index < 0) {
    const char* env = std::getenv("SLURM_ARRAY_TASK_ID");
    if (env == nullptr) {
      return Status::InvalidArgument(
          "--only without TAU,ETA takes the cell from $SLURM_ARRAY_TASK_ID, which is not set (a "
          "job array task sets it; else give --only TAU,ETA or --cell-index K)");
    }
    what = std::string("SLURM_ARRAY_TASK_ID=") + env;
    char* end = nullptr;
    index = std::strtol(env, &end, 10);
    if (*env == '\0' || *end != '\0' || index < 0)
      return Status::InvalidArgument(what + ": expected a cell index 0, 1, ...");
  }
  const std::vector<SweepCellKey> cells = grid.Cells();
  if (index >= static_cast<long>(cells.size())) {
    return Status::InvalidArgument(what + ": the sweep has " + std::to_string(cells.size()) +
                                   " cells, numbered 0-" + std::to_string(cells.size() - 1) +
                                   " (--list-cells prints them)");
  }
  return cells[index];
}

const bool kRegistered = RegisterCommands(/*order=*/45, [](CLI::App& app) {
  auto f = std::make_shared<SweepFlags>();
  auto* cmd = app.add_subcommand(
      "sweep",
      "Cross-validate over tau x eta (the paper's Table 2) for one or more models; resumable");
  cmd->add_option("--corpus", f->corpus.dir, "Corpus folder (not needed with --merge)");
  cmd->add_option("--opensmile-mapping", f->corpus.options.opensmile_mapping,
                  "openSMILE column mapping")
      ->capture_default_str();
  f->corpus.label_point = AddCorpusReadingFlags(cmd, &f->corpus.options);
  AddModelFlags(cmd, &f->model, /*with_kind=*/false);
  AddSeedFlags(cmd, &f->seeds);
  cmd->add_option("--model", f->models, "Model(s): lr, dnn, gru, lstm, a comma list, or all")
      ->capture_default_str();
  cmd->add_option("--tau", f->taus, "Observation windows: 5, 1,2,5, 0-6 or 0-3:0.5")
      ->capture_default_str();
  cmd->add_option("--eta", f->etas, "Buffers (cells with eta > tau are skipped)")
      ->capture_default_str();
  cmd->add_option("--folds", f->folds, "Folds (at least 2)")
      ->capture_default_str()
      ->check(CLI::Range(2, 1000000));
  cmd->add_option("--draws", f->draws, "Balanced test sets per fold")->capture_default_str();
  cmd->add_option("--state", f->state, "Folder of per-cell result files (resume, --only, --merge)")
      ->capture_default_str();
  // --only alone (no value) is the job-array form: the cell is $SLURM_ARRAY_TASK_ID's.
  CLI::Option* only =
      cmd->add_option("--only", f->only,
                      "Run a single cell and exit (for job arrays): TAU,ETA (every --model), or "
                      "no value for cell $SLURM_ARRAY_TASK_ID (as --cell-index)")
          ->expected(0, 1);
  cmd->add_option("--cell-index", f->cell_index,
                  "Run the K-th cell (from 0, in --list-cells order) and exit; e.g. GNU parallel's "
                  "{} or a job array's task id")
      ->check(CLI::NonNegativeNumber)
      ->excludes(only);
  cmd->add_flag("--list-cells", f->list_cells,
                "Print the cells (index model tau eta, one a line) and exit: index K is "
                "--cell-index K");
  cmd->add_flag("--merge", f->merge,
                "Do not train: combine the cell files of --state that are in --model, --tau and "
                "--eta");
  cmd->add_option("--json", f->json, "Write the tables as JSON to this file ('-': stdout)");
  cmd->add_option("--plots", f->plots, "Folder for heat maps, metrics across eta, ROC curves");
  cmd->callback([f, only] {
    // Every flag is checked before the corpus is read: a usage error costs nothing (exit 2).
    auto protocol = ResolveModelFlags(&f->model);
    ExitOnUsageError(protocol.status());
    ApplyProtocolToCorpus(*protocol, &f->corpus);
    if (f->model.lr_c_auto) {
      ExitOnUsageError(Status::InvalidArgument(
          "--lr-c auto is a cv and fit option (a sweep cell is keyed by its fixed settings); "
          "give a number, or run cv --model lr --lr-c auto per cell"));
    }
    SweepTables grid;
    grid.models = SplitModels(f->models);
    for (const std::string& m : grid.models) ExitOnUsageError(models::ParseModelKind(m).status());
    auto taus = ParseRange(f->taus, "--tau");
    ExitOnUsageError(taus.status());
    auto etas = ParseRange(f->etas, "--eta");
    ExitOnUsageError(etas.status());
    grid.taus = *taus;
    grid.etas = *etas;
    const bool one_cell = only->count() > 0 || f->cell_index >= 0;
    if (only->count() > 0 && !f->only.empty()) {
      auto cell = ParseRange(f->only, "--only");
      ExitOnUsageError(cell.status());
      if (cell->size() != 2)
        ExitOnUsageError(Status::InvalidArgument("--only takes TAU,ETA, e.g. --only 5,2"));
      const double tau = (*cell)[0], eta = (*cell)[1];
      if (eta > tau + 1e-9) {
        ExitOnUsageError(Status::InvalidArgument("--only " + f->only + ": eta " + Num(eta) +
                                                 " > tau " + Num(tau) +
                                                 " is not a cell (the buffer is longer than the "
                                                 "observation window)"));
      }
      grid.taus = {tau};
      grid.etas = {eta};
    } else if (one_cell) {
      auto cell = CellByIndex(grid, only->count() > 0 ? -1 : f->cell_index);
      ExitOnUsageError(cell.status());
      grid = SweepTables{{cell->model}, {cell->tau}, {cell->eta}};
    }
    const std::vector<SweepCellKey> cells_to_run = grid.Cells();
    if (cells_to_run.empty()) {
      ExitOnUsageError(Status::InvalidArgument("--tau " + f->taus + " --eta " + f->etas +
                                               ": no cell has eta <= tau"));
    }
    for (const SweepCellKey& c : cells_to_run)
      ExitOnUsageError(MakeWindowSpec(c.tau, c.eta).status());
    if (f->list_cells) {
      for (size_t k = 0; k < cells_to_run.size(); ++k) {
        std::cout << k << " " << cells_to_run[k].model << " " << Num(cells_to_run[k].tau) << " "
                  << Num(cells_to_run[k].eta) << "\n";
      }
      return;
    }
    if (!f->merge && f->corpus.dir.empty())
      ExitOnUsageError(Status::InvalidArgument("--corpus is required unless --merge"));
    // Every output before any training: the cells' folder, and the tables unless this is one cell
    // of a job array (which writes only its cell).
    const std::string no_output;
    ExitOnError(CheckOutputs({{"--state", f->merge ? no_output : f->state, /*folder=*/true},
                              {"--json", one_cell && !f->merge ? no_output : f->json},
                              {"--plots", one_cell && !f->merge ? no_output : f->plots,
                               /*folder=*/true}}));
    const RunStart started = RunStart::Now();
    if (!f->merge) {
      auto corpus = LoadCorpusWithProgress(f->corpus);
      ExitOnError(corpus.status());
      const std::string fingerprint = CorpusFingerprint(*corpus);
      auto provenance = ReadCorpusProvenance(f->corpus.dir);
      ExitOnError(provenance.status());
      int done = 0;
      for (const SweepCellKey& key : cells_to_run) {
        CvOptions o;
        o.protocol = protocol->name;
        o.validation_fraction = protocol->validation_fraction;
        o.kind = *models::ParseModelKind(key.model);
        o.hp = f->model.hp;
        o.seed = f->model.seed;
        o.seeds = f->seeds.seeds;
        if (f->seeds.fold_seed_option->count() > 0) o.fold_seed = f->seeds.fold_seed;
        o.restarts = protocol->restarts;
        o.collapse_share = f->seeds.collapse_share;
        o.folds = f->folds;
        o.balanced_draws = f->draws;
        o.calibration = protocol->calibration;
        o.reading = f->corpus.options;
        o.spec = *MakeWindowSpec(key.tau, key.eta);
        ++done;
        std::cerr << "[sweep] cell " << done << "/" << cells_to_run.size() << ": " << key.model
                  << " tau=" << key.tau << " eta=" << key.eta << "\n";
        std::shared_ptr<Progress> progress;
        bool reused = false;
        auto cell = RunOrLoadCell(
            *corpus, fingerprint, o, f->state, &reused,
            [&](const CvProgress& p) {
              if (std::string(p.stage) == "train") {
                progress = std::make_shared<Progress>(
                    (p.seeds > 1 ? "  seed " + std::to_string(p.seed_index + 1) + "/" +
                                       std::to_string(p.seeds)
                                 : std::string()) +
                        "  fold " + std::to_string(p.fold + 1) + "/" + std::to_string(p.folds),
                    p.max_epochs);
              } else if (std::string(p.stage) == "epoch" && progress) {
                progress->Update(p.epoch);
              } else if (progress) {
                progress->Done();
              }
            },
            *provenance);
        progress.reset();
        ExitOnError(cell.status());
        std::cerr << "[sweep]   " << (reused ? "reused " : "done: ") << "accuracy "
                  << cell->result["accuracy"]["mean"].get<double>() << ", f1 "
                  << cell->result["f1"]["mean"].get<double>() << ", auc "
                  << cell->result["auc"]["mean"].get<double>();
        const nlohmann::json& solver = cell->result.value("solver", nlohmann::json());
        if (solver.is_object())
          std::cerr << ", " << solver.value("name", "") << " converged in "
                    << solver.value("converged_folds", 0) << " of " << solver["folds"].size()
                    << " folds";
        std::cerr << "\n";
      }
      if (one_cell) return;  // one cell of a job array: the merge comes later
    }
    // The state folder holds every sweep's cells: the tables and pictures are this grid's only.
    auto all_cells = LoadCells(f->state);
    ExitOnError(all_cells.status());
    const std::vector<SweepCell> selected = grid.Select(*all_cells);
    const std::vector<SweepCell>* cells = &selected;
    PrintTables(*cells, grid, TextOut(f->json));
    if (!f->json.empty()) {
      // This invocation's run (a merge's is short); each cell carries the run that computed it.
      nlohmann::json j = grid.ToJson(*cells);
      j["run"] = RunJson(started, f->model.hp.threads);
      ExitOnError(WriteJsonReport(f->json, std::move(j)));
    }
    if (!f->plots.empty()) {
      ExitOnError(WriteSweepPlots(*cells, grid, f->plots));
      std::cerr << "pictures in " << f->plots << "\n";
    }
  });
});

}  // namespace
}  // namespace sed::cli
