#include "sedmon/model_loader.h"

#include <torch/script.h>

#include <cstdio>
#include <limits>
#include <vector>

#include "sedmon/fast_scorer.h"
#include "sedmon/log.h"
#include "sedmon/model_file.h"
#include "sedmon/torchscript_scorer.h"

namespace sed {
namespace {

constexpr int kWarmupCalls = 3;
constexpr int kFastCheckWindows = 8;

// The fast path for `serving`, checked against its TorchScript scorer, or why not.
StatusOr<std::shared_ptr<Scorer>> CheckedFastScorer(const ModelFile& file, Scorer& torchscript) {
  SED_ASSIGN_OR_RETURN(std::unique_ptr<FastScorer> fast, CreateFastScorer(file));
  SED_ASSIGN_OR_RETURN(double dp, MaxDifference(*fast, torchscript, kFastCheckWindows));
  if (!(dp <= kFastCheckTolerance)) {
    char buf[160];
    std::snprintf(buf, sizeof buf,
                  "fast path differs from TorchScript by |dp| = %.3g on the test windows (> %g)",
                  dp, kFastCheckTolerance);
    return Status::Internal(buf);
  }
  return std::shared_ptr<Scorer>(std::move(fast));
}

}  // namespace

StatusOr<std::shared_ptr<const ServedModel>> LoadServedModel(const std::string& path,
                                                             ScorerChoice choice) {
  SED_ASSIGN_OR_RETURN(ModelFile loaded, LoadModelFile(path));
  auto served = std::make_shared<ServedModel>();
  served->info = loaded.info;
  served->path = path;
  // TorchScript is loaded in every case: it is the reference the fast path is checked against,
  // and what is served when the fast path is refused.
  auto torchscript = std::make_shared<TorchScriptScorer>(loaded);  // shares the module
  // TorchScript's profiling executor optimises a graph over its first calls (the first costs
  // ~100 ms here); pay that at load time, not on a robot's first decision. A model that cannot
  // score an all-missing window is refused here rather than on every decision.
  const std::vector<float> empty(
      static_cast<size_t>(served->info.spec.blocks()) * kNumBlockFeatures,
      std::numeric_limits<float>::quiet_NaN());
  for (int i = 0; i < kWarmupCalls; ++i) {
    StatusOr<float> p = torchscript->Score(empty.data());
    if (!p.ok()) return p.status().WithContext(path + ": scoring a test window");
  }
  served->scorer = torchscript;
  if (choice != ScorerChoice::kTorchScript) {
    StatusOr<std::shared_ptr<Scorer>> fast = CheckedFastScorer(loaded, *torchscript);
    if (fast.ok()) {
      served->scorer = *fast;
    } else if (choice == ScorerChoice::kFast) {
      return fast.status().WithContext(path + ": --scorer fast");
    } else {
      LogEvent(LogLevel::kWarn, "fast_scorer_refused",
               {{"path", path}, {"error", fast.status().ToString()}, {"scorer", "torchscript"}});
    }
  }
  served->scorer_name = served->scorer->name();
  return std::shared_ptr<const ServedModel>(std::move(served));
}

}  // namespace sed
