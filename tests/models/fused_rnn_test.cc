#include "fused_rnn.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include "sedmon/dataset.h"
#include "sedmon/model.h"

namespace sed::models {
namespace {

// Absolute for values of order 1. The ReLU cells are unbounded: with inputs large enough to reach
// the flat parts their states and gradients grow to ~1e2, where one float32 rounding is ~1e-5, so
// the tolerance scales with the largest reference value when that exceeds 1.
constexpr double kForwardTol = 1e-6;
constexpr double kGradTol = 1e-5;

double Scale(const torch::Tensor& ref) { return std::max(1.0, ref.abs().max().item<double>()); }

std::vector<CellOptions> EveryCell() {
  std::vector<CellOptions> out;
  for (bool lstm : {true, false}) {
    for (bool relu : {true, false}) {
      for (bool hard : {false, true}) {
        for (bool reset_after : {true, false}) {
          if (lstm && !reset_after) continue;  // GRU only
          CellOptions c;
          c.lstm = lstm, c.relu = relu, c.hard_sigmoid = hard, c.reset_after = reset_after;
          out.push_back(c);
        }
      }
    }
  }
  return out;
}

std::string Name(const CellOptions& c, bool sequence, int64_t steps, double scale) {
  return std::string(c.lstm          ? "lstm"
                     : c.reset_after ? "gru(reset_after)"
                                     : "gru(reset_before)") +
         (c.relu ? " relu" : " tanh") + (c.hard_sigmoid ? " hard_sigmoid" : " sigmoid") +
         (sequence ? " sequence" : " last") + " T=" + std::to_string(steps) +
         " scale=" + std::to_string(scale);
}

double MaxAbsDiff(const torch::Tensor& a, const torch::Tensor& b) {
  return (a - b).abs().max().item<double>();
}

// Largest differences, absolute and divided by Scale(reference).
struct Diffs {
  double forward = 0, grad = 0, forward_rel = 0, grad_rel = 0;
};

// Runs the unfused layer and the fused node on the same leaves (loss = sum(out * r)) and returns
// the largest differences of the output and of the five gradients.
Diffs Compare(const CellOptions& cell, const torch::Tensor& x, const torch::Tensor& w_ih,
              const torch::Tensor& w_hh, const torch::Tensor& b_ih, const torch::Tensor& b_hh,
              bool sequence, const std::string& name) {
  CellOptions unfused = cell;
  unfused.fused = false;
  RecurrentLayer ref(unfused, w_ih.size(1), w_hh.size(1));
  {
    torch::NoGradGuard no_grad;
    ref.w_ih.copy_(w_ih), ref.w_hh.copy_(w_hh), ref.b_ih.copy_(b_ih), ref.b_hh.copy_(b_hh);
  }
  auto x_ref = x.clone().requires_grad_(true);
  auto out_ref = ref.forward(x_ref, sequence);

  std::vector<torch::Tensor> leaves = {x.clone(), w_ih.clone(), w_hh.clone(), b_ih.clone(),
                                       b_hh.clone()};
  for (auto& l : leaves) l.requires_grad_(true);
  auto out =
      FusedRecurrentForward(cell, leaves[0], leaves[1], leaves[2], leaves[3], leaves[4], sequence);
  EXPECT_EQ(out.sizes(), out_ref.sizes()) << name;
  if (out.sizes() != out_ref.sizes()) return {1e9, 1e9};

  auto r = torch::randn_like(out_ref);
  (out_ref * r).sum().backward();
  (out * r).sum().backward();
  Diffs d;
  d.forward = MaxAbsDiff(out, out_ref);
  d.forward_rel = d.forward / Scale(out_ref);
  EXPECT_LE(d.forward_rel, kForwardTol) << name << " max |out| " << Scale(out_ref);
  const std::vector<torch::Tensor> ref_grads = {x_ref.grad(), ref.w_ih.grad(), ref.w_hh.grad(),
                                                ref.b_ih.grad(), ref.b_hh.grad()};
  const char* names[] = {"x", "w_ih", "w_hh", "b_ih", "b_hh"};
  for (size_t i = 0; i < leaves.size(); ++i) {
    EXPECT_TRUE(leaves[i].grad().defined()) << name << " d" << names[i];
    if (!leaves[i].grad().defined()) continue;
    // The unfused layer never touches w_hh when T = 1: its gradient is undefined, i.e. zero.
    const auto ref_grad =
        ref_grads[i].defined() ? ref_grads[i] : torch::zeros_like(leaves[i].grad());
    const double g = MaxAbsDiff(leaves[i].grad(), ref_grad);
    EXPECT_LE(g / Scale(ref_grad), kGradTol)
        << name << " d" << names[i] << " max |grad| " << Scale(ref_grad);
    d.grad = std::max(d.grad, g);
    d.grad_rel = std::max(d.grad_rel, g / Scale(ref_grad));
  }
  return d;
}

// Every cell option, sequence or last step, T in {1, 3, 11}, at two input scales: scale 4 puts a
// large share of the gates past hard_sigmoid's +-2.5 and half the ReLUs at 0 (checked below).
TEST(FusedRnn, EqualsUnfusedInValueAndGradient) {
  torch::manual_seed(3);
  const int64_t n = 6, in = 7;
  Diffs worst[2];  // scale 1, scale 4
  for (const CellOptions& cell : EveryCell()) {
    for (bool sequence : {true, false}) {
      for (int64_t steps : {1, 3, 11}) {
        for (int64_t h : {2, 5}) {
          for (double scale : {1.0, 4.0}) {
            const int64_t g = cell.lstm ? 4 : 3;
            auto x = torch::randn({n, steps, in}) * scale;
            auto w_ih = torch::randn({g * h, in}) * 0.4;
            auto w_hh = torch::randn({g * h, h}) * 0.4;
            auto b_ih = torch::randn({g * h}) * 0.3, b_hh = torch::randn({g * h}) * 0.3;
            if (scale > 1.0) {
              auto pre = torch::matmul(x, w_ih.t()) + b_ih;
              EXPECT_GT((pre.abs() > 2.5).to(torch::kFloat).mean().item<double>(), 0.2);
              EXPECT_GT((pre < 0).to(torch::kFloat).mean().item<double>(), 0.3);
            }
            const std::string name = Name(cell, sequence, steps, scale) + " H=" + std::to_string(h);
            const Diffs d = Compare(cell, x, w_ih, w_hh, b_ih, b_hh, sequence, name);
            Diffs& w = worst[scale > 1.0];
            w.forward = std::max(w.forward, d.forward);
            w.grad = std::max(w.grad, d.grad);
            w.forward_rel = std::max(w.forward_rel, d.forward_rel);
            w.grad_rel = std::max(w.grad_rel, d.grad_rel);
          }
        }
      }
    }
  }
  for (int i = 0; i < 2; ++i) {
    std::printf(
        "fused vs unfused, input scale %d: max |dout| = %.3g (%.3g relative), max |dgrad| = %.3g "
        "(%.3g relative)\n",
        i ? 4 : 1, worst[i].forward, worst[i].forward_rel, worst[i].grad, worst[i].grad_rel);
  }
  // Order-1 inputs: the plain absolute bounds hold.
  EXPECT_LE(worst[0].forward, kForwardTol);
  EXPECT_LE(worst[0].grad, kGradTol);
}

// The kinks themselves: pre-activations exactly at hard_sigmoid's -2.5 and 2.5 (where torch's clamp
// still passes the gradient) and exactly 0 for ReLU (relu'(0) = 0), with no weight to round them.
TEST(FusedRnn, KinksTakeAutogradsSubgradient) {
  for (const CellOptions& base : EveryCell()) {
    CellOptions cell = base;
    cell.relu = true, cell.hard_sigmoid = true;
    const int64_t g = cell.lstm ? 4 : 3, h = 3;
    auto x = torch::zeros({2, 2, 1});
    auto w_ih = torch::zeros({g * h, 1}), w_hh = torch::zeros({g * h, h});
    const float kinks[] = {-2.5f, 2.5f, 0.f};
    auto b_ih = torch::empty({g * h});
    for (int64_t j = 0; j < g * h; ++j) b_ih[j] = kinks[j % 3];
    auto b_hh = torch::zeros({g * h});
    for (bool sequence : {true, false}) {
      Compare(cell, x, w_ih, w_hh, b_ih, b_hh, sequence, Name(cell, sequence, 2, 0) + " kinks");
    }
  }
}

// Only x's gradient is skipped when x needs none (layer 1's input); the parameters still get
// theirs.
TEST(FusedRnn, NoGradientForAnInputThatNeedsNone) {
  CellOptions cell;
  auto w_ih = torch::randn({4 * 3, 5}).requires_grad_(true);
  auto w_hh = torch::randn({4 * 3, 3}).requires_grad_(true);
  auto b_ih = torch::zeros({12}).requires_grad_(true), b_hh = torch::zeros({12});
  auto x = torch::randn({4, 3, 5});
  FusedRecurrentForward(cell, x, w_ih, w_hh, b_ih, b_hh, /*sequence=*/false).sum().backward();
  EXPECT_FALSE(x.grad().defined());
  EXPECT_TRUE(w_ih.grad().defined());
  EXPECT_TRUE(b_ih.grad().defined());
  EXPECT_FALSE(b_hh.grad().defined());
}

// A whole training run: the same seed gives the same loss curve with either implementation (the
// fused node draws no random numbers, so dropout masks and shuffling are shared).
TEST(FusedRnn, TrainingCurvesMatchTheUnfusedNet) {
  torch::manual_seed(5);
  const int64_t n = 640, steps = 5;
  auto x = torch::randn({n, steps, 96});
  auto y = (x.select(2, 0).mean(1) > 0.3).to(torch::kInt64);
  auto xv = torch::randn({128, steps, 96});
  auto yv = (xv.select(2, 0).mean(1) > 0.3).to(torch::kInt64);
  for (ModelKind kind : {ModelKind::kLstm, ModelKind::kGru}) {
    std::vector<std::vector<double>> curves;
    for (const char* impl : {"libtorch", "fused"}) {
      HyperParams hp;
      hp.rnn_impl = impl;
      hp.max_epochs = 3;
      hp.patience = 10;
      hp.threads = 1;
      if (kind == ModelKind::kGru) {  // the paper preset's cell
        hp.recurrent_activation = "hard_sigmoid";
        hp.gru_reset_after = false;
        hp.head = "dense";
      }
      auto m = Train(kind, hp, {x, y}, {xv, yv});
      ASSERT_TRUE(m.ok()) << m.status().ToString();
      std::vector<double> curve;
      for (const auto& e : m->history()["epochs"]) {
        curve.push_back(e["train_loss"].get<double>());
        curve.push_back(e["val_loss"].get<double>());
      }
      curves.push_back(curve);
    }
    ASSERT_EQ(curves[0].size(), 6u);
    ASSERT_EQ(curves[1].size(), 6u);
    for (size_t i = 0; i < 6; ++i) {
      EXPECT_NEAR(curves[1][i], curves[0][i], 1e-4) << ModelKindName(kind) << " value " << i;
    }
    std::printf("%s loss curve (train, val per epoch) libtorch vs fused:", ModelKindName(kind));
    for (size_t i = 0; i < 6; ++i) std::printf(" %.6f/%.6f", curves[0][i], curves[1][i]);
    std::printf("\n");
  }
}

}  // namespace
}  // namespace sed::models
