#pragma once
// The model behind the daemon, as the protocol layer sees it: a Scorer turns one raw window
// ([spec.blocks() x 96] row-major, NaN where missing) into a calibrated p(SED). The daemon's
// sessions only call Score; how it is computed (TorchScript, sedmon/torchscript_scorer.h, or the
// Eigen fast path, sedmon/fast_scorer.h) is the Scorer's business. Nothing here needs LibTorch.
// A session's windows slide by one block, so a Scorer may keep per-session state (NewState) to
// reuse what it computed for the blocks the previous window shared; Score is told where the window
// starts in the session's block sequence. A ServedModel bundles a Scorer with the ModelInfo the
// Welcome tells the client of (id, window, threshold, input schema). Thread-safety: Score may be
// called from any thread with distinct states (a state belongs to one session); implementations
// serialise what must be.

#include <memory>
#include <string>

#include "sedmon/features.h"
#include "sedmon/model_info.h"
#include "sedmon/status.h"
#include "sedmon/window.h"

namespace sed {

// Whatever a Scorer keeps for one session between its windows.
class ScorerState {
 public:
  virtual ~ScorerState() = default;
};

class Scorer {
 public:
  virtual ~Scorer() = default;
  // "torchscript", "fast", ...: what the daemon logs.
  virtual const char* name() const = 0;
  // A fresh state for one session, or nullptr when this scorer keeps none.
  virtual std::unique_ptr<ScorerState> NewState() const { return nullptr; }
  // REQUIRES: window holds spec().blocks() x kNumBlockFeatures floats; first_block is the session's
  // index of the window's first block (Block::index); state is nullptr or came from this scorer's
  // NewState() and is used by one thread at a time. The result never depends on the state: a
  // state only saves work (a scorer must not trust first_block alone to reuse a block).
  virtual StatusOr<float> Score(const float* window, int64_t first_block, ScorerState* state) = 0;
  // Stateless: one window on its own.
  StatusOr<float> Score(const float* window) { return Score(window, 0, nullptr); }
};

// What the daemon serves: the model file's ModelInfo (info.Id(), info.spec, info.threshold,
// info.input: raw tool values -> model inputs) and the Scorer chosen for it.
struct ServedModel {
  ModelInfo info;
  std::string path;         // file it was loaded from ("" for test models)
  std::string scorer_name;  // Scorer::name(), for the logs
  std::shared_ptr<Scorer> scorer;
};

// Which Scorer LoadServedModel (sedmon/model_loader.h, in sed_torchscript) puts behind a model.
//   kAuto: the fast path (infer/scoring/include/sedmon/fast_scorer.h) when it can read the model
//   and equals TorchScript on
//          the test windows, else TorchScript with a logged warning;
//   kFast: the fast path or an error; kTorchScript: TorchScript.
enum class ScorerChoice { kAuto, kFast, kTorchScript };
// "auto", "fast", "torchscript".
StatusOr<ScorerChoice> ParseScorerChoice(const std::string& name);

}  // namespace sed
