#pragma once
// The Scorers of a loaded TorchScript model file: TorchScriptScorer runs the module itself (the
// reference), and CreateFastScorer builds the Eigen fast path (sedmon/fast_scorer.h) from the
// module's tensors, which ReadModelTensors copies out so that sed_scoring needs no LibTorch.
// Thread-safety: TorchScriptScorer serialises its calls (one module, one thread at a time); the
// functions are safe to call concurrently on distinct modules.

#include <memory>
#include <mutex>

#include "sedmon/fast_scorer.h"
#include "sedmon/model_file.h"
#include "sedmon/model_tensors.h"
#include "sedmon/scorer.h"
#include "sedmon/status.h"

namespace sed {

// ModelFile::Predict with a batch of one. TorchScript modules are not safe to run from several
// threads at once, so calls are serialised by a mutex (one module per process).
class TorchScriptScorer : public Scorer {
 public:
  explicit TorchScriptScorer(ModelFile model) : model_(std::move(model)) {}
  const char* name() const override { return "torchscript"; }
  using Scorer::Score;
  // Keeps no state: first_block and state are ignored.
  StatusOr<float> Score(const float* window, int64_t first_block, ScorerState* state) override;

 private:
  std::mutex mu_;
  ModelFile model_;
};

// The module's own attributes (tensors copied to float32 vectors when they are float32; others
// recorded by type only) and the names of all its parameters.
ModelTensors ReadModelTensors(const torch::jit::Module& module);

// FastScorer::Create(model.info, ReadModelTensors(model.module)).
StatusOr<std::unique_ptr<FastScorer>> CreateFastScorer(const ModelFile& model);

}  // namespace sed
