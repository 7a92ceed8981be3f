// train_sed corpus: the corpus commands. `corpus synth` writes a synthetic corpus shaped like
// UE-HRI (docs/synthetic.md).
#include <unistd.h>

#include <cstdio>
#include <memory>
#include <string>

#include "cli.h"
#include "cli_common.h"
#include "sedmon/cli_main.h"
#include "sedmon/synth.h"

namespace sed::cli {
namespace {

const bool kRegistered = RegisterCommands(/*order=*/10, [](CLI::App& app) {
  auto* corpus = app.add_subcommand("corpus", "Synthesize or check a corpus");
  corpus->require_subcommand(1);

  auto* synth = corpus->add_subcommand(
      "synth",
      "Write a synthetic corpus shaped like UE-HRI (openface.csv, opensmile.csv, "
      "robot.csv, annotator1.eaf, annotator2.eaf and dialog.csv per interaction)");
  auto opts = std::make_shared<SynthOptions>();
  auto out = std::make_shared<std::string>();
  synth->add_option("--out", *out, "Output folder (created)")->required();
  synth->add_option("--interactions", opts->interactions, "Number of interactions")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  synth->add_option("--seed", opts->seed, "Seed: same seed, same bytes")->capture_default_str();
  synth->add_option("--threads", opts->threads, "Worker threads (0 = all cores)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  synth
      ->add_option("--duration-scale", opts->duration_scale,
                   "Scale of the interactions' length (< 1 for quick tests)")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  synth
      ->add_option("--cue-strength", opts->cue_strength,
                   "Scale of every cue in the sensor streams (0.2: weak cues; labels unchanged)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  internal::ParsedOption(synth, "--dialog", &opts->dialog, ParseDialogFeatures,
                         "Definition of the DIALOG values in dialog.csv: turn-elapsed (the "
                         "default, what train_sed fit trains on unless --dialog) or "
                         "utterance-duration");
  synth->callback([opts, out] {
    ExitOnError(CheckOutputs({{"--out", *out, /*folder=*/true}}));
    SynthCorpusSummary sum;
    const Status status = WriteSynthCorpus(
        *opts, *out,
        [tty = isatty(2) != 0](int done, int total) {
          // On a terminal a line redrawn in place; otherwise a line every 10%.
          if (tty) {
            std::fprintf(stderr, "\rcorpus synth: %d/%d interactions", done, total);
            if (done == total) std::fputc('\n', stderr);
          } else if (done == total || done * 10 / total != (done - 1) * 10 / total) {
            std::fprintf(stderr, "corpus synth: %d/%d interactions\n", done, total);
          }
        },
        &sum);
    ExitOnError(status);
    std::printf(
        "Wrote %d interactions (%d single-user, %d multi-party of which %d end single-user) to %s: "
        "%.2f hours of interaction, %d SED segments (%.1f per interaction), %.2f GB in %.1f s.\n",
        sum.interactions, sum.single_user, sum.multi_party, sum.multi_ending_single, out->c_str(),
        sum.hours, sum.sed_segments, static_cast<double>(sum.sed_segments) / sum.interactions,
        static_cast<double>(sum.bytes) / 1e9, sum.seconds);
    if (sum.without_turns > 0) {
      std::fprintf(stderr,
                   "corpus synth: %d interaction(s) hold no TurnTalk turn: their dialog.csv is a "
                   "header only (predict has no DIALOG sample there either)\n",
                   sum.without_turns);
    }
  });
});

}  // namespace
}  // namespace sed::cli
