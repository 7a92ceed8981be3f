// train_sed corpus check: validate every file of a corpus and print its statistics.
#include <iostream>

#include "cli.h"
#include "cli_common.h"
#include "sedmon/cli_main.h"
#include "sedmon/corpus_report.h"

namespace sed::cli {
namespace {

struct CheckFlags {
  CorpusFlags corpus;
  std::string json;
};

// Order 21: after `corpus synth` (cli_corpus.cc, order 20) so both share the `corpus` group.
const bool kRegistered = RegisterCommands(/*order=*/21, [](CLI::App& app) {
  auto flags = std::make_shared<CheckFlags>();
  CLI::App* group = SubcommandGroup(app, "corpus", "Synthesise or check a corpus");
  auto* cmd = group->add_subcommand(
      "check", "Validate every file of a corpus and print its statistics (kappa, SED share, ...)");
  AddCorpusFlags(cmd, &flags->corpus);
  cmd->add_flag("--strict-ranges", flags->corpus.options.strict_ranges,
                "A value outside its tool's documented range (e.g. OpenFace's AU*_r 0-5) is an "
                "error naming its row, not a note (docs/corpus.md, \"Checks\")");
  cmd->add_option("--json", flags->json,
                  "Also write the statistics as JSON to this file ('-': stdout)");
  cmd->callback([flags] {
    ExitOnError(CheckOutputs({{"--json", flags->json}}));
    // Every interaction is checked, and every error reported, before failing.
    auto ids = ListInteractions(flags->corpus.dir);
    ExitOnError(ids.status());
    std::vector<Status> errors;
    std::vector<InteractionData> corpus;
    {
      Progress progress("check " + flags->corpus.dir, static_cast<int64_t>(ids->size()));
      auto loaded = LoadCorpus(
          flags->corpus.dir, flags->corpus.options, [&](int done, int) { progress.Update(done); },
          &errors);
      ExitOnError(loaded.status());
      corpus = std::move(*loaded);
    }
    const CorpusStats stats = ComputeCorpusStats(corpus);
    PrintCorpusStats(stats, TextOut(flags->json));
    if (!flags->json.empty()) {
      nlohmann::json j = CorpusStatsToJson(stats);
      j["errors"] = nlohmann::json::array();
      for (const Status& e : errors) j["errors"].push_back(e.ToString());
      ExitOnError(WriteJsonReport(flags->json, std::move(j)));
    }
    if (!errors.empty()) {
      std::cerr << errors.size() << " of " << ids->size() << " interactions have errors:\n";
      for (const Status& e : errors) std::cerr << "  " << e.ToString() << "\n";
      throw CLI::RuntimeError(1);
    }
  });
});

}  // namespace
}  // namespace sed::cli
