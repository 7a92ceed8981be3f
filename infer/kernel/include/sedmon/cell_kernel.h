#pragma once
// The one float32 implementation of the networks' forward arithmetic that is not LibTorch's: a
// GRU / LSTM time step for a batch of rows, and a dense layer. The fused training layer
// (models/fused_rnn.cc) runs its forward pass through Step, recording what its backward needs
// (Trace); the daemon's fast path (sedmon/fast_scorer.h) runs the same Step on one row. The
// formulas are those of models/networks.h (RecurrentLayer, the reference), with every option of
// the presets: relu or tanh, sigmoid or Keras 2.2's hard_sigmoid gates, GRU reset after or
// before W_hh.
// Two builds of the same source (cell_kernel_impl.h): one for any x86-64, one for AVX2 + FMA,
// chosen once per process from the CPU (Isa()); UseIsa forces one, for tests and benchmarks.
// The two may differ in the last bits (FMA rounds once), never in which formula they compute.
// Pointers are borrowed for the call; nothing is kept. Thread-safety: every function may run
// concurrently on distinct outputs; UseIsa should run before the kernel is used from threads
// (it is atomic, but a call in flight may finish on the previous build).

#include <cstddef>
#include <cstdint>
#include <memory>
#include <new>
#include <string>

#include "sedmon/status.h"

namespace sed::kernel {

struct Cell {
  bool lstm = true;           // LSTM (gate rows i f g o), else GRU (r z n), as torch.nn orders them
  bool relu = true;           // the candidate's and the cell's activation: relu, else tanh
  bool hard_sigmoid = false;  // the gates: clamp(0.2 x + 0.5, 0, 1), else the logistic sigmoid
  bool reset_after = true;    // GRU: r * (W_hn h + b_hn) (torch.nn), else W_hn (r * h) (Keras 2.2)
  int hidden = 0;             // H
  int gates() const { return lstm ? 4 : 3; }
};

// What a training forward keeps for its backward (models/fused_rnn.cc); nullptr fields are not
// written. deriv has the layout of Step's `a`; the others are [n, H], contiguous.
struct Trace {
  float* deriv = nullptr;  // d activated gate / d its pre-activation, for each of a's entries
  float* ac = nullptr;     // LSTM: act(c)
  float* dac = nullptr;    // LSTM: act'(c)
  float* aux = nullptr;    // GRU: W_hn h + b_hn (reset after) or r * h (reset before)
};

// Floats of scratch Step needs for n rows.
size_t StepScratch(const Cell& cell, int n);

// One time step for n rows. On entry `a` [n, G*H] (row stride lda) holds each row's input
// projection W_ih x + b_in, with b_in = b_ih + b_hh (LSTM) or b_ih (GRU); on return the activated
// gates (i f g o, or r z and the candidate). h_prev, c_prev [n, H] are the previous state, not read
// when `first` (the state starts at zero, as the module starts it); h, c receive the new one and
// may alias h_prev, c_prev. c, c_prev: LSTM only. w_hh_t [H, G*H] row-major is W_hh transposed (so
// that eight gates are one vector); b_hh [G*H]: GRU only. scratch: StepScratch(cell, n) floats. For
// one row the result does not depend on the buffers' addresses (the fast path's sliding and
// stateless calls agree to the bit); a batch goes through Eigen's matrix product.
void Step(const Cell& cell, const float* w_hh_t, const float* b_hh, int n, bool first, float* a,
          int64_t lda, const float* h_prev, const float* c_prev, float* h, float* c, float* scratch,
          const Trace* trace = nullptr);

// y = b + W x for W [rows, cols], given transposed: w_t [cols, rows] row-major; b [rows] (nullptr:
// none); y must not alias x. Each y[j] is summed in one order (b, then x[0] w[j, 0], ...).
void Affine(const float* w_t, const float* b, int rows, int cols, const float* x, float* y);
// Affine of n vectors: y_s = b + W x_s for x_s = x + s ldx, y_s = y + s ldy, s < n, each y_s
// bit for bit Affine's; several rows at a time, so that a small layer's sums (a chain of
// dependent multiply-adds each) run side by side. y must not alias x.
void AffineRows(const float* w_t, const float* b, int rows, int cols, int n, const float* x,
                int64_t ldx, float* y, int64_t ldy);

// y = act(y) in place (relu or tanh), for the dense layers.
void Activate(bool relu, float* y, int n);

// A weight matrix as Step and Affine take it, row-major in storage aligned to a cache line: their
// vector-wide loads cost about 1.5x when one straddles two lines (measured here: the 96 x 128
// projection, 274 ns aligned against 422 ns at 16 bytes past). Move-only.
class Weights {
 public:
  Weights() = default;
  Weights(int rows, int cols);  // zeros
  float* data() { return data_.get(); }
  const float* data() const { return data_.get(); }
  int rows() const { return rows_; }
  int cols() const { return cols_; }

 private:
  static constexpr std::align_val_t kAlign{64};
  struct Free {
    void operator()(float* p) const { ::operator delete[](p, kAlign); }
  };
  std::unique_ptr<float[], Free> data_;
  int rows_ = 0, cols_ = 0;
};

// W [rows, cols] row-major -> W transposed ([cols, rows]), as Step (w_hh_t) and Affine (w_t) take
// it.
Weights Transposed(const float* w, int rows, int cols);

// The build in use: "avx2+fma" or "generic".
const char* Isa();
// Uses the build named "generic", "avx2+fma" or "auto" (the CPU's best). InvalidArgument for
// another name, FailedPrecondition when this CPU cannot run the one named.
Status UseIsa(const std::string& name);

}  // namespace sed::kernel
