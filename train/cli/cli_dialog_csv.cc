// train_sed dialog-csv: an interaction's ELAN turns as the dialog.csv a robot's dialog manager
// writes and `sed_stream --dialog` follows (docs/corpus.md, "dialog.csv"). The derivation is
// sed_corpus's (sedmon/dialog_csv.h), the one predict and corpus synth use.
#include <cstdio>
#include <iostream>
#include <memory>
#include <string>

#include "cli.h"
#include "cli_common.h"
#include "sedmon/atomic_file.h"
#include "sedmon/cli_main.h"
#include "sedmon/dialog_csv.h"

namespace sed::cli {
namespace {

struct DialogCsvFlags {
  DialogCsvSource source;
  std::string out;
};

const bool kRegistered = RegisterCommands(/*order=*/35, [](CLI::App& app) {
  auto f = std::make_shared<DialogCsvFlags>();
  auto* cmd = app.add_subcommand(
      "dialog-csv",
      "Write an interaction's dialog.csv (the DIALOG stream sed_stream --dialog follows) from its "
      "ELAN TurnTalk tier");
  cmd->add_option("--interaction", f->source.interaction_dir,
                  "Interaction folder: its annotator1.eaf (annotator2.eaf when the first has no "
                  "TurnTalk) over the span of its stream files, exactly as train_sed predict "
                  "derives DIALOG");
  cmd->add_option("--eaf", f->source.eaf,
                  "This ELAN file's TurnTalk (and Transcription) tiers instead; over its "
                  "Interaction tier unless --interaction gives the stream files' span");
  internal::ParsedOption(cmd, "--dialog", &f->source.dialog, ParseDialogFeatures,
                         "DIALOG values: turn-elapsed (the default) or utterance-duration: the "
                         "definition of the model the file is for (its Welcome.dialog_features)");
  cmd->add_option("--out", f->out, "dialog.csv to write (atomically; '-' = stdout)")->required();
  cmd->callback([f] {
    if (f->source.interaction_dir.empty() && f->source.eaf.empty()) {
      ExitOnUsageError(Status::InvalidArgument("give --interaction DIR, --eaf FILE or both"));
    }
    ExitOnError(CheckOutputs({{"--out", f->out}}));
    auto rows = DeriveDialogCsv(f->source);
    ExitOnError(rows.status());
    for (const std::string& note : rows->notes) std::cerr << "dialog-csv: note: " << note << "\n";
    const std::string text = DialogCsvText(rows->samples);
    if (f->out == "-") {
      std::cout << text;
    } else {
      ExitOnError(WriteFileAtomically(f->out, text));
    }
    std::cerr << "dialog-csv: " << rows->samples.size() << " rows ("
              << DialogFeaturesName(f->source.dialog) << ") from " << rows->eaf << " to " << f->out
              << "\n";
  });
});

}  // namespace
}  // namespace sed::cli
