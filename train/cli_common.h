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
