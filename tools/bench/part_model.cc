// sed_bench's parts that use LibTorch: (a), the model alone (TorchScript single window and batch
// of 64 against the Eigen fast path, stateless and sliding, on the same windows; median over
// repeats of the mean time per decision; the fast path's |dp| to TorchScript on those windows),
// and the random model the other parts serve when no --model is given. No verdict in (a): its
// figures are timings.
#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>

#include "bench_part.h"
#include "sedmon/cell_kernel.h"
#include "sedmon/dataset.h"
#include "sedmon/fast_scorer.h"
#include "sedmon/features.h"
#include "sedmon/model.h"
#include "sedmon/model_file.h"
#include "sedmon/model_loader.h"
#include "sedmon/scorer.h"
#include "sedmon/torchscript_export.h"
#include "sedmon/torchscript_scorer.h"

namespace sed::bench {
namespace {

using Clock = std::chrono::steady_clock;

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

}  // namespace

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

Status MakeRandomModel(const std::string& kind_name, double tau, const std::string& path) {
  torch::set_num_threads(1);  // as sed_daemon: a decision is a batch of one
  SED_ASSIGN_OR_RETURN(models::ModelKind kind, models::ParseModelKind(kind_name));
  const int blocks = static_cast<int>(std::lround(tau / kBlockSeconds)) + 1;
  torch::manual_seed(5);
  models::HyperParams hp;
  hp.max_epochs = 1;
  hp.threads = 1;
  hp.lbfgs_max_iter = 20;
  auto data = [&](int64_t n) {
    return models::Dataset{torch::randn({n, blocks, kNumBlockFeatures}),
                           (torch::rand({n}) < 0.2).to(torch::kInt64)};
  };
  SED_ASSIGN_OR_RETURN(models::TrainedModel m, models::Train(kind, hp, data(256), data(64)));
  m.set_platt(1.2, -0.5);
  models::Normalizer norm{torch::randn({kNumBlockFeatures}),
                          torch::rand({kNumBlockFeatures}) + 0.5};
  ModelInfo info;
  info.spec = WindowSpec{tau, 0.0};
  return models::ExportTorchScript(m, norm, info, path);
}

Status DescribeModel(const std::string& path, std::string* id, int* window_blocks) {
  SED_ASSIGN_OR_RETURN(auto serving, LoadModelFile(path));
  *id = serving.info.Id();
  *window_blocks = serving.info.spec.blocks();
  return Status::Ok();
}

namespace {

class ModelPart : public BenchPart {
 public:
  const char* name() const override { return "a"; }
  bool streams_to_daemon() const override { return false; }
  StatusOr<PartResult> Run(const BenchContext& c) override;
};

StatusOr<PartResult> ModelPart::Run(const BenchContext& c) {
  torch::set_num_threads(1);  // as sed_daemon: a decision is a batch of one
  const std::string& model_path = c.model_path;
  const bool random = c.random_model;
  const int repeats = c.repeats, calls = c.calls;
  SED_ASSIGN_OR_RETURN(auto serving, LoadModelFile(model_path));
  SED_ASSIGN_OR_RETURN(auto fast, CreateFastScorer(serving));
  TorchScriptScorer torchscript(serving);
  FastScorer& f = *fast;
  const int T = serving.info.spec.blocks(), F = kNumBlockFeatures, kBatch = 64;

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
      if (!a.ok()) return a.status();
      if (!b.ok()) return b.status();
      dp = std::max(dp, std::fabs(static_cast<double>(*a) - *b));
    }
    for (int i = 0; i < 3; ++i) (void)serving.Predict(batch);
  }

  float sink = 0;  // keeps the calls from being optimised away
  const double ts_us = MedianUs(repeats, calls, [&](int) {
    for (int k = 0; k < calls; ++k) sink += *torchscript.Score(window(k));
  });
  const int batches = std::max(1, calls / kBatch);
  const double ts_batched_us = MedianUs(repeats, batches * kBatch, [&](int) {
    for (int i = 0; i < batches; ++i) sink += (*serving.Predict(batch))[0].item<float>();
  });
  const double fast_us = MedianUs(repeats, calls, [&](int) {
    for (int k = 0; k < calls; ++k) sink += *f.Score(window(k));
  });
  // A fresh state per repeat: its first window projects all T blocks, the others one each.
  const double sliding_us = MedianUs(repeats, calls, [&](int) {
    auto state = f.NewState();
    for (int k = 0; k < calls; ++k) sink += *f.Score(window(k), k, state.get());
  });

  // The same sliding path on the kernel's generic build, for what the AVX2 build buys.
  const std::string isa = kernel::Isa();
  double generic_us = sliding_us;
  if (isa != "generic") {
    SED_RETURN_IF_ERROR(kernel::UseIsa("generic"));
    generic_us = MedianUs(repeats, calls, [&](int) {
      auto state = f.NewState();
      for (int k = 0; k < calls; ++k) sink += *f.Score(window(k), k, state.get());
    });
    SED_RETURN_IF_ERROR(kernel::UseIsa("auto"));
  }

  const Architecture& arch = serving.info.architecture;
  std::printf("model %s (%s), %d blocks, hidden %d/%d %s; %d repeats x %d decisions, median\n",
              serving.info.Id().c_str(), random ? "random, 1 epoch" : model_path.c_str(), T,
              static_cast<int>(arch.hidden1), static_cast<int>(arch.hidden2),
              arch.activation.c_str(), repeats, calls);
  std::printf("%-34s %12s %18s\n", "path", "us/decision", "torchscript/this");
  auto row = [&](const char* name, double us) {
    std::printf("%-34s %12.2f %18.1f\n", name, us, ts_us / us);
  };
  row("torchscript, single window", ts_us);
  row("torchscript, batch 64 (per window)", ts_batched_us);
  row("fast, stateless", fast_us);
  row(f.NewState() ? "fast, sliding (one state)" : "fast, sliding (stateless kind)", sliding_us);
  if (isa != "generic") row("fast, sliding, generic kernel", generic_us);
  std::printf("cell kernel: %s\n", isa.c_str());
  std::printf("max |p_fast - p_torchscript| on these windows: %.3g\n", dp);
  if (sink == 12345.678f) std::printf(" \n");

  PartResult out;
  out.figures["model"] = {{"id", serving.info.Id()},
                          {"kind", serving.info.kind},
                          {"blocks", T},
                          {"repeats", repeats},
                          {"calls", calls},
                          {"torchscript_us", ts_us},
                          {"torchscript_batched_us", ts_batched_us},
                          {"fast_us", fast_us},
                          {"fast_sliding_us", sliding_us},
                          {"fast_sliding_generic_us", generic_us},
                          {"kernel_isa", isa},
                          {"max_abs_dp", dp}};
  return out;
}

}  // namespace

std::unique_ptr<BenchPart> MakeModelPart() { return std::make_unique<ModelPart>(); }

}  // namespace sed::bench
