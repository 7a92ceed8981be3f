// bench_train: time per training epoch of the paper's LSTM in sedmon (LibTorch C++) against Python
// PyTorch on the same data, batch size and threads (tools/bench_train.h; also sed_bench --parts d).
//   bench_train [--windows 100000] [--blocks 11] [--batch 32] [--threads 2] [--epochs 2] [--json F]
#include <CLI/CLI.hpp>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>

#include "tools/bench_train.h"

int main(int argc, char** argv) {
  CLI::App app{
      "bench_train: LSTM epoch time, sedmon (C++) vs Python PyTorch, same data and threads"};
  sed::bench::TrainingBenchOptions o;
  o.python_script = std::string(SED_SOURCE_ROOT) + "/tools/bench_train.py";
  std::string json;
  app.add_option("--windows", o.windows, "Training windows")->capture_default_str();
  app.add_option("--blocks", o.blocks, "Blocks per window (tau = 5 s: 11)")->capture_default_str();
  app.add_option("--batch", o.batch, "Mini-batch size")->capture_default_str();
  app.add_option("--threads", o.threads, "Threads for both")->capture_default_str();
  app.add_option("--epochs", o.epochs, "Epochs timed (the first included)")->capture_default_str();
  app.add_option("--python-script", o.python_script, "The Python baseline")->capture_default_str();
  app.add_option("--json", json, "Write the figures as JSON");
  CLI11_PARSE(app, argc, argv);
  if (std::getenv("OMP_WAIT_POLICY") == nullptr) {
    std::fprintf(stderr,
                 "note: OMP_WAIT_POLICY is unset; both sides run with the OpenMP default\n");
  }
  auto r = sed::bench::RunTrainingBench(o);
  if (!r.ok()) {
    std::fprintf(stderr, "bench_train: error: %s\n", r.status().ToString().c_str());
    return 1;
  }
  std::printf("LSTM epoch, %lld windows of [%lld, 96], batch %d, %d thread(s), %d epoch(s)\n",
              static_cast<long long>(o.windows), static_cast<long long>(o.blocks), o.batch,
              o.threads, o.epochs);
  std::printf("%-28s %10s\n", "", "s/epoch");
  std::printf("%-28s %10.2f\n", "sedmon (LibTorch C++)", r->ours_mean_s);
  std::printf("%-28s %10.2f\n", "Python PyTorch 1.13", r->python_mean_s);
  std::printf("%-28s %10.2f   (goal >= 1: ours no slower)\n", "ratio python / ours", r->ratio);
  if (!json.empty()) {
    std::ofstream(json) << nlohmann::json{{"windows", o.windows}, {"blocks", o.blocks},
                                          {"batch", o.batch},     {"threads", o.threads},
                                          {"ours_s", r->ours_s},  {"python_s", r->python_s},
                                          {"ratio", r->ratio}}
                               .dump(2)
                        << "\n";
  }
  return 0;
}
