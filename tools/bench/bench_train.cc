#include "bench_train.h"

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>

#include "sedmon/dataset.h"
#include "sedmon/model.h"

namespace sed::bench {
namespace {

Status Save(const torch::Tensor& t, const std::string& path) {
  const std::vector<char> bytes = torch::pickle_save(t);
  std::ofstream f(path, std::ios::binary);
  f.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!f) return Status::IoError("cannot write " + path);
  return Status::Ok();
}

double CpuSeconds() {
  rusage u{};
  ::getrusage(RUSAGE_SELF, &u);
  auto s = [](const timeval& t) { return static_cast<double>(t.tv_sec) + 1e-6 * t.tv_usec; };
  return s(u.ru_utime) + s(u.ru_stime);
}

std::string LoadAverage() {
  std::ifstream f("/proc/loadavg");
  std::string line;
  std::getline(f, line);
  return line;
}

double Mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? 0.0 : s / static_cast<double>(v.size());
}

}  // namespace

StatusOr<FusedBenchResult> RunFusedTrainingBench(const TrainingBenchOptions& o, int rounds,
                                                 bool paper_cell) {
  models::TuneAllocatorForTraining();
  torch::manual_seed(7);
  const int64_t val = std::max<int64_t>(1000, o.windows / 10);
  const models::Dataset train{torch::randn({o.windows, o.blocks, 96}),
                              (torch::rand({o.windows}) < 0.1).to(torch::kInt64)};
  const models::Dataset validation{torch::randn({val, o.blocks, 96}),
                                   (torch::rand({val}) < 0.1).to(torch::kInt64)};
  FusedBenchResult r;
  r.load_start = LoadAverage();
  for (models::ModelKind kind : {models::ModelKind::kLstm, models::ModelKind::kGru}) {
    FusedBenchRow rows[2];
    double cpu[2] = {0, 0};
    for (int round = 0; round < rounds; ++round) {
      for (int impl = 0; impl < 2; ++impl) {
        models::HyperParams hp;
        hp.rnn_impl = impl == 0 ? "libtorch" : "fused";
        hp.batch_size = o.batch;
        hp.threads = o.threads;
        hp.max_epochs = o.epochs;
        hp.patience = o.epochs + 1;
        if (paper_cell) {
          hp.recurrent_activation = "hard_sigmoid";
          hp.gru_reset_after = false;
          hp.head = "dense";
        }
        const double cpu_start = CpuSeconds();
        SED_ASSIGN_OR_RETURN(auto model, models::Train(kind, hp, train, validation));
        cpu[impl] += CpuSeconds() - cpu_start;
        FusedBenchRow& row = rows[impl];
        row.kind = models::ModelKindName(kind);
        row.impl = hp.rnn_impl;
        for (const auto& e : model.history()["epochs"]) {
          row.epoch_s.push_back(e["seconds"].get<double>());
          row.last_train_loss = e["train_loss"].get<double>();
        }
        std::fprintf(stderr, "bench_train: %s %s round %d: %.2f s/epoch\n", row.kind.c_str(),
                     row.impl.c_str(), round + 1,
                     model.history()["epochs"].back()["seconds"].get<double>());
      }
    }
    for (int impl = 0; impl < 2; ++impl) {
      rows[impl].mean_s = Mean(rows[impl].epoch_s);
      rows[impl].cpu_mean_s = cpu[impl] / static_cast<double>(rows[impl].epoch_s.size());
    }
    const double ratio = rows[1].mean_s > 0 ? rows[0].mean_s / rows[1].mean_s : 0.0;
    const double cpu_ratio = rows[1].cpu_mean_s > 0 ? rows[0].cpu_mean_s / rows[1].cpu_mean_s : 0.0;
    const bool lstm = kind == models::ModelKind::kLstm;
    (lstm ? r.lstm_ratio : r.gru_ratio) = ratio;
    (lstm ? r.lstm_cpu_ratio : r.gru_cpu_ratio) = cpu_ratio;
    r.rows.push_back(rows[0]);
    r.rows.push_back(rows[1]);
  }
  r.load_end = LoadAverage();
  return r;
}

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
