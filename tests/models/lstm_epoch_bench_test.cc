// Time per training epoch of the paper's LSTM (not run by default):
//   SED_BENCH_N=100000 SED_BENCH_T=11 SED_BENCH_BATCH=32
//   sed_models_tests --gtest_also_run_disabled_tests --gtest_filter='*LstmEpoch*'
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>

#include "sedmon/dataset.h"
#include "sedmon/model.h"

namespace sed::models {
namespace {

int64_t Env(const char* name, int64_t fallback) {
  const char* v = std::getenv(name);
  return v ? std::atoll(v) : fallback;
}

TEST(Bench, DISABLED_LstmEpoch) {
  const int64_t n = Env("SED_BENCH_N", 100000), t = Env("SED_BENCH_T", 11);
  HyperParams hp;
  hp.batch_size = static_cast<int>(Env("SED_BENCH_BATCH", 32));
  hp.threads = static_cast<int>(Env("SED_BENCH_THREADS", 2));
  hp.max_epochs = static_cast<int>(Env("SED_BENCH_EPOCHS", 2));
  hp.patience = 100;
  const char* kind = std::getenv("SED_BENCH_MODEL");
  auto k = ParseModelKind(kind ? kind : "lstm");
  ASSERT_TRUE(k.ok());
  if (Env("SED_BENCH_TUNE_MALLOC", 1)) TuneAllocatorForTraining();
  torch::manual_seed(1);
  Dataset train{torch::randn({n, t, 96}), torch::randint(0, 2, {n}, torch::kInt64)};
  Dataset val{torch::randn({n / 9, t, 96}), torch::randint(0, 2, {n / 9}, torch::kInt64)};
  auto m = Train(*k, hp, train, val, [&](const EpochReport& r) {
    std::fprintf(stderr, "%s N=%lld T=%lld batch=%d threads=%d epoch %d: %.2f s (%.1f us/window)\n",
                 ModelKindName(*k), static_cast<long long>(n), static_cast<long long>(t),
                 hp.batch_size, hp.threads, r.epoch, r.seconds, 1e6 * r.seconds / n);
  });
  ASSERT_TRUE(m.ok()) << m.status().ToString();
}

}  // namespace
}  // namespace sed::models
