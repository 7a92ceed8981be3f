// sed_bench: what one decision of the daemon costs (issue 6).
//   (a) the model: TorchScript on a single window (what the daemon did before the fast path),
//       TorchScript on a batch of 64 (per window: the bound a cross-session batcher could reach),
//       the Eigen fast path stateless and sliding (one session's consecutive windows through one
//       state, as the daemon runs it), all in the same run on the same windows; median over
//       repeats of the mean time per decision. The fast path's |dp| to TorchScript on those
//       windows is printed with them.
//   sed_bench [--model FILE.pt | --kind lstm --tau 5] [--repeats 15] [--calls 300] [--quick]
//             [--json FILE]
#include <torch/torch.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "infer/fast_scorer.h"
#include "infer/features.h"
#include "infer/scorer.h"
#include "infer/serving_model.h"
#include "models/model.h"
#include "models/torchscript_export.h"

namespace {

using Clock = std::chrono::steady_clock;

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// Median over `repeats` of the mean microseconds per unit of `run` (which does `units` units).
template <typename F>
double MedianUs(int repeats, int units, F run) {
  std::vector<double> us;
  for (int r = 0; r < repeats; ++r) {
    const auto t0 = Clock::now();
    run(r);
    const std::chrono::duration<double, std::micro> d = Clock::now() - t0;
    us.push_back(d.count() / units);
  }
  return Median(us);
}

// A model with the paper's sizes trained for one epoch on random windows (so that its biases and
// calibration are not the initial ones), exported like `train_sed fit` does.
sed::Status MakeRandomModel(const std::string& kind_name, double tau, const std::string& path) {
  SED_ASSIGN_OR_RETURN(sed::models::ModelKind kind, sed::models::ParseModelKind(kind_name));
  const int blocks = static_cast<int>(std::lround(tau / sed::kBlockSeconds)) + 1;
  torch::manual_seed(5);
  sed::models::HyperParams hp;
  hp.max_epochs = 1;
  hp.threads = 1;
  hp.lbfgs_max_iter = 20;
  auto data = [&](int64_t n) {
    return sed::models::Dataset{torch::randn({n, blocks, sed::kNumBlockFeatures}),
                                (torch::rand({n}) < 0.2).to(torch::kInt64)};
  };
  SED_ASSIGN_OR_RETURN(sed::models::TrainedModel m, sed::models::Train(kind, hp, data(256), data(64)));
  m.set_platt(1.2, -0.5);
  sed::models::Normalizer norm{torch::randn({sed::kNumBlockFeatures}),
                               torch::rand({sed::kNumBlockFeatures}) + 0.5};
  nlohmann::json meta = {{"feature_names", sed::BlockFeatureNames()},
                         {"block_seconds", sed::kBlockSeconds},
                         {"tau", tau},
                         {"eta", 0.0}};
  return sed::models::ExportTorchScript(m, norm, meta, path);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"sed_bench: per-decision model cost, TorchScript vs the Eigen fast path"};
  std::string model_path, kind = "lstm", json;
  double tau = 5.0;
  int repeats = 15, calls = 300;
  bool quick = false;
  app.add_option("--model", model_path, "Exported model (default: a fresh random one)");
  app.add_option("--kind", kind, "Kind of the random model: lr, dnn, gru, lstm")
      ->capture_default_str();
  app.add_option("--tau", tau, "Observation window of the random model, seconds")
      ->capture_default_str();
  app.add_option("--repeats", repeats, "Repeats (the median is reported)")->capture_default_str();
  app.add_option("--calls", calls, "Decisions per repeat")->capture_default_str();
  app.add_flag("--quick", quick, "5 repeats of 100 decisions");
  app.add_option("--json", json, "Write the figures as JSON");
  CLI11_PARSE(app, argc, argv);
  if (quick) {
    repeats = 5;
    calls = 100;
  }
  torch::set_num_threads(1);  // as sed_daemon: a decision is a batch of one

  std::string tmp;
  if (model_path.empty()) {
    tmp = (std::filesystem::temp_directory_path() /
           ("sed_bench_" + std::to_string(::getpid()) + ".pt")).string();
    sed::Status s = MakeRandomModel(kind, tau, tmp);
    if (!s.ok()) {
      std::fprintf(stderr, "sed_bench: error: %s\n", s.ToString().c_str());
      return 1;
    }
    model_path = tmp;
  }
  auto serving = sed::LoadServingModel(model_path);
  if (!tmp.empty()) std::filesystem::remove(tmp);
  if (!serving.ok()) {
    std::fprintf(stderr, "sed_bench: error: %s\n", serving.status().ToString().c_str());
    return 1;
  }
  auto fast = sed::FastScorer::Create(serving->loaded, serving->spec.blocks());
  if (!fast.ok()) {
    std::fprintf(stderr, "sed_bench: error: %s\n", fast.status().ToString().c_str());
    return 1;
  }
  sed::TorchScriptScorer torchscript(*serving);
  sed::FastScorer& f = **fast;
  const int T = serving->spec.blocks(), F = sed::kNumBlockFeatures, kBatch = 64;

