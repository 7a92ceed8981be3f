// The body of sedmon/cell_kernel.h, compiled once per instruction set: the including file defines
// SED_KERNEL_NS (the namespace of that build) and, for a build with other flags than the program's,
// renames Eigen's namespace first, so that no Eigen template compiled for one instruction set can
// be merged by the linker with the same template compiled for another.
// Not a header of its own: include it from exactly one .cc per build, after <Eigen/Core>.

#include <algorithm>
#include <cstring>

#include "sedmon/cell_kernel.h"

namespace sed::kernel::SED_KERNEL_NS {
namespace {

using RowMat = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using CMat = Eigen::Map<const RowMat>;
// A batch's step inside a buffer of several steps: rows lda floats apart.
using StridedMat = Eigen::Map<RowMat, 0, Eigen::OuterStride<>>;

// The build's vector of floats (AVX: 8 lanes, SSE: 4) and its operations, Eigen's own.
using Packet = Eigen::internal::packet_traits<float>::type;
constexpr int kLanes = Eigen::internal::packet_traits<float>::size;

// Q vectors of outputs y[j, j + Q kLanes) += sum_k x[k] wt[k, j ...], k in order; a multiply-add
// is one FMA in the build that has it.
template <int Q>
inline __attribute__((always_inline)) void AddBlock(const float* wt, int64_t ldw, int K,
                                                    const float* x, float* y) {
  namespace in = Eigen::internal;
  Packet acc[Q];
  for (int q = 0; q < Q; ++q) acc[q] = in::ploadu<Packet>(y + kLanes * q);
  for (int k = 0; k < K; ++k) {
    const Packet xk = in::pset1<Packet>(x[k]);
    const float* w = wt + k * ldw;
    for (int q = 0; q < Q; ++q) acc[q] = in::pmadd(in::ploadu<Packet>(w + kLanes * q), xk, acc[q]);
  }
  for (int q = 0; q < Q; ++q) in::pstoreu(y + kLanes * q, acc[q]);
}

// y[j] += sum_k x[k] wt[k, j] for j < M, k < K, wt's rows ldw floats apart: a matrix (transposed,
// so that kLanes outputs are one vector) times a vector. Each output's sum runs over k in order,
// whatever the pointers' alignment: unlike Eigen's matrix-vector product, whose order follows the
// operands' addresses, so that a session's sliding windows and a stateless call agree to the bit.
void AddProduct(const float* wt, int64_t ldw, int K, int M, const float* x, float* y) {
  int j = 0;
  // Several independent accumulators per pass over k: one alone waits on its own multiply-adds.
  for (; j + 8 * kLanes <= M; j += 8 * kLanes) AddBlock<8>(wt + j, ldw, K, x, y + j);
  if (j + 4 * kLanes <= M) AddBlock<4>(wt + j, ldw, K, x, y + j), j += 4 * kLanes;
  if (j + 2 * kLanes <= M) AddBlock<2>(wt + j, ldw, K, x, y + j), j += 2 * kLanes;
  if (j + kLanes <= M) AddBlock<1>(wt + j, ldw, K, x, y + j), j += kLanes;
  for (; j < M; ++j) {
    float sum = y[j];
    for (int k = 0; k < K; ++k) sum += x[k] * wt[k * ldw + j];
    y[j] = sum;
  }
}

// R rows at once of AddBlock<Q>: y_r[j, j + Q kLanes) += sum_k x_r[k] wt[k, j ...] for r < R, each
// output's sum over k in order with the same multiply-add as AddBlock, so every output gets
// AddBlock's bits. A small layer's product (an LSTM of 2 units: 8 outputs, one vector) is one
// chain of K dependent multiply-adds per row; R rows side by side hide that latency.
template <int Q, int R>
inline __attribute__((always_inline)) void AddBlockRows(const float* wt, int64_t ldw, int K,
                                                        const float* x, int64_t ldx, float* y,
                                                        int64_t ldy) {
  namespace in = Eigen::internal;
  Packet acc[R][Q];
  for (int r = 0; r < R; ++r) {
    for (int q = 0; q < Q; ++q) acc[r][q] = in::ploadu<Packet>(y + r * ldy + kLanes * q);
  }
  for (int k = 0; k < K; ++k) {
    const float* w = wt + k * ldw;
    Packet wk[Q];
    for (int q = 0; q < Q; ++q) wk[q] = in::ploadu<Packet>(w + kLanes * q);
    for (int r = 0; r < R; ++r) {
      const Packet xk = in::pset1<Packet>(x[r * ldx + k]);
      for (int q = 0; q < Q; ++q) acc[r][q] = in::pmadd(wk[q], xk, acc[r][q]);
    }
  }
  for (int r = 0; r < R; ++r) {
    for (int q = 0; q < Q; ++q) in::pstoreu(y + r * ldy + kLanes * q, acc[r][q]);
  }
}

// AddProduct for n vectors x_s (rows ldx apart) into y_s (rows ldy apart): every output the same
// path (a vector lane while j + kLanes <= M, then the scalar tail) and the same bits as
// AddProduct of that row alone.
void AddProductRows(const float* wt, int64_t ldw, int K, int M, int n, const float* x, int64_t ldx,
                    float* y, int64_t ldy) {
  constexpr int kRows = 4;
  int s = 0;
  for (; s + kRows <= n; s += kRows) {
    const float* xs = x + s * ldx;
    float* ys = y + s * ldy;
    int j = 0;
    for (; j + 2 * kLanes <= M; j += 2 * kLanes) {
      AddBlockRows<2, kRows>(wt + j, ldw, K, xs, ldx, ys + j, ldy);
    }
    for (; j + kLanes <= M; j += kLanes)
      AddBlockRows<1, kRows>(wt + j, ldw, K, xs, ldx, ys + j, ldy);
    for (; j < M; ++j) {
      for (int r = 0; r < kRows; ++r) {
        float sum = ys[r * ldy + j];
        for (int k = 0; k < K; ++k) sum += xs[r * ldx + k] * wt[k * ldw + j];
        ys[r * ldy + j] = sum;
      }
    }
  }
  for (; s < n; ++s) AddProduct(wt, ldw, K, M, x + s * ldx, y + s * ldy);
}

// a[i, :M] += h[i, :] wt[:, :M] for n rows of `a` (stride lda): the vector product above for one
// row (the fast path), Eigen's packed matrix product for a batch.
void AddRecurrent(const float* wt, int64_t ldw, int K, int M, int n, const float* h, float* a,
                  int64_t lda) {
  if (n == 1) {
    AddProduct(wt, ldw, K, M, h, a);
    return;
  }
  using CStridedMat = Eigen::Map<const RowMat, 0, Eigen::OuterStride<>>;
  StridedMat(a, n, M, Eigen::OuterStride<>(lda)).noalias() +=
      CMat(h, n, K) * CStridedMat(wt, K, M, Eigen::OuterStride<>(ldw));
}

// The nonlinearities, every element through the build's packet functions (a tail through a padded
// copy), never Eigen's array expressions: those compute the elements before the first aligned
// address with the scalar std::exp, so a value's last bits would follow its buffer's address.

// The gates: the logistic sigmoid (Eigen's rational approximation, within a couple of ulps of
// 1 / (1 + exp(-x)), a third cheaper), s' = s (1 - s); or the hard gate, two float
// ops (0.2 x, + 0.5) as the exported module computes it (the FMA build compiles with
// -ffp-contract=off), whose clamp passes the gradient on its boundaries (0 <= y <= 1).
template <bool kDeriv>
Packet GateOf(Packet v, Packet* dv, bool hard) {
  namespace in = Eigen::internal;
  const Packet one = in::pset1<Packet>(1.f), zero = in::pset1<Packet>(0.f);
  if (hard) {
    const Packet slope = in::pset1<Packet>(0.2f);
    const Packet y = in::padd(in::pmul(v, slope), in::pset1<Packet>(0.5f));
    if (kDeriv) *dv = in::pand(in::pand(in::pcmp_le(zero, y), in::pcmp_le(y, one)), slope);
    return in::pmin(in::pmax(y, zero), one);
  }
  const Packet s = in::scalar_logistic_op<float>().packetOp(v);
  if (kDeriv) *dv = in::pmul(s, in::psub(one, s));
  return s;
}

// The activation: relu (relu'(0) = 0, as threshold_backward) or tanh (1 - tanh^2).
template <bool kDeriv>
Packet ActOf(Packet v, Packet* dv, bool relu) {
  namespace in = Eigen::internal;
  const Packet one = in::pset1<Packet>(1.f), zero = in::pset1<Packet>(0.f);
  if (relu) {
    const Packet r = in::pmax(v, zero);
    if (kDeriv) *dv = in::pand(in::pcmp_lt(zero, r), one);
    return r;
  }
  const Packet t = in::ptanh(v);
  if (kDeriv) *dv = in::psub(one, in::pmul(t, t));
  return t;
}

// x[0, n) of one row in place: act on [act_begin, act_end), the gate elsewhere, with the
// derivatives in d when kDeriv. A packet that straddles the two takes both and keeps each lane's
// own (so that a small layer, e.g. an LSTM of 2 units, is one packet, not four calls); the tail
// goes through a padded copy.
template <bool kDeriv>
void Nonlinear(float* x, float* d, int n, int act_begin, int act_end, const Cell& cell) {
  namespace in = Eigen::internal;
  auto one = [&](Packet v, Packet* dv, int j) {
    if (j >= act_begin && j + kLanes <= act_end) return ActOf<kDeriv>(v, dv, cell.relu);
    if (j + kLanes <= act_begin || j >= act_end) return GateOf<kDeriv>(v, dv, cell.hard_sigmoid);
    Packet dg, da;
    const Packet g = GateOf<kDeriv>(v, &dg, cell.hard_sigmoid);
    const Packet a = ActOf<kDeriv>(v, &da, cell.relu);
    const Packet lane = in::plset<Packet>(static_cast<float>(j));
    const Packet is_act =
        in::pand(in::pcmp_le(in::pset1<Packet>(static_cast<float>(act_begin)), lane),
                 in::pcmp_lt(lane, in::pset1<Packet>(static_cast<float>(act_end))));
    if (kDeriv) *dv = in::pselect(is_act, da, dg);
    return in::pselect(is_act, a, g);
  };
  Packet dv;
  int j = 0;
  for (; j + kLanes <= n; j += kLanes) {
    in::pstoreu(x + j, one(in::ploadu<Packet>(x + j), &dv, j));
    if (kDeriv) in::pstoreu(d + j, dv);
  }
  if (j == n) return;
  float buf[kLanes] = {}, dbuf[kLanes];
  std::copy(x + j, x + n, buf);
  in::pstoreu(buf, one(in::ploadu<Packet>(buf), &dv, j));
  std::copy(buf, buf + (n - j), x + j);
  if (kDeriv) {
    in::pstoreu(dbuf, dv);
    std::copy(dbuf, dbuf + (n - j), d + j);
  }
}

// Columns [0, cols) of n rows lda apart, as Nonlinear; derivatives in d (same layout) if not null.
void Rows(float* a, float* d, int n, int64_t lda, int cols, int act_begin, int act_end,
          const Cell& cell) {
  for (int i = 0; i < n; ++i) {
    if (d) {
      Nonlinear<true>(a + i * lda, d + i * lda, cols, act_begin, act_end, cell);
    } else {
      Nonlinear<false>(a + i * lda, nullptr, cols, act_begin, act_end, cell);
    }
  }
}

// One LSTM row's new state from its activated gates a = [i f g o]: c = f c_prev + i g (i g when
// c_prev is null: the first step), h = o act(c); act(c) and act'(c) kept when ac is not null. Whole
// vectors fused in one pass; the tail's products scalar (the same IEEE operations) and its act
// through the packet path, as everywhere.
void LstmState(const float* a, const float* c_prev, float* c, float* h, float* ac, float* dac,
               int H, bool relu) {
  namespace in = Eigen::internal;
  const float *ig = a, *fg = a + H, *gg = a + 2 * H, *og = a + 3 * H;
  Packet dv;
  int j = 0;
  for (; j + kLanes <= H; j += kLanes) {
    const Packet prod = in::pmul(in::ploadu<Packet>(ig + j), in::ploadu<Packet>(gg + j));
    const Packet cv =
        c_prev
            ? in::padd(in::pmul(in::ploadu<Packet>(fg + j), in::ploadu<Packet>(c_prev + j)), prod)
            : prod;
    in::pstoreu(c + j, cv);
    Packet t;
    if (ac) {
      t = ActOf<true>(cv, &dv, relu);
      in::pstoreu(ac + j, t);
      in::pstoreu(dac + j, dv);
    } else {
      t = ActOf<false>(cv, &dv, relu);
    }
    in::pstoreu(h + j, in::pmul(in::ploadu<Packet>(og + j), t));
  }
  if (j == H) return;
  float buf[kLanes] = {}, dbuf[kLanes];
  for (int k = j; k < H; ++k) {
    c[k] = c_prev ? fg[k] * c_prev[k] + ig[k] * gg[k] : ig[k] * gg[k];
    buf[k - j] = c[k];
  }
  if (ac) {
    in::pstoreu(buf, ActOf<true>(in::ploadu<Packet>(buf), &dv, relu));
    in::pstoreu(dbuf, dv);
  } else {
    in::pstoreu(buf, ActOf<false>(in::ploadu<Packet>(buf), &dv, relu));
  }
  for (int k = j; k < H; ++k) {
    if (ac) ac[k] = buf[k - j], dac[k] = dbuf[k - j];
    h[k] = og[k] * buf[k - j];
  }
}

}  // namespace

size_t StepScratch(const Cell& cell, int n) {
  return static_cast<size_t>(n) * (cell.gates() + 1) * cell.hidden;
}

void Step(const Cell& cell, const float* w_hh_t, const float* b_hh, int n, bool first, float* a_ptr,
          int64_t lda, const float* h_prev, const float* c_prev, float* h_out, float* c_out,
          float* scratch, const Trace* trace) {
  const int H = cell.hidden, GH = cell.gates() * H;
  float* const d = trace ? trace->deriv : nullptr;
  if (cell.lstm) {
    if (!first) AddRecurrent(w_hh_t, GH, H, GH, n, h_prev, a_ptr, lda);
    Rows(a_ptr, d, n, lda, GH, 2 * H, 3 * H, cell);  // gates i, f, o; act on g
    for (int i = 0; i < n; ++i) {
      const int64_t e = static_cast<int64_t>(i) * H;
      float* ac = trace && trace->ac ? trace->ac + e : nullptr;
      float* dac = ac ? trace->dac + e : nullptr;
      LstmState(a_ptr + i * lda, first ? nullptr : c_prev + e, c_out + e, h_out + e, ac, dac, H,
                cell.relu);
    }
    return;
  }
  // GRU, in plain loops (mul and add round the same in a vector or not): rec = b_hh + the
  // recurrent products the variant takes, [n, G*H] in scratch.
  float* const rec = scratch;
  const int pre = cell.reset_after ? GH : 2 * H;  // the columns of rec before r is known
  for (int i = 0; i < n; ++i) std::memcpy(rec + i * GH, b_hh, sizeof(float) * pre);
  if (!first) AddRecurrent(w_hh_t, GH, H, pre, n, h_prev, rec, GH);
  for (int i = 0; i < n; ++i) {
    float* a = a_ptr + i * lda;
    const float* r = rec + i * GH;
    for (int k = 0; k < 2 * H; ++k) a[k] += r[k];
  }
  Rows(a_ptr, d, n, lda, 2 * H, 0, 0, cell);  // r, z
  if (cell.reset_after) {
    // The candidate: act(x_n + r * (W_hn h + b_hn)).
    for (int i = 0; i < n; ++i) {
      float* a = a_ptr + i * lda;
      const float* r = rec + i * GH + 2 * H;
      for (int k = 0; k < H; ++k) a[2 * H + k] += a[k] * r[k];
      if (trace && trace->aux) std::memcpy(trace->aux + i * H, r, sizeof(float) * H);
    }
  } else {
    // Keras 2.2: act(x_n + W_hn (r * h) + b_hn); r * h is 0 at the first step.
    float* const rh = trace && trace->aux ? trace->aux : scratch + static_cast<size_t>(n) * GH;
    for (int i = 0; i < n; ++i) {
      std::memcpy(rec + i * GH + 2 * H, b_hh + 2 * H, sizeof(float) * H);
      const float* a = a_ptr + i * lda;
      for (int k = 0; k < H; ++k) rh[i * H + k] = first ? 0.f : a[k] * h_prev[i * H + k];
    }
    if (!first) AddRecurrent(w_hh_t + 2 * H, GH, H, H, n, rh, rec + 2 * H, GH);
    for (int i = 0; i < n; ++i) {
      float* a = a_ptr + i * lda;
      const float* r = rec + i * GH + 2 * H;
      for (int k = 0; k < H; ++k) a[2 * H + k] += r[k];
    }
  }
  Rows(a_ptr + 2 * H, d ? d + 2 * H : nullptr, n, lda, H, 0, H, cell);  // the candidate
  // h' = n + z (h - n), and n - z n at the first step (h = 0).
  for (int i = 0; i < n; ++i) {
    const float *z = a_ptr + i * lda + H, *c = z + H;
    float* h = h_out + i * H;
    if (first) {
      for (int k = 0; k < H; ++k) h[k] = c[k] - z[k] * c[k];
    } else {
      const float* hp = h_prev + i * H;
      for (int k = 0; k < H; ++k) h[k] = c[k] + z[k] * (hp[k] - c[k]);
    }
  }
}

void Affine(const float* w_t, const float* b, int rows, int cols, const float* x, float* y) {
  if (b) {
    std::memcpy(y, b, sizeof(float) * rows);
  } else {
    std::fill(y, y + rows, 0.f);
  }
  AddProduct(w_t, rows, cols, rows, x, y);
}

void AffineRows(const float* w_t, const float* b, int rows, int cols, int n, const float* x,
                int64_t ldx, float* y, int64_t ldy) {
  for (int s = 0; s < n; ++s) {
    float* ys = y + s * ldy;
    if (b) {
      std::memcpy(ys, b, sizeof(float) * rows);
    } else {
      std::fill(ys, ys + rows, 0.f);
    }
  }
  AddProductRows(w_t, rows, cols, rows, n, x, ldx, y, ldy);
}

void Activate(bool relu, float* y, int n) {
  Cell cell;
  cell.relu = relu;
  Nonlinear<false>(y, nullptr, n, 0, n, cell);
}

}  // namespace sed::kernel::SED_KERNEL_NS
