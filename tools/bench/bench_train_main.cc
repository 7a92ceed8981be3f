// bench_train: time per training epoch of the paper's LSTM in sedmon (LibTorch C++) against Python
// PyTorch on the same data, batch size and threads (tools/bench/bench_train.h; also sed_bench
// --parts d); with --mode fused, GRU and LSTM epoch time with rnn_impl libtorch against fused, in
// one process.
//   bench_train [--mode python|fused] [--windows 100000] [--blocks 11] [--batch 32] [--threads 2]
//               [--epochs 2] [--rounds 2] [--cell paper|sedmon] [--json F]
#include <CLI/CLI.hpp>
#include <cstdio>
#include <cstdlib>
#include <nlohmann/json.hpp>
#include <string>

#include "bench_train.h"
#include "sedmon/cli_main.h"

namespace {

// The tables' stream: stdout, or stderr when `--json -` takes stdout for the JSON alone.
FILE* Text(const std::string& json) { return json == "-" ? stderr : stdout; }

// Writes the report of --json (when given); false, with the message on stderr, when it fails.
bool WriteReport(const std::string& json, const nlohmann::json& report) {
  if (json.empty()) return true;
  const sed::Status s = sed::cli::WriteJsonReport(json, report);
  if (!s.ok()) std::fprintf(stderr, "bench_train: error: %s\n", s.ToString().c_str());
  return s.ok();
}

int RunFused(const sed::bench::TrainingBenchOptions& o, int rounds, const std::string& cell,
             const std::string& json) {
  auto r = sed::bench::RunFusedTrainingBench(o, rounds, cell == "paper");
  if (!r.ok()) {
    std::fprintf(stderr, "bench_train: error: %s\n", r.status().ToString().c_str());
    return 1;
  }
  std::fprintf(Text(json),
               "%s cells, %lld windows of [%lld, 96], batch %d, %d thread(s), %d epoch(s) x %d\n",
               cell.c_str(), static_cast<long long>(o.windows), static_cast<long long>(o.blocks),
               o.batch, o.threads, o.epochs, rounds);
  std::fprintf(Text(json), "%-16s %10s %12s %12s\n", "", "s/epoch", "CPU s/epoch", "train loss");
  nlohmann::json rows = nlohmann::json::array();
  for (const auto& row : r->rows) {
    std::fprintf(Text(json), "%-16s %10.2f %12.2f %12.6f\n", (row.kind + " " + row.impl).c_str(),
                 row.mean_s, row.cpu_mean_s, row.last_train_loss);
    rows.push_back({{"kind", row.kind},
                    {"impl", row.impl},
                    {"epoch_s", row.epoch_s},
                    {"mean_s", row.mean_s},
                    {"cpu_mean_s", row.cpu_mean_s},
                    {"last_train_loss", row.last_train_loss}});
  }
  std::fprintf(Text(json),
               "ratio libtorch / fused: lstm %.2f, gru %.2f (CPU time: lstm %.2f, gru %.2f)\n",
               r->lstm_ratio, r->gru_ratio, r->lstm_cpu_ratio, r->gru_cpu_ratio);
  std::fprintf(Text(json), "load average: %s at start, %s at end\n", r->load_start.c_str(),
               r->load_end.c_str());
  const bool written = WriteReport(json, nlohmann::json{{"mode", "fused"},
                                                        {"cell", cell},
                                                        {"windows", o.windows},
                                                        {"blocks", o.blocks},
                                                        {"batch", o.batch},
                                                        {"threads", o.threads},
                                                        {"epochs", o.epochs},
                                                        {"rounds", rounds},
                                                        {"rows", rows},
                                                        {"lstm_ratio", r->lstm_ratio},
                                                        {"gru_ratio", r->gru_ratio},
                                                        {"lstm_cpu_ratio", r->lstm_cpu_ratio},
                                                        {"gru_cpu_ratio", r->gru_cpu_ratio},
                                                        {"loadavg_start", r->load_start},
                                                        {"loadavg_end", r->load_end}});
  return written ? sed::cli::kExitOk : sed::cli::kExitRuntimeError;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "bench_train: LSTM epoch time, sedmon (C++) vs Python PyTorch, same data and threads"};
  sed::bench::TrainingBenchOptions o;
  o.python_script = std::string(SED_SOURCE_ROOT) + "/tools/bench_train.py";
  std::string json, mode = "python", cell = "paper";
  int rounds = 2;
  app.add_option("--mode", mode,
                 "python: ours vs Python PyTorch; fused: rnn_impl libtorch vs fused")
      ->check(CLI::IsMember({"python", "fused"}))
      ->capture_default_str();
  app.add_option("--rounds", rounds, "--mode fused: alternations of libtorch and fused per model")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--cell", cell, "--mode fused: the paper preset's cells or sedmon's")
      ->check(CLI::IsMember({"paper", "sedmon"}))
      ->capture_default_str();
  app.add_option("--windows", o.windows, "Training windows")->capture_default_str();
  app.add_option("--blocks", o.blocks, "Blocks per window (tau = 5 s: 11)")->capture_default_str();
  app.add_option("--batch", o.batch, "Mini-batch size")->capture_default_str();
  app.add_option("--threads", o.threads, "Threads for both")->capture_default_str();
  app.add_option("--epochs", o.epochs, "Epochs timed (the first included)")->capture_default_str();
  app.add_option("--python-script", o.python_script, "The Python baseline")->capture_default_str();
  app.add_option("--json", json, "Write the figures as JSON to this file ('-': stdout)");
  sed::cli::AddVersionFlag(app, "bench_train");
  SED_PARSE_FLAGS(app, argc, argv);
  // The report's path before any work (sedmon/cli_main.h CheckOutputs).
  if (sed::Status s = sed::cli::CheckOutputs({{"--json", json}}); !s.ok()) {
    std::fprintf(stderr, "bench_train: error: %s\n", s.ToString().c_str());
    return sed::cli::kExitRuntimeError;
  }
  if (std::getenv("OMP_WAIT_POLICY") == nullptr) {
    std::fprintf(stderr,
                 "note: OMP_WAIT_POLICY is unset; both sides run with the OpenMP default\n");
  }
  if (mode == "fused") return RunFused(o, rounds, cell, json);
  auto r = sed::bench::RunTrainingBench(o);
  if (!r.ok()) {
    std::fprintf(stderr, "bench_train: error: %s\n", r.status().ToString().c_str());
    return 1;
  }
  std::fprintf(Text(json),
               "LSTM epoch, %lld windows of [%lld, 96], batch %d, %d thread(s), %d epoch(s)\n",
               static_cast<long long>(o.windows), static_cast<long long>(o.blocks), o.batch,
               o.threads, o.epochs);
  std::fprintf(Text(json), "%-28s %10s\n", "", "s/epoch");
  std::fprintf(Text(json), "%-28s %10.2f\n", "sedmon (LibTorch C++)", r->ours_mean_s);
  std::fprintf(Text(json), "%-28s %10.2f\n", "Python PyTorch 1.13", r->python_mean_s);
  std::fprintf(Text(json), "%-28s %10.2f   (goal >= 1: ours no slower)\n", "ratio python / ours",
               r->ratio);
  const bool written = WriteReport(json, nlohmann::json{{"windows", o.windows},
                                                        {"blocks", o.blocks},
                                                        {"batch", o.batch},
                                                        {"threads", o.threads},
                                                        {"ours_s", r->ours_s},
                                                        {"python_s", r->python_s},
                                                        {"ratio", r->ratio}});
  return written ? sed::cli::kExitOk : sed::cli::kExitRuntimeError;
}
