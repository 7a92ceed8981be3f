#include "tools/bench_train.h"

#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>

#include "models/model.h"

namespace sed::bench {
namespace {

Status Save(const torch::Tensor& t, const std::string& path) {
  const std::vector<char> bytes = torch::pickle_save(t);
  std::ofstream f(path, std::ios::binary);
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!f) return Status::IoError("cannot write " + path);
  return Status::Ok();
}

double Mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? 0.0 : s / static_cast<double>(v.size());
}

}  // namespace

StatusOr<TrainingBenchResult> RunTrainingBench(const TrainingBenchOptions& o) {
  models::TuneAllocatorForTraining();
  torch::manual_seed(7);
  const int64_t val = std::max<int64_t>(1000, o.windows / 10);
  // Windows with a weak temporal signal and ~10% SED, like the corpus after normalisation.
  auto x = torch::randn({o.windows, o.blocks, 96});
  auto y = (torch::rand({o.windows}) < 0.1).to(torch::kInt64);
  auto xv = torch::randn({val, o.blocks, 96});
  auto yv = (torch::rand({val}) < 0.1).to(torch::kInt64);
  const std::string data = "/tmp/sedmon_bench_train_" + std::to_string(::getpid());
  struct Cleanup {
    std::string data;
    ~Cleanup() {
      for (const char* ext : {".x.pt", ".y.pt", ".xv.pt", ".yv.pt"})
        std::remove((data + ext).c_str());
    }
  } cleanup{data};
  SED_RETURN_IF_ERROR(Save(x, data + ".x.pt"));
  SED_RETURN_IF_ERROR(Save(y, data + ".y.pt"));
  SED_RETURN_IF_ERROR(Save(xv, data + ".xv.pt"));
  SED_RETURN_IF_ERROR(Save(yv, data + ".yv.pt"));

  models::HyperParams hp;
  hp.batch_size = o.batch;
  hp.threads = o.threads;
  hp.max_epochs = o.epochs;
  hp.patience = o.epochs + 1;
  SED_ASSIGN_OR_RETURN(auto model, models::Train(models::ModelKind::kLstm, hp, {x, y}, {xv, yv}));
  TrainingBenchResult r;
  for (const auto& e : model.history()["epochs"]) r.ours_s.push_back(e["seconds"].get<double>());

  const std::string cmd = o.python + " " + o.python_script + " --data " + data + " --batch " +
                          std::to_string(o.batch) + " --threads " + std::to_string(o.threads) +
                          " --epochs " + std::to_string(o.epochs);
  std::unique_ptr<FILE, int (*)(FILE*)> pipe(::popen(cmd.c_str(), "r"), ::pclose);
  if (!pipe) return Status::IoError("cannot run " + cmd);
  std::string out;
  char buf[4096];
  while (std::fgets(buf, sizeof buf, pipe.get())) out += buf;
  pipe.reset();
  nlohmann::json py = nlohmann::json::parse(out, nullptr, false);
  if (py.is_discarded() || !py.contains("epoch_seconds")) {
    return Status::Internal("the Python baseline (" + cmd + ") failed: " + out);
  }
  r.python_s = py["epoch_seconds"].get<std::vector<double>>();
  r.ours_mean_s = Mean(r.ours_s);
  r.python_mean_s = Mean(r.python_s);
  r.ratio = r.ours_mean_s > 0 ? r.python_mean_s / r.ours_mean_s : 0.0;
  return r;
}

}  // namespace sed::bench
