#pragma once
// One GRU/LSTM layer over all time steps as a single autograd node (HyperParams::rnn_impl =
// "fused"): the same function as RecurrentLayer's op-by-op forward (models/networks.h gives the
// formulas), with the forward through the one cell kernel the fast path runs too
// (sedmon/cell_kernel.h) and the backward through time written here as loops and small Eigen
// products, so that a mini-batch of 32 short windows costs a few dozen kernels instead of a few
// thousand LibTorch ops. LibTorch keeps the optimiser, the loss and the export; only training speed
// changes. Derivatives are autograd's own, including at the kinks: relu'(0) = 0 and hard_sigmoid's
// clamp passes the gradient on its boundary (0 <= 0.2 x + 0.5 <= 1) as torch::clamp's backward
// does. Thread-safety: stateless; concurrent calls on different tensors are safe. Runs on one
// thread except for the two large products (input projection, dW_ih, dx), which go through
// LibTorch.

#include <torch/torch.h>

#include "networks.h"

namespace sed::models {

// x [N, T, in] -> [N, T, H] when `sequence`, else the last step [N, H]; w_ih [G*H, in],
// w_hh [G*H, H], b_ih, b_hh [G*H] with G = 4 (rows i, f, g, o) or 3 (r, z, n) as in RecurrentLayer.
// Differentiable in x and the four parameters (one node; no double backward).
// REQUIRES: float32 CPU tensors, N >= 1, T >= 1, shapes as above.
torch::Tensor FusedRecurrentForward(const CellOptions& cell, const torch::Tensor& x,
                                    const torch::Tensor& w_ih, const torch::Tensor& w_hh,
                                    const torch::Tensor& b_ih, const torch::Tensor& b_hh,
                                    bool sequence);

// Whether FusedRecurrentForward accepts these tensors (float32, CPU, 3-d x); RecurrentLayer falls
// back to its op-by-op forward otherwise.
bool FusedRecurrentSupports(const torch::Tensor& x, const torch::Tensor& w_ih);

}  // namespace sed::models
