// train_sed sweep: the tau x eta table of the paper (Table 2), resumable and splittable per cell.
#include <iostream>
#include <sstream>

#include "infer/atomic_file.h"
#include "train/cli.h"
#include "train/cli_common.h"
#include "train/fit.h"
#include "train/sweep.h"

namespace sed::cli {
namespace {

struct SweepFlags {
  CorpusFlags corpus;
  ModelFlags model;
  std::string models = "lstm", taus = "0-6", etas = "0-5", state = "sweep", json, plots, only;
  bool merge = false;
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

const bool kRegistered = RegisterCommands(/*order=*/45, [](CLI::App& app) {
  auto f = std::make_shared<SweepFlags>();
  auto* cmd = app.add_subcommand(
      "sweep",
      "Cross-validate over tau x eta (the paper's Table 2) for one or more models; resumable");
  cmd->add_option("--corpus", f->corpus.dir, "Corpus folder (not needed with --merge)");
  cmd->add_option("--opensmile-mapping", f->corpus.options.opensmile_mapping,
                  "openSMILE column mapping")
      ->capture_default_str();
  AddCorpusReadingFlags(cmd, &f->corpus.options);
  AddModelFlags(cmd, &f->model, /*with_kind=*/false);
  cmd->add_option("--model", f->models, "Model(s): lr, dnn, gru, lstm, a comma list, or all")
      ->capture_default_str();
  cmd->add_option("--tau", f->taus, "Observation windows: 5, 1,2,5, 0-6 or 0-3:0.5")
      ->capture_default_str();
  cmd->add_option("--eta", f->etas, "Buffers (cells with eta > tau are skipped)")
      ->capture_default_str();
  cmd->add_option("--folds", f->folds, "Folds")->capture_default_str();
  cmd->add_option("--draws", f->draws, "Balanced test sets per fold")->capture_default_str();
  cmd->add_option("--state", f->state, "Folder of per-cell result files (resume, --only, --merge)")
      ->capture_default_str();
  cmd->add_option("--only", f->only, "Run a single cell TAU,ETA (for job arrays) and exit");
  cmd->add_flag("--merge", f->merge, "Do not train: combine the cell files of --state");
  cmd->add_option("--json", f->json, "Write the tables as JSON");
  cmd->add_option("--plots", f->plots, "Folder for heat maps, metrics across eta, ROC curves");
  cmd->callback([f] {
    auto protocol = ResolveModelFlags(&f->model);
    ExitOnError(protocol.status());
    if (f->model.lr_c_auto) {
      ExitOnError(Status::InvalidArgument(
          "--lr-c auto is a cv and fit option (a sweep cell is keyed by its fixed settings); "
          "give a number, or run cv --model lr --lr-c auto per cell"));
    }
    std::vector<std::string> models = SplitModels(f->models);
    for (const std::string& m : models) ExitOnError(models::ParseModelKind(m).status());
    auto taus = ParseRange(f->taus, "--tau");
    ExitOnError(taus.status());
    auto etas = ParseRange(f->etas, "--eta");
    ExitOnError(etas.status());
    if (!f->only.empty()) {
      auto cell = ParseRange(f->only, "--only");
      ExitOnError(cell.status());
      if (cell->size() != 2)
        ExitOnError(Status::InvalidArgument("--only takes TAU,ETA, e.g. --only 5,2"));
      *taus = {(*cell)[0]};
      *etas = {(*cell)[1]};
    }
    if (!f->merge) {
      if (f->corpus.dir.empty())
        ExitOnError(Status::InvalidArgument("--corpus is required unless --merge"));
      auto corpus = LoadCorpusWithProgress(f->corpus);
      ExitOnError(corpus.status());
      const std::string fingerprint = CorpusFingerprint(*corpus);
      int total = 0, done = 0;
      for (double tau : *taus)
        for (double eta : *etas) total += eta <= tau + 1e-9 ? 1 : 0;
      total *= static_cast<int>(models.size());
      for (const std::string& m : models) {
        for (double tau : *taus) {
          for (double eta : *etas) {
            if (eta > tau + 1e-9) continue;
            CvOptions o;
            o.protocol = protocol->name;
            o.validation_fraction = protocol->validation_fraction;
            o.kind = *models::ParseModelKind(m);
            o.hp = f->model.hp;
            o.seed = f->model.seed;
            o.folds = f->folds;
            o.balanced_draws = f->draws;
            o.calibration = protocol->calibration;
            o.reading = f->corpus.options;
            auto spec = MakeWindowSpec(tau, eta);
            ExitOnError(spec.status());
            o.spec = *spec;
            ++done;
            std::cerr << "[sweep] cell " << done << "/" << total << ": " << m << " tau=" << tau
                      << " eta=" << eta << "\n";
            std::shared_ptr<Progress> progress;
            bool reused = false;
            auto cell =
                RunOrLoadCell(*corpus, fingerprint, o, f->state, &reused, [&](const CvProgress& p) {
                  if (std::string(p.stage) == "train") {
                    progress = std::make_shared<Progress>(
                        "  fold " + std::to_string(p.fold + 1) + "/" + std::to_string(p.folds),
                        p.max_epochs);
                  } else if (std::string(p.stage) == "epoch" && progress) {
                    progress->Update(p.epoch);
                  } else if (progress) {
                    progress->Done();
                  }
                });
            progress.reset();
            ExitOnError(cell.status());
            std::cerr << "[sweep]   " << (reused ? "reused " : "done: ") << "accuracy "
                      << cell->result["accuracy"]["mean"].get<double>() << ", f1 "
                      << cell->result["f1"]["mean"].get<double>() << ", auc "
                      << cell->result["auc"]["mean"].get<double>() << "\n";
          }
        }
      }
      if (!f->only.empty()) return;  // one cell of a job array: the merge comes later
    }
    auto cells = LoadCells(f->state);
    ExitOnError(cells.status());
    SweepTables grid{models, *taus, *etas};
    PrintTables(*cells, grid, std::cout);
    if (!f->json.empty()) {
      ExitOnError(WriteFileAtomically(
          f->json, [&](std::ostream& out) { out << grid.ToJson(*cells).dump(2) << "\n"; }));
    }
    if (!f->plots.empty()) {
      ExitOnError(WriteSweepPlots(*cells, grid, f->plots));
      std::cerr << "pictures in " << f->plots << "\n";
    }
  });
});

}  // namespace
}  // namespace sed::cli
