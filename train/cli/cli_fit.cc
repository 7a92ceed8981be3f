// train_sed fit: train on a whole corpus and export a self-contained TorchScript model.
// train_sed predict: run an exported model over a corpus through the same pipeline as the daemon.
#include <iostream>

#include "cli.h"
#include "cli_common.h"
#include "sedmon/atomic_file.h"
#include "sedmon/cli_main.h"
#include "sedmon/corpus_provenance.h"
#include "sedmon/fit.h"
#include "sedmon/plots.h"
#include "sedmon/run_info.h"

namespace sed::cli {
namespace {

struct FitFlags {
  CorpusFlags corpus;
  ModelFlags model;
  double tau = 5, eta = 2;
  std::string out;
};

struct PredictFlags {
  std::string model, corpus_dir, out, plot;
  std::vector<std::string> interactions;
  CorpusFlags corpus;
  bool skip_bad_rows = false;
};

// One line per file that had bad rows dropped, and the total, on stderr: a skipped row is never
// silent.
void ReportSkippedRows(const std::vector<InteractionData>& corpus) {
  int64_t total = 0;
  for (const InteractionData& d : corpus) {
    for (const StreamReport& r : d.streams) {
      if (r.stats.bad_rows == 0) continue;
      total += r.stats.bad_rows;
      std::cerr << "train_sed predict: " << r.file << ": " << r.stats.bad_rows
                << " bad row(s) skipped; first: " << r.stats.first_bad_row;
      if (r.stats.bad_rows > 1) std::cerr << "; last: " << r.stats.last_bad_row;
      std::cerr << "\n";
    }
  }
  std::cerr << "train_sed predict: --skip-bad-rows: " << total << " bad row(s) skipped in all\n";
}

const bool kRegistered = RegisterCommands(/*order=*/50, [](CLI::App& app) {
  auto f = std::make_shared<FitFlags>();
  auto* fit = app.add_subcommand("fit", "Train on the whole corpus and export a TorchScript model");
  AddCorpusFlags(fit, &f->corpus);
  AddModelFlags(fit, &f->model);
  fit->add_option("--tau", f->tau, "Observation window, seconds")->capture_default_str();
  fit->add_option("--eta", f->eta, "Buffer, seconds")->capture_default_str();
  fit->add_option("--out", f->out, "Model file to write (atomically), e.g. models/lstm.pt")
      ->required();
  fit->callback([f] {
    // Every flag, then the output, before the corpus is read: a typo costs a second.
    auto protocol = ResolveModelFlags(&f->model);
    ExitOnUsageError(protocol.status());
    ApplyProtocolToCorpus(*protocol, &f->corpus);
    auto spec = MakeWindowSpec(f->tau, f->eta);
    ExitOnUsageError(spec.status());
    ExitOnError(CheckOutputs({{"--out", f->out}}));
    const RunStart started = RunStart::Now();
    auto provenance = ReadCorpusProvenance(f->corpus.dir);
    ExitOnError(provenance.status());
    auto corpus = LoadCorpusWithProgress(f->corpus);
    ExitOnError(corpus.status());
    FitOptions o;
    o.protocol = protocol->name;
    o.validation_fraction = protocol->validation_fraction;
    auto kind = models::ParseModelKind(f->model.kind);
    ExitOnError(kind.status());
    o.kind = *kind;
    o.hp = f->model.hp;
    o.seed = f->model.seed;
    o.calibration = protocol->calibration;
    o.lr_c_auto = f->model.lr_c_auto;
    o.restarts = protocol->restarts;
    auto input = CorpusInputMapping(f->corpus.options);
    ExitOnError(input.status());
    o.input = *input;
    o.reading = f->corpus.options;
    o.spec = *spec;
    std::shared_ptr<Progress> progress;
    auto fitted = FitModel(*corpus, o, [&](const CvProgress& p) {
      if (std::string(p.stage) == "train")
        progress = std::make_shared<Progress>("fit epochs", p.max_epochs);
      else if (std::string(p.stage) == "epoch" && progress) {
        char d[96];
        std::snprintf(d, sizeof d, "loss %.4f  val acc %.4f", p.train_loss, p.val_accuracy);
        progress->Update(p.epoch, d);
      } else if (progress)
        progress->Done();
    });
    progress.reset();
    ExitOnError(fitted.status());
    ExitOnError(ExportFitted(*fitted, o, *corpus, f->corpus.dir, f->out, *provenance,
                             RunJson(started, o.hp.threads)));
    std::cout << "wrote " << f->out << ": " << f->model.kind << " tau=" << f->tau
              << " eta=" << f->eta << ", threshold " << fitted->model.decision_threshold() << "\n"
              << "validation (" << fitted->validation_ids.size() << " interactions, "
              << fitted->validation_windows << " windows): accuracy " << fitted->validation_accuracy
              << ", balanced accuracy " << fitted->validation_balanced_accuracy << ", AUC "
              << fitted->validation_auc << ", ECE " << fitted->validation_ece << "\n";
  });

  auto p = std::make_shared<PredictFlags>();
  auto* predict = app.add_subcommand(
      "predict",
      "Decisions of an exported model on a corpus, one row per full window (as the daemon)");
  predict->add_option("--model", p->model, "Model file written by train_sed fit")->required();
  predict->add_option("--corpus", p->corpus.dir, "Corpus folder")->required();
  predict->add_option("--interaction", p->interactions, "Only these interactions (repeatable)");
  predict
      ->add_option("--opensmile-mapping", p->corpus.options.opensmile_mapping,
                   "openSMILE column mapping (preset or JSON file)")
      ->capture_default_str();
  predict
      ->add_option("--out", p->out,
                   "CSV: interaction,t,t_label,annotated,p_sed (annotated: the annotators' label; "
                   "'-' = stdout)")
      ->required();
  predict->add_option("--plot", p->plot,
                      "PNG timeline of p(SED) against both annotators (first interaction)");
  predict->add_flag(
      "--skip-bad-rows", p->skip_bad_rows,
      "Drop and count a bad row of openface.csv, opensmile.csv or robot.csv (sed_stream's rule, "
      "sedmon/bad_rows.h: a wrong field count, a field that is not a number, a time going "
      "backwards) instead of refusing the file; the counts per file go to stderr");
  predict
      ->add_option("--face-id", p->corpus.options.face_id,
                   "The person read from a multi-face openface.csv: its rows with this face_id "
                   "(a file without face_id is face 0); reproduces sed_stream --per-face's "
                   "session of that face")
      ->check(CLI::Range(0, sed::kMaxFaceId))
      ->capture_default_str();
  predict->callback([p] {
    ExitOnError(CheckOutputs({{"--out", p->out}, {"--plot", p->plot}}));
    ModelInfo info;
    auto model = LoadModelForPredict(p->model, &info);
    ExitOnError(model.status());
    p->corpus.options.only = p->interactions;
    // The DIALOG values the model was trained on (train/corpus/dialog.h), as the daemon tells a
    // robot.
    p->corpus.options.dialog = info.dialog;
    // The blocks a robot's stream gives the daemon: from its first sample to its last.
    p->corpus.options.extent = CorpusOptions::Extent::kSamples;
    // sed_stream's rule for a row it cannot read (sedmon/bad_rows.h), to reproduce its run.
    if (p->skip_bad_rows) p->corpus.options.bad_rows = BadRowPolicy::kSkip;
    auto corpus = LoadCorpusWithProgress(p->corpus);
    ExitOnError(corpus.status());
    if (p->skip_bad_rows) ReportSkippedRows(*corpus);
    auto rows = PredictCorpus(**model, *corpus);
    ExitOnError(rows.status());
    if (p->out == "-") {
      WritePredictionRows(*rows, std::cout);
    } else {
      ExitOnError(
          WriteFileAtomically(p->out, [&](std::ostream& out) { WritePredictionRows(*rows, out); }));
      std::cerr << "wrote " << rows->size() << " decisions to " << p->out << "\n";
    }
    if (!p->plot.empty() && !corpus->empty()) {
      const InteractionData& d = corpus->front();
      std::vector<double> t, prob, block_t;
      for (const auto& r : *rows) {
        if (r.interaction != d.id) continue;
        t.push_back(r.t_label);  // the moment each decision is about
        prob.push_back(r.p_sed);
      }
      for (const Block& b : d.blocks) block_t.push_back(b.start());
      std::vector<int8_t> a1 =
          d.has_labels ? d.labels.a1 : std::vector<int8_t>(d.blocks.size(), -1);
      std::vector<int8_t> a2 =
          d.has_labels ? d.labels.a2 : std::vector<int8_t>(d.blocks.size(), -1);
      char title[160];
      std::snprintf(title, sizeof title,
                    "%s: p(SED) of %s (tau %g s, eta %g s), plotted at t - eta", d.id.c_str(),
                    info.kind.c_str(), info.spec.tau, info.spec.eta);
      ExitOnError(
          PlotTimeline(t, prob, info.threshold, block_t, a1, a2, title, p->plot, info.kind));
      std::cerr << "timeline in " << p->plot << "\n";
    }
  });
});

}  // namespace
}  // namespace sed::cli
