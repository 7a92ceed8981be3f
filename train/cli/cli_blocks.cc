// train_sed blocks: every integrated block of a corpus as CSV, to check our pipeline against yours.
#include <fstream>
#include <iostream>

#include "cli.h"
#include "cli_common.h"
#include "sedmon/atomic_file.h"
#include "sedmon/cli_main.h"
#include "sedmon/corpus_report.h"

namespace sed::cli {
namespace {

struct BlocksFlags {
  CorpusFlags corpus;
  std::string out;
  std::vector<std::string> interactions;
};

const bool kRegistered = RegisterCommands(/*order=*/30, [](CLI::App& app) {
  auto flags = std::make_shared<BlocksFlags>();
  auto* cmd = app.add_subcommand(
      "blocks", "Write every 500 ms block (usable, labels of both annotators, 96 features) as CSV");
  AddCorpusFlags(cmd, &flags->corpus);
  cmd->add_option("--out", flags->out, "Output CSV ('-' for stdout)")->required();
  cmd->add_option("--interaction", flags->interactions, "Only these interactions (repeatable)");
  cmd->callback([flags] {
    flags->corpus.options.only = flags->interactions;
    ExitOnError(CheckOutputs({{"--out", flags->out}}));
    auto corpus = LoadCorpusWithProgress(flags->corpus);
    ExitOnError(corpus.status());
    if (flags->out == "-") {
      WriteBlocksCsv(*corpus, std::cout);
      return;
    }
    ExitOnError(
        WriteFileAtomically(flags->out, [&](std::ostream& out) { WriteBlocksCsv(*corpus, out); }));
    int64_t blocks = 0;
    for (const auto& d : *corpus) blocks += static_cast<int64_t>(d.blocks.size());
    std::cerr << "wrote " << blocks << " blocks of " << corpus->size() << " interactions to "
              << flags->out << "\n";
  });
});

}  // namespace
}  // namespace sed::cli
