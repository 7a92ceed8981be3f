#pragma once
// The fast path behind Scorer: the exported module's forward (models/torchscript_export.cc)
// recomputed in float32 through the cell kernel from the module's own parameters and buffers,
// without TorchScript's per-op dispatch (docs/performance.md has the figures):
//   impute NaN by norm_mean, z-score by norm_mean / norm_std, the network (lr, dnn, gru, lstm;
//   relu or tanh, exactly the equations of models/networks.cc, through sedmon/cell_kernel.h), p =
//   sigmoid(calib_a (z1 - z0) + calib_b).
// Everything is read from the loaded module (parameters, buffers) and its ModelInfo (kind,
// activation, hidden sizes, window); a module that does not have exactly the expected names and
// shapes is refused with a Status naming the first thing that is wrong, never scored.
//
// Sliding windows (recurrent kinds): a session's next window shares all but one block with the
// previous one, and layer 1's input projection W_ih x + b of a block does not depend on where the
// block sits in the window, so FastState keeps it for the last window's blocks (a ring of
// window_blocks slots) and a new window projects only its new block. A slot is reused only when
// both the block index and the block's 96 raw values are equal, so a wrong first_block costs time,
// never a wrong answer. The recurrences themselves restart from zero at every window (as the model
// does) and are recomputed. The DNN and LR keep no state: their first layer weighs a block by its
// position in the window, so nothing computed for a block in one window is reused by the next.
// Thread-safety: the weights are read-only after Create; Score may run concurrently on distinct
// states (or with none). No lock.

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "sedmon/cell_kernel.h"
#include "sedmon/model_info.h"
#include "sedmon/model_tensors.h"
#include "sedmon/normalizer.h"
#include "sedmon/scorer.h"
#include "sedmon/status.h"

namespace sed {

class FastState;

class FastScorer : public Scorer {
 public:
  enum class Kind { kLogReg, kDnn, kGru, kLstm };

  // Reads the model; its window_blocks must be the serving window (info.spec.blocks()).
  // InvalidArgument naming the kind, parameter, shape or field that is not as exported by sedmon
  // (param_naming sed-models-v1). Reads no JSON and no file: `info` is the file's metadata and
  // `tensors` its module's (sed_torchscript's CreateFastScorer reads both from a ModelFile).
  static StatusOr<std::unique_ptr<FastScorer>> Create(const ModelInfo& info,
                                                      const ModelTensors& tensors);

  const char* name() const override { return "fast"; }
  std::unique_ptr<ScorerState> NewState() const override;
  using Scorer::Score;
  StatusOr<float> Score(const float* window, int64_t first_block, ScorerState* state) override;

  Kind kind() const { return kind_; }
  int window_blocks() const { return blocks_; }
  const Eigen::VectorXf& norm_mean() const { return norm_mean_; }
  const Eigen::VectorXf& norm_std() const { return norm_std_; }

 private:
  struct Recurrent {             // one GRU / LSTM layer, torch.nn row order (r z n / i f g o)
    kernel::Weights w_ih, w_hh;  // transposed: [in, G*H] and [H, G*H] (sedmon/cell_kernel.h)
    Eigen::VectorXf b_in;        // added to W_ih x: b_ih + b_hh (LSTM), b_ih (GRU)
    Eigen::VectorXf b_hh;        // GRU only: inside r * (W_hh h + b_hh)
    int hidden = 0;
    kernel::Cell cell;  // the options Step takes
  };
  FastScorer() = default;
  // Normalised raw block (96 values) -> out.
  void Normalise(const float* raw, float* out) const;
  float Calibrated(float z0, float z1) const;
  StatusOr<float> ScoreFlat(const float* window) const;  // lr, dnn
  float ScoreRecurrent(const float* window, int64_t first_block, FastState* state) const;
  // Layer-1 input projection of the block `index` (raw values raw_block), from the state's cache
  // when it holds that very block, else computed into the cache.
  const float* Projection(const float* raw_block, int64_t index, FastState* state) const;

  Kind kind_ = Kind::kLogReg;
  bool relu_ = true;
  bool hard_sigmoid_ = false;  // gates (HyperParams::recurrent_activation)
  bool reset_after_ = true;    // GRU (HyperParams::gru_reset_after)
  int blocks_ = 0;
  Eigen::VectorXf norm_mean_, norm_std_;
  Normalizer normalizer_;  // of norm_mean_, norm_std_
  float calib_a_ = 1, calib_b_ = 0;
  // lr
  Eigen::VectorXf lr_w_;
  float lr_b_ = 0;
  // dnn
  kernel::Weights l1_w_, l2_w_;  // transposed, as the kernel takes them
  Eigen::VectorXf l1_b_, l2_b_;
  // gru / lstm
  Recurrent r1_, r2_;
  // optional output layer (hidden2 != 2)
  kernel::Weights out_w_;  // transposed
  Eigen::VectorXf out_b_;
  bool has_out_ = false;
};

// Largest |p_fast - p_reference| over the check windows LoadServedModel uses: `windows` random raw
// windows around the model's normalisation (about 20% NaN, one all-missing window, one with whole
// blocks missing), each scored stateless, and a stream of `windows` + blocks - 1 blocks scored
// window by window through one state (with a jump of first_block in the middle).
StatusOr<double> MaxDifference(FastScorer& fast, Scorer& reference, int windows = 8);

}  // namespace sed
