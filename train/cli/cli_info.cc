// train_sed info: what this build runs on (LibTorch, BLAS, threads).
#include <cstdio>

#include "cli.h"
#include "sedmon/runtime_info.h"
#include "sedmon/version.h"

namespace sed::cli {
namespace {

const bool kRegistered = RegisterCommands(/*order=*/0, [](CLI::App& app) {
  auto* info = app.add_subcommand("info", "Print the sedmon version, LibTorch, BLAS and threads");
  info->callback([] {
    const RuntimeInfo rt = DetectRuntime();
    std::printf("sedmon %s\n%s\n", Version(), DescribeRuntime(rt).c_str());
    if (!rt.blas_config.empty()) std::printf("OpenBLAS config: %s\n", rt.blas_config.c_str());
    LogRuntime();  // the warning, if any, goes to stderr
  });
});

}  // namespace
}  // namespace sed::cli
