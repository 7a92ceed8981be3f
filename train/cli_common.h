#pragma once
// Flags shared by the train_sed subcommands that read a corpus. Only cli_*.cc include this.

#include <CLI/CLI.hpp>
#include <memory>
#include <string>

#include "train/corpus.h"
#include "train/progress.h"

namespace sed::cli {

struct CorpusFlags {
  std::string dir;
  CorpusOptions options;
};

inline void AddCorpusFlags(CLI::App* cmd, CorpusFlags* f) {
  cmd->add_option("--corpus", f->dir, "Corpus folder (docs/corpus.md)")->required();
  cmd->add_option("--opensmile-mapping", f->options.opensmile_mapping,
                  "openSMILE column mapping: preset 'default' or 'compare', or a JSON file")
      ->capture_default_str();
  cmd->add_flag("--merge-gaps", f->options.labels.merge_short_gaps,
                "Merge engaged gaps shorter than 1 s between SED segments into SED");
  cmd->add_flag("--single-annotator", f->options.labels_from_single_annotator,
                "Take the labels of one annotator where the other file is absent");
  cmd->add_option("--threads", f->options.threads, "Threads for loading (0 = all cores)")
      ->capture_default_str();
}

// Loads the corpus with a progress line on stderr.
inline StatusOr<std::vector<InteractionData>> LoadCorpusWithProgress(const CorpusFlags& f) {
  auto ids = ListInteractions(f.dir);
  if (!ids.ok()) return ids.status();
  const int64_t total = f.options.only.empty() ? static_cast<int64_t>(ids->size())
                                               : static_cast<int64_t>(f.options.only.size());
  Progress progress("load " + f.dir, total);
  auto corpus = LoadCorpus(f.dir, f.options, [&](int done, int) { progress.Update(done); });
  progress.Done();
  return corpus;
}

}  // namespace sed::cli

#include "models/hyper_params.h"

namespace sed::cli {

// The model and every hyper-parameter as flags (defaults: the paper's).
struct ModelFlags {
  std::string kind = "lstm";
  models::HyperParams hp;
  uint64_t seed = 1;
};

inline void AddModelFlags(CLI::App* cmd, ModelFlags* m, bool with_kind = true) {
  if (with_kind) {
    cmd->add_option("--model", m->kind, "Model: lr, dnn, gru, lstm")
        ->check(CLI::IsMember({"lr", "dnn", "gru", "lstm"}))
        ->capture_default_str();
  }
  auto& hp = m->hp;
  cmd->add_option("--seed", m->seed, "Seed of folds, splits, draws and training")
      ->capture_default_str();
  cmd->add_option("--hidden1", hp.hidden1, "Units of layer 1")
      ->capture_default_str()
      ->group("Model");
  cmd->add_option("--hidden2", hp.hidden2, "Units of layer 2")
      ->capture_default_str()
      ->group("Model");
  cmd->add_option("--activation", hp.activation, "relu (the paper) or tanh")
      ->check(CLI::IsMember({"relu", "tanh"}))
      ->capture_default_str()
      ->group("Model");
  cmd->add_option("--dropout", hp.dropout, "Dropout between the layers")
      ->capture_default_str()
      ->group("Model");
  cmd->add_option("--learning-rate", hp.learning_rate, "RMSprop learning rate")
      ->capture_default_str()
      ->group("Model");
  cmd->add_option("--rmsprop-alpha", hp.rmsprop_alpha, "RMSprop decay (Keras rho)")
      ->capture_default_str()
      ->group("Model");
  cmd->add_option("--batch-size", hp.batch_size, "Mini-batch size")
      ->capture_default_str()
      ->group("Model");
  cmd->add_option("--max-epochs", hp.max_epochs, "Maximum epochs")
      ->capture_default_str()
      ->group("Model");
  cmd->add_option("--patience", hp.patience, "Early stopping: epochs without improvement")
      ->capture_default_str()
      ->group("Model");
  cmd->add_option("--early-stop-metric", hp.early_stop_metric,
                  "accuracy (the paper), balanced_accuracy or loss")
      ->check(CLI::IsMember({"accuracy", "balanced_accuracy", "loss"}))
      ->capture_default_str()
      ->group("Model");
  cmd->add_option("--lr-c", hp.lr_c, "Logistic regression: inverse L2 strength C")
      ->capture_default_str()
      ->group("Model");
  cmd->add_option("--lbfgs-max-iter", hp.lbfgs_max_iter, "Logistic regression: L-BFGS iterations")
      ->capture_default_str()
      ->group("Model");
  cmd->add_flag("!--no-class-weights", hp.class_weights, "Do not weight classes by their frequency")
      ->group("Model");
  cmd->add_option("--train-threads", hp.threads, "LibTorch threads for training")
      ->capture_default_str()
      ->group("Model");
}

}  // namespace sed::cli
