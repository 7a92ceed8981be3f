// The body of sedmon/cell_kernel.h, compiled once per instruction set: the including file defines
// SED_KERNEL_NS (the namespace of that build) and, for a build with other flags than the program's,
// renames Eigen's namespace first, so that no Eigen template compiled for one instruction set can
// be merged by the linker with the same template compiled for another.
// Not a header of its own: include it from exactly one .cc per build, after <Eigen/Core>.

#include <algorithm>
#include <cstring>
#if defined(__FMA__)
#include <immintrin.h>
#endif

#include "sedmon/cell_kernel.h"

namespace sed::kernel::SED_KERNEL_NS {
namespace {

using RowMat = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using CMat = Eigen::Map<const RowMat>;
using Mat = Eigen::Map<RowMat>;
// A batch's step inside a buffer of several steps: rows lda floats apart.
using StridedMat = Eigen::Map<RowMat, 0, Eigen::OuterStride<>>;

// The eight-lane type never crosses a call (its helpers are always inlined, internal), so the ABI
// note GCC gives for it in a build without AVX does not apply.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wpsabi"
#endif
// Eight lanes of floats, as GCC lowers them for the build's instruction set (one AVX register,
// or two SSE ones).
typedef float V8 __attribute__((vector_size(32)));

inline __attribute__((always_inline)) V8 Load(const float* p) {
  V8 v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

inline __attribute__((always_inline)) V8 MulAdd(V8 acc, V8 a, V8 b) {
#if defined(__FMA__)
  return reinterpret_cast<V8>(_mm256_fmadd_ps(
      reinterpret_cast<__m256>(a), reinterpret_cast<__m256>(b), reinterpret_cast<__m256>(acc)));
#else
  return acc + a * b;
#endif
}

inline __attribute__((always_inline)) V8 Broadcast(float x) {
  V8 v = {x, x, x, x, x, x, x, x};
  return v;
}

// Q blocks of eight outputs y[j, j + 8 Q) += sum_k x[k] wt[k, j ...], k in order.
template <int Q>
inline __attribute__((always_inline)) void AddBlock(const float* wt, int64_t ldw, int K,
                                                    const float* x, float* y) {
  V8 acc[Q];
  for (int q = 0; q < Q; ++q) acc[q] = Load(y + 8 * q);
  for (int k = 0; k < K; ++k) {
    const V8 xk = Broadcast(x[k]);
    const float* w = wt + k * ldw;
    for (int q = 0; q < Q; ++q) acc[q] = MulAdd(acc[q], Load(w + 8 * q), xk);
  }
  for (int q = 0; q < Q; ++q) std::memcpy(y + 8 * q, &acc[q], sizeof(V8));
}

// y[j] += sum_k x[k] wt[k, j] for j < M, k < K, wt's rows ldw floats apart: a matrix (transposed,
// so that eight outputs are one vector) times a vector. Each output's sum runs over k in order,
// whatever the pointers' alignment: unlike Eigen's matrix-vector product, whose order follows the
// operands' addresses, so that a session's sliding windows and a stateless call agree to the bit.
void AddProduct(const float* wt, int64_t ldw, int K, int M, const float* x, float* y) {
  int j = 0;
  for (; j + 64 <= M; j += 64) AddBlock<8>(wt + j, ldw, K, x, y + j);
  for (; j + 8 <= M; j += 8) AddBlock<1>(wt + j, ldw, K, x, y + j);
  for (; j < M; ++j) {
    float sum = y[j];
    for (int k = 0; k < K; ++k) sum += x[k] * wt[k * ldw + j];
    y[j] = sum;
  }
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
using Packet = Eigen::internal::packet_traits<float>::type;
constexpr int kLanes = Eigen::internal::packet_traits<float>::size;

// The gates: the logistic sigmoid 1 / (1 + exp(-x)), s' = s (1 - s); or the hard gate, two float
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
  const Packet s = in::pdiv(one, in::padd(one, in::pexp(in::pnegate(v))));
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

}  // namespace

size_t StepScratch(const Cell& cell, int n) {
  return static_cast<size_t>(n) * (cell.gates() + 1) * cell.hidden;
}

void Step(const Cell& cell, const float* w_hh_t, const float* b_hh, int n, bool first, float* a_ptr,
          int64_t lda, const float* h_prev, const float* c_prev, float* h_out, float* c_out,
          float* scratch, const Trace* trace) {
  const int H = cell.hidden, GH = cell.gates() * H;
  StridedMat A(a_ptr, n, GH, Eigen::OuterStride<>(lda));
  float* const d = trace ? trace->deriv : nullptr;
  Mat h(h_out, n, H);
  if (cell.lstm) {
    if (!first) AddRecurrent(w_hh_t, GH, H, GH, n, h_prev, a_ptr, lda);
    Rows(a_ptr, d, n, lda, GH, 2 * H, 3 * H, cell);  // gates i, f, o; act on g
    Mat c(c_out, n, H);
    if (first) {
      c.array() = A.leftCols(H).array() * A.middleCols(2 * H, H).array();
    } else {
      c.array() = A.middleCols(H, H).array() * CMat(c_prev, n, H).array() +
                  A.leftCols(H).array() * A.middleCols(2 * H, H).array();
    }
    if (trace && trace->ac) {
      Mat ac(trace->ac, n, H);
      ac = c;
      Rows(trace->ac, trace->dac, 1, 0, n * H, 0, n * H, cell);
      h.array() = A.rightCols(H).array() * ac.array();
    } else {
      h = c;
      Rows(h_out, nullptr, 1, 0, n * H, 0, n * H, cell);
      h.array() *= A.rightCols(H).array();
    }
    return;
  }
  // GRU: rec = b_hh + (the recurrent products the variant takes).
  Mat rec(scratch, n, GH);
  const Eigen::Map<const Eigen::RowVectorXf> bhh(b_hh, GH);
  if (cell.reset_after) {
    rec = bhh.replicate(n, 1);
    if (!first) AddRecurrent(w_hh_t, GH, H, GH, n, h_prev, scratch, GH);
    A.leftCols(2 * H) += rec.leftCols(2 * H);
    Rows(a_ptr, d, n, lda, 2 * H, 0, 0, cell);  // r, z
    // The candidate: act(x_n + r * (W_hn h + b_hn)).
    A.rightCols(H).array() += A.leftCols(H).array() * rec.rightCols(H).array();
    if (trace && trace->aux) Mat(trace->aux, n, H) = rec.rightCols(H);
  } else {
    rec.leftCols(2 * H) = bhh.head(2 * H).replicate(n, 1);
    if (!first) AddRecurrent(w_hh_t, GH, H, 2 * H, n, h_prev, scratch, GH);
    A.leftCols(2 * H) += rec.leftCols(2 * H);
    Rows(a_ptr, d, n, lda, 2 * H, 0, 0, cell);  // r, z
    // Keras 2.2: act(x_n + W_hn (r * h) + b_hn); r * h is 0 at the first step.
    Mat rh(trace && trace->aux ? trace->aux : scratch + static_cast<size_t>(n) * GH, n, H);
    rec.rightCols(H) = bhh.tail(H).replicate(n, 1);
    if (first) {
      rh.setZero();
    } else {
      rh.array() = A.leftCols(H).array() * CMat(h_prev, n, H).array();
      AddRecurrent(w_hh_t + 2 * H, GH, H, H, n, rh.data(), scratch + 2 * H, GH);
    }
    A.rightCols(H) += rec.rightCols(H);
  }
  Rows(a_ptr + 2 * H, d ? d + 2 * H : nullptr, n, lda, H, 0, H, cell);  // the candidate
  // h' = n + z (h - n), written so that the first step (h = 0) is the same formula.
  if (first) {
    h.array() = A.rightCols(H).array() - A.middleCols(H, H).array() * A.rightCols(H).array();
  } else {
    h.array() = A.rightCols(H).array() +
                A.middleCols(H, H).array() * (CMat(h_prev, n, H).array() - A.rightCols(H).array());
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

void Activate(bool relu, float* y, int n) {
  Cell cell;
  cell.relu = relu;
  Nonlinear<false>(y, nullptr, n, 0, n, cell);
}

}  // namespace sed::kernel::SED_KERNEL_NS