  // One session's stream of raw blocks around the model's normalisation, ~10% NaN; window k
  // starts at block k.
  std::mt19937 rng(9);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  const int stream_blocks = std::max(calls, kBatch) + T - 1;
  std::vector<float> stream(static_cast<size_t>(stream_blocks) * F);
  for (int b = 0; b < stream_blocks; ++b) {
    for (int i = 0; i < F; ++i) {
      stream[b * F + i] = u(rng) < 0.1f ? std::numeric_limits<float>::quiet_NaN()
                                        : f.norm_mean()[i] + f.norm_std()[i] * normal(rng);
    }
  }
  auto window = [&](int k) { return stream.data() + static_cast<size_t>(k) * F; };
  torch::Tensor batch = torch::empty({kBatch, T, F});
  for (int k = 0; k < kBatch; ++k) {
    std::copy(window(k), window(k) + T * F, batch[k].data_ptr<float>());
  }

  // Equality on the benchmark's own windows, and warm-up of both (TorchScript's profiling executor
  // optimises over its first calls).
  double dp = 0.0;
  {
    auto state = f.NewState();
    for (int k = 0; k < calls; ++k) {
      auto a = f.Score(window(k), k, state.get());
      auto b = torchscript.Score(window(k));
      if (!a.ok() || !b.ok()) {
        std::fprintf(stderr, "sed_bench: error: %s\n",
                     (!a.ok() ? a.status() : b.status()).ToString().c_str());
        return 1;
      }
      dp = std::max(dp, std::fabs(static_cast<double>(*a) - *b));
    }
    for (int i = 0; i < 3; ++i) (void)serving->Predict(batch);
  }

  float sink = 0;  // keeps the calls from being optimised away
  const double ts_us = MedianUs(repeats, calls, [&](int) {
    for (int k = 0; k < calls; ++k) sink += *torchscript.Score(window(k));
  });
  const int batches = std::max(1, calls / kBatch);
  const double ts_batched_us = MedianUs(repeats, batches * kBatch, [&](int) {
    for (int i = 0; i < batches; ++i) sink += (*serving->Predict(batch))[0].item<float>();
  });
  const double fast_us = MedianUs(repeats, calls, [&](int) {
    for (int k = 0; k < calls; ++k) sink += *f.Score(window(k));
  });
  // A fresh state per repeat: its first window projects all T blocks, the others one each.
  const double sliding_us = MedianUs(repeats, calls, [&](int) {
    auto state = f.NewState();
    for (int k = 0; k < calls; ++k) sink += *f.Score(window(k), k, state.get());
  });

  const nlohmann::json& hp = serving->loaded.metadata.value("hyper_params", nlohmann::json::object());
  std::printf("model %s (%s), %d blocks, hidden %d/%d %s; %d repeats x %d decisions, median\n",
              serving->id.c_str(), model_path == tmp ? "random, 1 epoch" : model_path.c_str(), T,
              hp.value("hidden1", 0), hp.value("hidden2", 0),
              hp.value("activation", std::string("-")).c_str(), repeats, calls);
  std::printf("%-34s %12s %18s\n", "path", "us/decision", "torchscript/this");
  auto row = [&](const char* name, double us) {
    std::printf("%-34s %12.2f %18.1f\n", name, us, ts_us / us);
  };
  row("torchscript, single window", ts_us);
  row("torchscript, batch 64 (per window)", ts_batched_us);
  row("fast, stateless", fast_us);
  row(f.NewState() ? "fast, sliding (one state)" : "fast, sliding (stateless kind)", sliding_us);
  std::printf("max |p_fast - p_torchscript| on these windows: %.3g\n", dp);
  if (sink == 12345.678f) std::printf(" \n");

  if (!json.empty()) {
    nlohmann::json out = {{"model",
                           {{"id", serving->id},
                            {"kind", serving->kind},
                            {"blocks", T},
                            {"repeats", repeats},
                            {"calls", calls},
                            {"torchscript_us", ts_us},
                            {"torchscript_batched_us", ts_batched_us},
                            {"fast_us", fast_us},
                            {"fast_sliding_us", sliding_us},
                            {"max_abs_dp", dp}}}};
    std::ofstream(json) << out.dump(2) << "\n";
  }
  return 0;
}
