#pragma once
// The train_sed command line is assembled from independent files (train/cli_*.cc), each of which
// registers its subcommands here at static-initialisation time and parses only flags: the work is
// done by the sed_eval library. Only the train_sed executable compiles these files.

#include <CLI/CLI.hpp>
#include <functional>
#include <string>
#include <vector>

#include "sedmon/status.h"

namespace sed::cli {

using CommandAdder = std::function<void(CLI::App& app)>;

// Registers a function that adds subcommands to the app; `order` sorts --help.
bool RegisterCommands(int order, CommandAdder adder);
// All adders in order.
std::vector<CommandAdder> RegisteredCommands();

// The subcommand `name` of app (e.g. "corpus", shared by several cli_*.cc files), created with
// `description` the first time.
CLI::App* SubcommandGroup(CLI::App& app, const std::string& name, const std::string& description);

// Prints "train_sed: error: <status>" to stderr and throws CLI::RuntimeError(1), which main()
// turns into exit code 1 (a runtime error: a file, a training). No-op when ok.
void ExitOnError(const Status& status);
// The same for a usage error (flag values that contradict each other or name nothing): exit code 2,
// as for the parse errors of CLI11 (infer/cli/include/sedmon/cli_main.h).
void ExitOnUsageError(const Status& status);

}  // namespace sed::cli
