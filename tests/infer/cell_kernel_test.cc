// The cell kernel (sedmon/cell_kernel.h) against a scalar double-precision transcription of
// models/networks.h's formulas, for every option and both builds, including the derivatives a
// training forward records and in-place state updates.
#include "sedmon/cell_kernel.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <string>
#include <vector>

namespace sed::kernel {
namespace {

struct Reference {
  std::vector<double> gates, deriv, h, c, ac, dac, aux;
};

double Gate(double x, bool hard, double* d) {
  if (hard) {
    const double y = 0.2 * x + 0.5;
    *d = (y >= 0 && y <= 1) ? 0.2 : 0.0;
    return std::min(std::max(y, 0.0), 1.0);
  }
  const double s = 1 / (1 + std::exp(-x));
  *d = s * (1 - s);
  return s;
}

double Act(double x, bool relu, double* d) {
  if (relu) {
    *d = x > 0 ? 1 : 0;
    return x > 0 ? x : 0;
  }
  const double v = std::tanh(x);
  *d = 1 - v * v;
  return v;
}

// One row of one step, written the textbook way (torch.nn / Keras 2.2 formulas).
Reference Expected(const Cell& cell, const std::vector<float>& w, const std::vector<float>& b,
                   const float* x, const float* hp, const float* cp, bool first) {
  const int H = cell.hidden, G = cell.gates();
  Reference r;
  r.gates.assign(G * H, 0), r.deriv.assign(G * H, 0), r.h.assign(H, 0), r.c.assign(H, 0);
  r.ac.assign(H, 0), r.dac.assign(H, 0), r.aux.assign(H, 0);
  auto rec = [&](int row, const std::vector<double>& v) {
    double s = 0;
    for (int k = 0; k < H; ++k) s += w[row * H + k] * v[k];
    return s;
  };
  std::vector<double> h(H, 0), c(H, 0);
  if (!first) {
    for (int k = 0; k < H; ++k) h[k] = hp[k], c[k] = cell.lstm ? cp[k] : 0;
  }
  if (cell.lstm) {
    for (int j = 0; j < G * H; ++j) {
      const double pre = x[j] + rec(j, h);
      const int kind = j / H;  // i f g o
      r.gates[j] =
          kind == 2 ? Act(pre, cell.relu, &r.deriv[j]) : Gate(pre, cell.hard_sigmoid, &r.deriv[j]);
    }
    for (int k = 0; k < H; ++k) {
      r.c[k] = r.gates[H + k] * c[k] + r.gates[k] * r.gates[2 * H + k];
      r.ac[k] = Act(r.c[k], cell.relu, &r.dac[k]);
      r.h[k] = r.gates[3 * H + k] * r.ac[k];
    }
    return r;
  }
  for (int j = 0; j < 2 * H; ++j) {
    r.gates[j] = Gate(x[j] + b[j] + rec(j, h), cell.hard_sigmoid, &r.deriv[j]);
  }
  for (int k = 0; k < H; ++k) {
    const int j = 2 * H + k;
    double pre;
    if (cell.reset_after) {
      r.aux[k] = b[j] + rec(j, h);
      pre = x[j] + r.gates[k] * r.aux[k];
    } else {
      std::vector<double> rh(H);
      for (int m = 0; m < H; ++m) rh[m] = r.gates[m] * h[m];
      r.aux[k] = rh[k];
      pre = x[j] + b[j] + rec(j, rh);
    }
    r.gates[j] = Act(pre, cell.relu, &r.deriv[j]);
    r.h[k] = (1 - r.gates[H + k]) * r.gates[j] + r.gates[H + k] * h[k];
  }
  return r;
}

std::vector<std::string> Builds() {
  std::vector<std::string> builds{"generic"};
  if (UseIsa("avx2+fma").ok()) builds.push_back("avx2+fma");
  EXPECT_TRUE(UseIsa("auto").ok());
  return builds;
}

TEST(CellKernel, StepEqualsTheFormulasForEveryOptionAndBuild) {
  std::mt19937 rng(7);
  std::normal_distribution<float> normal(0.f, 1.f);
  const int n = 3, H = 5;
  for (const std::string& build : Builds()) {
    ASSERT_TRUE(UseIsa(build).ok());
    ASSERT_EQ(std::string(Isa()), build);
    for (int options = 0; options < 16; ++options) {
      Cell cell{(options & 1) != 0, (options & 2) != 0, (options & 4) != 0, (options & 8) != 0, H};
      if (cell.lstm && cell.reset_after) continue;  // GRU-only option: one LSTM case per pair
      const int G = cell.gates(), lda = G * H + 2;  // rows with a gap, as in a [N, T, G*H] buffer
      std::vector<float> w(G * H * H), b(G * H), x(n * lda), hp(n * H), cp(n * H);
      for (auto* v : {&w, &b, &x, &hp, &cp}) {
        for (float& f : *v) f = 1.5f * normal(rng);
      }
      for (bool first : {true, false}) {
        std::vector<float> a = x, deriv(n * lda), h(n * H), c(n * H), ac(n * H), dac(n * H),
                           aux(n * H), scratch(StepScratch(cell, n));
        Trace trace;
        trace.deriv = deriv.data();
        (cell.lstm ? trace.ac : trace.aux) = cell.lstm ? ac.data() : aux.data();
        trace.dac = cell.lstm ? dac.data() : nullptr;
        // The kernel takes W_hh transposed; LSTM: b_hh is folded into the projection by the
        // caller, so the kernel takes none.
        std::vector<float> wt(w.size());
        for (int r = 0; r < G * H; ++r) {
          for (int k = 0; k < H; ++k) wt[k * G * H + r] = w[r * H + k];
        }
        Step(cell, wt.data(), cell.lstm ? nullptr : b.data(), n, first, a.data(), lda, hp.data(),
             cp.data(), h.data(), c.data(), scratch.data(), &trace);
        // The same step without a trace, the state updated in place (the fast path's use).
        std::vector<float> a2 = x, h2 = hp, c2 = cp;
        Step(cell, wt.data(), cell.lstm ? nullptr : b.data(), n, first, a2.data(), lda, h2.data(),
             c2.data(), h2.data(), c2.data(), scratch.data());
        const std::string where =
            build + " lstm " + std::to_string(cell.lstm) + " relu " + std::to_string(cell.relu) +
            " hard " + std::to_string(cell.hard_sigmoid) + " reset_after " +
            std::to_string(cell.reset_after) + " first " + std::to_string(first);
        for (int i = 0; i < n; ++i) {
          const Reference r =
              Expected(cell, w, b, x.data() + i * lda, hp.data() + i * H, cp.data() + i * H, first);
          for (int j = 0; j < G * H; ++j) {
            EXPECT_NEAR(a[i * lda + j], r.gates[j], 2e-5) << where << " gate " << j;
            EXPECT_NEAR(deriv[i * lda + j], r.deriv[j], 2e-5) << where << " deriv " << j;
            EXPECT_EQ(a2[i * lda + j], a[i * lda + j]) << where << " gate " << j;
          }
          for (int k = 0; k < H; ++k) {
            EXPECT_NEAR(h[i * H + k], r.h[k], 2e-5) << where << " h " << k;
            EXPECT_EQ(h2[i * H + k], h[i * H + k]) << where << " in-place h " << k;
            if (cell.lstm) {
              EXPECT_NEAR(c[i * H + k], r.c[k], 2e-5) << where << " c " << k;
              EXPECT_NEAR(ac[i * H + k], r.ac[k], 2e-5) << where << " act(c) " << k;
              EXPECT_NEAR(dac[i * H + k], r.dac[k], 2e-5) << where << " act'(c) " << k;
              EXPECT_EQ(c2[i * H + k], c[i * H + k]) << where << " in-place c " << k;
            } else {
              EXPECT_NEAR(aux[i * H + k], r.aux[k], 2e-5) << where << " aux " << k;
            }
          }
          // The gap between rows is not written.
          EXPECT_EQ(a[i * lda + G * H], x[i * lda + G * H]) << where;
        }
      }
    }
  }
  ASSERT_TRUE(UseIsa("auto").ok());
}

// The same step on buffers shifted by one float gives the same bits: the fast path's sliding
// windows (cached projections, long-lived state) and a stateless call use buffers at different
// addresses, and must agree exactly.
TEST(CellKernel, ResultsDoNotDependOnTheBuffersAlignment) {
  std::mt19937 rng(11);
  std::normal_distribution<float> normal(0.f, 1.f);
  for (const std::string& build : Builds()) {
    ASSERT_TRUE(UseIsa(build).ok());
    for (bool lstm : {true, false}) {
      const Cell cell{lstm, false, false, true, 32};
      const int GH = cell.gates() * 32, F = 96;
      std::vector<float> w(GH * 32), b(GH), wi(GH * F), x(F);
      for (auto* v : {&w, &b, &wi, &x}) {
        for (float& f : *v) f = normal(rng);
      }
      std::vector<std::vector<float>> results;
      for (int shift = 0; shift < 8; ++shift) {
        // Every buffer the kernel reads or writes, at `shift` floats past a fresh allocation.
        std::vector<float> xs(F + 8), a(GH + 8), h(32 + 8), c(32 + 8),
            scratch(StepScratch(cell, 1) + 8);
        std::copy(x.begin(), x.end(), xs.begin() + shift);
        std::fill(h.begin(), h.end(), 0.f), std::fill(c.begin(), c.end(), 0.f);
        for (int t = 0; t < 3; ++t) {
          Affine(wi.data(), b.data(), GH, F, xs.data() + shift, a.data() + shift);
          Step(cell, w.data(), b.data(), 1, t == 0, a.data() + shift, GH, h.data() + shift,
               c.data() + shift, h.data() + shift, c.data() + shift, scratch.data() + shift);
        }
        results.emplace_back(h.begin() + shift, h.begin() + shift + 32);
      }
      for (size_t k = 1; k < results.size(); ++k) {
        EXPECT_EQ(results[k], results[0]) << build << " lstm " << lstm << " shift " << k;
      }
    }
  }
  ASSERT_TRUE(UseIsa("auto").ok());
}

TEST(CellKernel, AffineAndActivate) {
  for (const std::string& build : Builds()) {
    ASSERT_TRUE(UseIsa(build).ok());
    // W = [[1, 2, 3], [-4, -5, -6]], given transposed.
    const std::vector<float> w{1, -4, 2, -5, 3, -6}, b{0.5f, -0.5f}, x{1, 1, 1};
    float y[2];
    Affine(w.data(), b.data(), 2, 3, x.data(), y);
    EXPECT_FLOAT_EQ(y[0], 6.5f) << build;
    EXPECT_FLOAT_EQ(y[1], -15.5f) << build;
    Affine(w.data(), nullptr, 2, 3, x.data(), y);
    EXPECT_FLOAT_EQ(y[0], 6.f) << build;
    Activate(true, y, 2);
    EXPECT_FLOAT_EQ(y[0], 6.f) << build;
    EXPECT_FLOAT_EQ(y[1], 0.f) << build;
    float t[1] = {0.5f};
    Activate(false, t, 1);
    EXPECT_NEAR(t[0], std::tanh(0.5), 1e-6) << build;
  }
  ASSERT_TRUE(UseIsa("auto").ok());
}

// AffineRows is Affine row by row, to the bit, in every build: sizes around the vector widths
// (whole vectors, a tail, both), a bias or none, row counts around its group of rows, rows apart
// by more than their width.
TEST(CellKernel, AffineRowsIsAffineOfEachRowBitForBit) {
  std::mt19937 rng(41);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  for (const std::string& build : Builds()) {
    ASSERT_TRUE(UseIsa(build).ok());
    for (int rows : {1, 2, 3, 4, 6, 8, 12, 16, 24, 40}) {
      for (int cols : {1, 2, 7, 32}) {
        for (int n : {1, 3, 4, 5, 10, 11}) {
          std::vector<float> w(static_cast<size_t>(rows) * cols), b(rows);
          for (float& v : w) v = normal(rng);
          for (float& v : b) v = normal(rng);
          const int ldx = cols + 3, ldy = rows + 5;
          std::vector<float> x(static_cast<size_t>(n) * ldx), y(static_cast<size_t>(n) * ldy, -1);
          for (float& v : x) v = normal(rng);
          for (const float* bias :
               {static_cast<const float*>(b.data()), static_cast<const float*>(nullptr)}) {
            AffineRows(w.data(), bias, rows, cols, n, x.data(), ldx, y.data(), ldy);
            for (int s = 0; s < n; ++s) {
              std::vector<float> one(rows);
              Affine(w.data(), bias, rows, cols, x.data() + s * ldx, one.data());
              ASSERT_EQ(std::memcmp(one.data(), y.data() + s * ldy, sizeof(float) * rows), 0)
                  << build << " rows " << rows << " cols " << cols << " n " << n << " row " << s;
              EXPECT_EQ(y[s * ldy + rows], -1.0f) << "wrote past the row";
            }
          }
        }
      }
    }
  }
  ASSERT_TRUE(UseIsa("auto").ok());
}

TEST(CellKernel, UseIsaNamesWhatIsWrong) {
  const Status unknown = UseIsa("sse9");
  EXPECT_EQ(unknown.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(unknown.message().find("sse9"), std::string::npos) << unknown.message();
  EXPECT_NE(unknown.message().find("generic, avx2+fma, auto"), std::string::npos);
  ASSERT_TRUE(UseIsa("auto").ok());
  const std::string best = Isa();
  EXPECT_TRUE(best == "generic" || best == "avx2+fma") << best;
}

}  // namespace
}  // namespace sed::kernel
