// train_sed cv: the paper's k-fold cross-validation by interaction for one model, tau and eta.
#include <filesystem>
#include <fstream>
#include <iostream>
#include <stdexcept>
#include <string>

#include "cli.h"
#include "cli_common.h"
#include "sedmon/atomic_file.h"
#include "sedmon/cli_main.h"
#include "sedmon/corpus_provenance.h"
#include "sedmon/cv.h"
#include "sedmon/plots.h"
#include "sedmon/run_info.h"

namespace sed::cli {
namespace {

struct CvFlags {
  CorpusFlags corpus;
  ModelFlags model;
  SeedFlags seeds;
  double tau = 5, eta = 2;
  std::string folds = "3";
  int draws = 10;
  int bootstrap = 1000;
  std::string json, predictions, plots, export_folds;
  std::string features = "all", streams;
  bool report_streams = false;
};

// Progress of a cross-validation on stderr: fold, epoch, loss, validation accuracy, ETA.
CvProgressFn MakeProgress(std::shared_ptr<Progress>* holder) {
  return [holder](const CvProgress& p) {
    if (std::string(p.stage) == "train") {
      const std::string seed = p.seeds > 1 ? "seed " + std::to_string(p.seed_index + 1) + "/" +
                                                 std::to_string(p.seeds) + " "
                                           : "";
      holder->reset(new Progress(
          seed + "fold " + std::to_string(p.fold + 1) + "/" + std::to_string(p.folds) + " epochs",
          p.max_epochs));
    } else if (std::string(p.stage) == "epoch" && *holder) {
      char detail[96];
      std::snprintf(detail, sizeof detail, "loss %.4f  val acc %.4f", p.train_loss, p.val_accuracy);
      (*holder)->Update(p.epoch, detail);
    } else if (std::string(p.stage) == "evaluate" && *holder) {
      (*holder)->Done("(early stopping may end before the maximum)");
    }
  };
}

const bool kRegistered = RegisterCommands(/*order=*/40, [](CLI::App& app) {
  auto f = std::make_shared<CvFlags>();
  auto* cmd =
      app.add_subcommand("cv", "k-fold cross-validation by interaction (the paper's protocol)");
  AddCorpusFlags(cmd, &f->corpus);
  AddModelFlags(cmd, &f->model);
  AddSeedFlags(cmd, &f->seeds);
  cmd->add_option("--tau", f->tau, "Observation window, seconds (multiple of 0.5)")
      ->capture_default_str();
  cmd->add_option("--eta", f->eta, "Buffer, seconds (multiple of 0.5, <= tau)")
      ->capture_default_str();
  cmd->add_option("--folds", f->folds,
                  "Folds: a number (k-fold by interaction), or loo (leave one interaction out)")
      ->capture_default_str();
  cmd->add_option("--draws", f->draws, "Balanced test sets drawn per fold")->capture_default_str();
  cmd->add_option("--bootstrap", f->bootstrap,
                  "Resamples of the test interactions for the 95 % intervals (0: none)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--json", f->json, "Write the report as JSON to this file ('-': stdout)");
  cmd->add_option("--predictions", f->predictions, "Write every test window's p(SED) as CSV");
  cmd->add_option("--plots", f->plots, "Folder for PNG pictures (ROC, reliability diagram)");
  cmd->add_option(
      "--export-folds", f->export_folds,
      "Also write each fold's model as DIR/fold<k>.pt (with --seeds > 1: "
      "DIR/seed<s>/fold<k>.pt): the very module its test windows were scored with (train_sed "
      "predict / sed_daemon take it)");
  cmd->add_option("--features", f->features,
                  "Block features the models see: all (means and variances, the default) or means "
                  "(the 48 means only: fewer inputs for a small study)")
      ->capture_default_str();
  cmd->add_option("--streams", f->streams,
                  "Only these streams' features, comma-separated (robot,openface,opensmile,dialog; "
                  "default all); the others are set missing");
  cmd->add_flag("--report-streams", f->report_streams,
                "Also run the cross-validation once per stream left out and print the table "
                "(one more run per stream)");
  cmd->callback([f] {
    auto protocol = ResolveModelFlags(&f->model);
    ExitOnUsageError(protocol.status());
    ApplyProtocolToCorpus(*protocol, &f->corpus);
    // Every flag is checked before the corpus is read: a usage error costs nothing (exit 2).
    auto spec = MakeWindowSpec(f->tau, f->eta);
    ExitOnUsageError(spec.status());
    CvOptions o;
    o.protocol = protocol->name;
    o.validation_fraction = protocol->validation_fraction;
    auto kind = models::ParseModelKind(f->model.kind);
    ExitOnUsageError(kind.status());
    o.kind = *kind;
    o.hp = f->model.hp;
    o.seed = f->model.seed;
    o.seeds = f->seeds.seeds;
    if (f->seeds.fold_seed_option->count() > 0) o.fold_seed = f->seeds.fold_seed;
    o.restarts = protocol->restarts;
    o.collapse_share = f->seeds.collapse_share;
    if (f->folds == "loo") {
      o.leave_one_out = true;
    } else {
      try {
        size_t used = 0;
        o.folds = std::stoi(f->folds, &used);
        if (used != f->folds.size()) throw std::invalid_argument(f->folds);
      } catch (const std::exception&) {
        ExitOnUsageError(
            Status::InvalidArgument("--folds: expected a number or 'loo', got '" + f->folds + "'"));
      }
      if (o.folds < 2) {
        ExitOnUsageError(Status::InvalidArgument(
            "--folds " + f->folds + ": expected at least 2 (k-fold trains on k-1 folds), or loo"));
      }
    }
    auto features = ParseFeatureSet(f->features, f->streams);
    ExitOnUsageError(features.status());
    o.features = *features;
    if (f->report_streams && !o.features.streams.empty() && o.features.streams.size() < 2)
      ExitOnUsageError(Status::InvalidArgument(
          "--report-streams leaves one stream out at a time: give at least 2 in --streams"));
    o.lr_c_auto = f->model.lr_c_auto;
    o.balanced_draws = f->draws;
    o.bootstrap_resamples = f->bootstrap;
    o.calibration = protocol->calibration;
    // Every output before the corpus is read: a typo costs a second, not the run (exit 1).
    ExitOnError(CheckOutputs({{"--json", f->json},
                              {"--predictions", f->predictions},
                              {"--plots", f->plots, /*folder=*/true},
                              {"--export-folds", f->export_folds, /*folder=*/true}}));
    const RunStart started = RunStart::Now();
    auto provenance = ReadCorpusProvenance(f->corpus.dir);
    ExitOnError(provenance.status());
    auto corpus = LoadCorpusWithProgress(f->corpus);
    ExitOnError(corpus.status());
    auto input = CorpusInputMapping(f->corpus.options);
    ExitOnError(input.status());
    o.input = *input;
    o.reading = f->corpus.options;
    if (!f->export_folds.empty()) {
      std::error_code ec;
      std::filesystem::create_directories(f->export_folds, ec);
      if (ec)
        ExitOnError(Status::IoError("--export-folds " + f->export_folds + ": " + ec.message()));
      o.export_folds_dir = f->export_folds;
    }
    o.spec = *spec;
    std::shared_ptr<Progress> progress;
    auto result = RunCrossValidation(*corpus, o, MakeProgress(&progress));
    progress.reset();
    ExitOnError(result.status());
    std::ostream& text = TextOut(f->json);
    PrintCvResult(*result, text);
    std::vector<StreamAblationRow> ablation;
    if (f->report_streams) {
      auto rows = RunStreamAblation(
          *corpus, o, *result,
          [](int k, int n, const std::string& name) {
            std::cerr << "stream ablation " << k << "/" << n << ": without " << name << "\n";
          },
          MakeProgress(&progress));
      progress.reset();
      ExitOnError(rows.status());
      ablation = std::move(*rows);
      PrintStreamAblation(ablation, text);
    }
    if (!f->json.empty()) {
      nlohmann::json j = CvResultToJson(*result, *corpus);
      j["corpus"] = *provenance;
      j["run"] = RunJson(started, o.hp.threads);
      if (f->report_streams) j["stream_ablation"] = StreamAblationJson(ablation);
      ExitOnError(WriteJsonReport(f->json, std::move(j)));
    }
    if (!f->predictions.empty()) {
      ExitOnError(WriteFileAtomically(
          f->predictions, [&](std::ostream& out) { WritePredictionsCsv(*result, *corpus, out); }));
    }
    if (!f->plots.empty()) {
      CaptionFacts facts{{*provenance}, {o.protocol}, o.seeds, o.seeds};
      ExitOnError(WriteCvPlots(*result, f->plots, PlotCaption(facts)));
      std::cerr << "pictures in " << f->plots << "\n";
    }
  });
});

}  // namespace
}  // namespace sed::cli
