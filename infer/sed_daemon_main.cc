// sed_daemon: serves an exported SED model to robots over TCP (proto/sed.proto).
#include <CLI/CLI.hpp>

#include <cstdio>
#include <string>

#include "infer/runtime_info.h"
#include "infer/version.h"

int main(int argc, char** argv) {
  CLI::App app{"sed_daemon: streams decisions about signs of engagement decrease to robots"};
  app.set_version_flag("--version", std::string("sed_daemon ") + sed::Version());
  std::string model_path;
  std::string listen = "127.0.0.1:7450";
  int threads = 1;
  bool info = false;
  app.add_option("--model", model_path, "Exported model (train_sed fit --out FILE.pt)");
  app.add_option("--listen", listen, "Address and port to listen on (loopback by default)")
      ->capture_default_str();
  app.add_option("--threads", threads, "Network and inference threads")->check(CLI::Range(1, 64));
  app.add_flag("--info", info, "Print the runtime (LibTorch, BLAS, threads) and exit");
  CLI11_PARSE(app, argc, argv);

  if (info) {
    std::printf("sed_daemon %s\n%s\n", sed::Version(),
                sed::DescribeRuntime(sed::DetectRuntime()).c_str());
    return 0;
  }
  sed::LogRuntime();
  std::fprintf(stderr, "sed_daemon: error: serving is not implemented yet (issue 5)\n");
  return 2;
}
