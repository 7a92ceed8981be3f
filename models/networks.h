#pragma once
// The paper's four classifiers as LibTorch modules mapping windows [N, T, 96] (imputed and
// normalised) to two logits [N, 2] whose softmax is (p(engaged), p(SED)).
//
// Parameters are registered with flat names, which are also the names in the exported TorchScript
// file (docs/models.md, "Parameter naming v1"); weights follow torch.nn.Linear: y = x W^T + b.
//   lr:   lr_w [D], lr_b [1]               logits = [0, x.w + b], x flattened (t-major), D = T*96
//   dnn:  l1_w [H1, D], l1_b, l2_w [H2, H1], l2_b      h = act(l2(dropout(act(l1(x)))))
//   gru/lstm: l1_w_ih [G*H1, 96], l1_w_hh [G*H1, H1], l1_b_ih, l1_b_hh, and l2_* with H2 over the
//         layer-1 sequence; G = 3 (gate rows r, z, n as torch.nn.GRU) or 4 (i, f, g, o as
//         torch.nn.LSTM); logits = layer-2 output at the last step.
//   With head "dense", or if H2 != 2, an output layer out_w [2, H2], out_b [2] (no activation)
//   maps layer 2's output to the logits; otherwise layer 2's ReLU outputs are the logits.
// The recurrent cells are written here because LibTorch's have no ReLU: `act` (relu | tanh) is the
// candidate and output nonlinearity, `s` the gate (sigmoid, or Keras 2.2's hard_sigmoid
// clip(0.2 x + 0.5, 0, 1)):
//   GRU:  r = s(Wx_r + bi_r + Wh_r h + bh_r), z = s(...),
//         n = act(Wx_n + bi_n + r * (Wh_n h + bh_n))   reset_after (torch.nn.GRU)
//         n = act(Wx_n + bi_n + Wh_n (r * h) + bh_n)   !reset_after (Keras 2.2's default)
//         h' = (1 - z) * n + z * h
//   LSTM: i, f, o = s(.), g = act(.), c' = f * c + i * g, h' = o * act(c')
// Dropout (HyperParams::dropout_at) changes training only; the exported function has none.
// Thread-safety: a module is not safe for concurrent forward calls that change its mode.

#include <torch/torch.h>

#include <memory>
#include <string>

#include "sedmon/hyper_params.h"

namespace sed::models {

// Base of the four nets: forward maps [N, T, F] to logits [N, 2].
class SedNet : public torch::nn::Module {
 public:
  virtual torch::Tensor forward(const torch::Tensor& x) = 0;
  // The last hidden layer's outputs [N, H2] (the input of the output layer, or the logits
  // themselves with the relu2 head); undefined for logistic regression, which has none. The
  // collapse measures of train/eval (cv.h, FoldResult::collapse) read it.
  virtual torch::Tensor last_hidden(const torch::Tensor& /*x*/) { return {}; }
};

// What a recurrent cell computes (the formulas above).
struct CellOptions {
  bool lstm = true;           // else GRU
  bool relu = true;           // act: relu, else tanh
  bool hard_sigmoid = false;  // gates: hard_sigmoid, else sigmoid
  bool reset_after = true;    // GRU only
  bool single_bias = false;   // b_hh held at 0, not trained (Keras 2.2: one bias vector)
  bool fused = false;         // forward and backward by models/fused_rnn.h (same function)
};
CellOptions CellOptionsOf(bool lstm, const HyperParams& hp);

// Keras 2.2's hard_sigmoid or the logistic sigmoid.
torch::Tensor Gate(const torch::Tensor& x, bool hard_sigmoid);

// One recurrent layer (GRU or LSTM cell). The input projection of all steps is one matmul; each
// step then costs one h @ W_hh^T. With `cell.fused` (float32 CPU input) the whole layer is one
// autograd node (FusedRecurrentForward), in training and evaluation alike.
class RecurrentLayer : public torch::nn::Module {
 public:
  RecurrentLayer(const CellOptions& cell, int64_t input_size, int64_t hidden);
  // x [N, T, in] -> [N, T, H] when `sequence`, else the last step [N, H].
  torch::Tensor forward(const torch::Tensor& x, bool sequence);

  torch::Tensor w_ih, w_hh, b_ih, b_hh;

 private:
  CellOptions cell_;
  int64_t hidden_;
};

// A freshly initialised net (Keras-like init: glorot-uniform input weights, orthogonal recurrent,
// zero biases, LSTM forget-gate bias 1; lr weights zero). Uses torch's global generator: seed it.
// REQUIRES: hp.Validate() ok, window_blocks >= 1, features >= 1.
std::shared_ptr<SedNet> MakeNet(ModelKind kind, const HyperParams& hp, int64_t window_blocks,
                                int64_t features);

}  // namespace sed::models
