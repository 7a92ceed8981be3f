// train_sed: the workstation tool. Subcommands are registered by train/cli_*.cc.
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <map>

#include "cli.h"
#include "sedmon/cli_main.h"
#include "sedmon/model.h"
#include "sedmon/runtime_info.h"

namespace sed::cli {
namespace {
std::multimap<int, CommandAdder>& Registry() {
  static std::multimap<int, CommandAdder> registry;
  return registry;
}
}  // namespace

bool RegisterCommands(int order, CommandAdder adder) {
  Registry().emplace(order, std::move(adder));
  return true;
}

std::vector<CommandAdder> RegisteredCommands() {
  std::vector<CommandAdder> out;
  for (auto& [order, adder] : Registry()) out.push_back(adder);
  return out;
}

CLI::App* SubcommandGroup(CLI::App& app, const std::string& name, const std::string& description) {
  try {
    return app.get_subcommand(name);
  } catch (const CLI::OptionNotFound&) {
    CLI::App* group = app.add_subcommand(name, description);
    group->require_subcommand(1);
    return group;
  }
}

void ExitOnError(const Status& status) {
  if (status.ok()) return;
  std::fprintf(stderr, "train_sed: error: %s\n", status.ToString().c_str());
  throw CLI::RuntimeError(kExitRuntimeError);
}

void ExitOnUsageError(const Status& status) {
  if (status.ok()) return;
  std::fprintf(stderr, "train_sed: error: %s (see --help)\n", status.ToString().c_str());
  throw CLI::RuntimeError(kExitUsage);
}

}  // namespace sed::cli

namespace {

// OpenMP reads OMP_WAIT_POLICY in libgomp's constructor, before main(). Its default (active
// spinning) made training 4x slower on this shared 2-core machine (docs/models.md), so unless the
// user chose a policy, PASSIVE is set from the executable's preinit array: the dynamic loader runs
// it before any shared library's constructor. (A re-exec did this before, loading LibTorch twice.)
void SetPassiveOpenMpWait(int, char**, char**) {
  if (std::getenv("OMP_WAIT_POLICY") == nullptr) ::setenv("OMP_WAIT_POLICY", "PASSIVE", 1);
}
__attribute__((section(".preinit_array"),
               used)) void (*const kPreinitPassiveWait)(int, char**,
                                                        char**) = &SetPassiveOpenMpWait;

}  // namespace

int main(int argc, char** argv) {
  sed::models::TuneAllocatorForTraining();
  CLI::App app{
      "train_sed: train and evaluate detectors of signs of engagement decrease (SED) in "
      "human-robot interaction, and export them for sed_daemon."};
  sed::cli::AddVersionFlag(app, "train_sed");
  app.require_subcommand(1);
  for (auto& add : sed::cli::RegisteredCommands()) add(app);
  SED_PARSE_FLAGS(app, argc, argv);
  return 0;
}
