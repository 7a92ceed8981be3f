// bench_train: time per training epoch of the paper's LSTM (ReLU, 32 then 2 units) in sedmon
// (LibTorch C++, models/) against the same model in Python PyTorch (tools/bench_train.py), on the
// same data, batch size and threads, measured in one run (issue 4's benchmark).
//   bench_train [--windows 100000] [--blocks 11] [--batch 32] [--threads 2] [--epochs 2] [--json F]
#include <CLI/CLI.hpp>
#include <cstdio>
#include <cstdlib>
#include <unistd.h>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "models/model.h"

namespace {

void Save(const torch::Tensor& t, const std::string& path) {
  const std::vector<char> bytes = torch::pickle_save(t);
  std::ofstream(path, std::ios::binary).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"bench_train: LSTM epoch time, sedmon (C++) vs Python PyTorch, same data and threads"};
  int64_t windows = 100000, blocks = 11;
  int batch = 32, threads = 2, epochs = 2;
  std::string json, python_script = std::string(SED_SOURCE_ROOT) + "/tools/bench_train.py";
  app.add_option("--windows", windows, "Training windows")->capture_default_str();
  app.add_option("--blocks", blocks, "Blocks per window (tau = 5 s: 11)")->capture_default_str();
  app.add_option("--batch", batch, "Mini-batch size")->capture_default_str();
  app.add_option("--threads", threads, "Threads for both")->capture_default_str();
  app.add_option("--epochs", epochs, "Epochs timed (the first included)")->capture_default_str();
  app.add_option("--python-script", python_script, "The Python baseline")->capture_default_str();
  app.add_option("--json", json, "Write the figures as JSON");
  CLI11_PARSE(app, argc, argv);
  if (std::getenv("OMP_WAIT_POLICY") == nullptr) {
    std::fprintf(stderr, "note: OMP_WAIT_POLICY is unset; both sides run with the OpenMP default\n");
  }
  sed::models::TuneAllocatorForTraining();

  torch::manual_seed(7);
  const int64_t val = std::max<int64_t>(1000, windows / 10);
  // Windows with a weak temporal signal and ~10% SED, like the corpus after normalisation.
  auto x = torch::randn({windows, blocks, 96});
  auto y = (torch::rand({windows}) < 0.1).to(torch::kInt64);
  auto xv = torch::randn({val, blocks, 96});
  auto yv = (torch::rand({val}) < 0.1).to(torch::kInt64);
  const std::string data = "/tmp/sedmon_bench_train_" + std::to_string(::getpid());
  Save(x, data + ".x.pt");
  Save(y, data + ".y.pt");
  Save(xv, data + ".xv.pt");
  Save(yv, data + ".yv.pt");

  sed::models::HyperParams hp;
  hp.batch_size = batch;
  hp.threads = threads;
  hp.max_epochs = epochs;
  hp.patience = epochs + 1;
  auto model = sed::models::Train(sed::models::ModelKind::kLstm, hp, {x, y}, {xv, yv});
  if (!model.ok()) {
    std::fprintf(stderr, "bench_train: %s\n", model.status().ToString().c_str());
    return 1;
  }
  std::vector<double> ours;
  for (const auto& e : model->history()["epochs"]) ours.push_back(e["seconds"].get<double>());

  const std::string cmd = "/usr/bin/python3 " + python_script + " --data " + data + " --batch " +
                          std::to_string(batch) + " --threads " + std::to_string(threads) +
                          " --epochs " + std::to_string(epochs);
  std::unique_ptr<FILE, int (*)(FILE*)> pipe(::popen(cmd.c_str(), "r"), ::pclose);
  std::string out;
  char buf[4096];
  while (pipe && std::fgets(buf, sizeof buf, pipe.get())) out += buf;
  pipe.reset();
  for (const char* ext : {".x.pt", ".y.pt", ".xv.pt", ".yv.pt"}) std::remove((data + ext).c_str());
  nlohmann::json py = nlohmann::json::parse(out, nullptr, false);
  if (py.is_discarded() || !py.contains("epoch_seconds")) {
    std::fprintf(stderr, "bench_train: the Python baseline failed: %s\n", out.c_str());
    return 1;
  }
  std::vector<double> theirs = py["epoch_seconds"].get<std::vector<double>>();
  auto mean = [](const std::vector<double>& v) {
    double s = 0;
    for (double x : v) s += x;
    return v.empty() ? 0.0 : s / v.size();
  };
  const double a = mean(ours), b = mean(theirs);
  std::printf("LSTM epoch, %lld windows of [%lld, 96], batch %d, %d thread(s), %d epoch(s)\n",
              static_cast<long long>(windows), static_cast<long long>(blocks), batch, threads, epochs);
  std::printf("%-28s %10s\n", "", "s/epoch");
  std::printf("%-28s %10.2f\n", "sedmon (LibTorch C++)", a);
  std::printf("%-28s %10.2f\n", "Python PyTorch 1.13", b);
  std::printf("%-28s %10.2f   (goal >= 1: ours no slower)\n", "ratio python / ours", b / a);
  if (!json.empty()) {
    std::ofstream(json) << nlohmann::json{{"windows", windows}, {"blocks", blocks}, {"batch", batch},
                                          {"threads", threads}, {"ours_s", ours}, {"python_s", theirs},
                                          {"ratio", b / a}}.dump(2) << "\n";
  }
  return 0;
}
