#include "networks.h"

#include <gtest/gtest.h>

namespace sed::models {
namespace {

CellOptions Cell(bool lstm, bool relu) {
  CellOptions c;
  c.lstm = lstm;
  c.relu = relu;
  return c;
}

std::vector<std::string> Names(SedNet& net) {
  std::vector<std::string> out;
  for (auto& p : net.named_parameters()) out.push_back(p.key());
  return out;
}

TEST(Networks, ShapesForEveryKindAndWindow) {
  HyperParams hp;
  for (ModelKind k : {ModelKind::kLogReg, ModelKind::kDnn, ModelKind::kGru, ModelKind::kLstm}) {
    for (int t : {1, 3, 11}) {
      auto net = MakeNet(k, hp, t, 96);
      auto out = net->forward(torch::randn({5, t, 96}));
      EXPECT_EQ(out.sizes(), (std::vector<int64_t>{5, 2})) << ModelKindName(k) << " T=" << t;
    }
  }
}

TEST(Networks, ParameterNamesAreTheDocumentedOnes) {
  HyperParams hp;
  EXPECT_EQ(Names(*MakeNet(ModelKind::kLogReg, hp, 3, 96)),
            (std::vector<std::string>{"lr_w", "lr_b"}));
  EXPECT_EQ(Names(*MakeNet(ModelKind::kDnn, hp, 3, 96)),
            (std::vector<std::string>{"l1_w", "l1_b", "l2_w", "l2_b"}));
  const std::vector<std::string> rnn = {"l1.w_ih", "l1.w_hh", "l1.b_ih", "l1.b_hh",
                                        "l2.w_ih", "l2.w_hh", "l2.b_ih", "l2.b_hh"};
  EXPECT_EQ(Names(*MakeNet(ModelKind::kLstm, hp, 3, 96)), rnn);
  hp.hidden2 = 4;
  auto gru = Names(*MakeNet(ModelKind::kGru, hp, 3, 96));
  EXPECT_EQ(gru.size(), 10u);
  EXPECT_EQ(gru[0], "out_w");  // module's own parameters come first
  hp.hidden2 = 2;
  hp.head = "dense";  // a Dense(2) after the 2-unit layer
  auto dense = Names(*MakeNet(ModelKind::kLstm, hp, 3, 96));
  ASSERT_EQ(dense.size(), 10u);
  EXPECT_EQ(dense[1], "out_b");
}

// Every dropout placement trains (changes outputs in train mode) and vanishes in eval mode.
TEST(Networks, DropoutPlacementsOnlyActInTraining) {
  for (const char* at : {"between", "after_each", "inputs"}) {
    for (ModelKind k : {ModelKind::kDnn, ModelKind::kGru, ModelKind::kLstm}) {
      HyperParams hp;
      hp.dropout_at = at;
      hp.dropout = 0.5;
      hp.activation = "tanh";  // no dead ReLUs: every placement must move the output
      torch::manual_seed(9);
      auto net = MakeNet(k, hp, 4, 96);
      auto x = torch::randn({8, 4, 96});
      net->eval();
      auto a = net->forward(x), b = net->forward(x);
      EXPECT_TRUE(torch::equal(a, b)) << at << " " << ModelKindName(k);
      net->train();
      EXPECT_GT((net->forward(x) - a).abs().max().item<double>(), 1e-6)
          << at << " " << ModelKindName(k);
    }
  }
}

// With tanh our cells are exactly torch.nn.LSTM / torch.nn.GRU: this pins the gate order and the
// equations; the ReLU variant differs only in `act`.
void ExpectMatchesTorch(bool lstm) {
  torch::manual_seed(3);
  RecurrentLayer ours(Cell(lstm, /*relu=*/false), /*input_size=*/6, /*hidden=*/5);
  torch::nn::LSTM torch_lstm(torch::nn::LSTMOptions(6, 5).batch_first(true));
  torch::nn::GRU torch_gru(torch::nn::GRUOptions(6, 5).batch_first(true));
  torch::nn::Module& theirs = lstm ? static_cast<torch::nn::Module&>(*torch_lstm) : *torch_gru;
  {
    torch::NoGradGuard g;
    for (auto* p : {&ours.b_ih, &ours.b_hh}) p->normal_();
    auto params = theirs.named_parameters();
    params["weight_ih_l0"].copy_(ours.w_ih);
    params["weight_hh_l0"].copy_(ours.w_hh);
    params["bias_ih_l0"].copy_(ours.b_ih);
    params["bias_hh_l0"].copy_(ours.b_hh);
  }
  auto x = torch::randn({4, 7, 6});
  auto seq = ours.forward(x, true);
  auto ref = lstm ? std::get<0>(torch_lstm->forward(x)) : std::get<0>(torch_gru->forward(x));
  EXPECT_LT((seq - ref).abs().max().item<double>(), 1e-6);
  auto last = ours.forward(x, false);
  EXPECT_LT((last - ref.select(1, 6)).abs().max().item<double>(), 1e-6);
}

TEST(RecurrentLayer, TanhLstmEqualsTorchLstm) { ExpectMatchesTorch(true); }
TEST(RecurrentLayer, TanhGruEqualsTorchGru) { ExpectMatchesTorch(false); }

TEST(RecurrentLayer, ReluLstmOneStepByHand) {
  torch::manual_seed(4);
  RecurrentLayer l(Cell(true, /*relu=*/true), 3, 2);
  auto x = torch::randn({1, 1, 3});
  auto g = torch::addmm(l.b_ih + l.b_hh, x[0], l.w_ih.t())[0];
  auto sig = [](torch::Tensor v) { return torch::sigmoid(v); };
  auto i = sig(g.slice(0, 0, 2)), gg = torch::relu(g.slice(0, 4, 6)), o = sig(g.slice(0, 6, 8));
  auto c = i * gg;
  auto h = o * torch::relu(c);
  EXPECT_LT((l.forward(x, false)[0] - h).abs().max().item<double>(), 1e-6);
}

// Keras 2.2's hard_sigmoid gates: clip(0.2 x + 0.5, 0, 1).
TEST(RecurrentLayer, HardSigmoidLstmOneStepByHand) {
  torch::manual_seed(6);
  CellOptions cell = Cell(true, true);
  cell.hard_sigmoid = true;
  RecurrentLayer l(cell, 3, 2);
  auto x = torch::randn({1, 1, 3}) * 4;  // reach the clipped parts
  auto g = torch::addmm(l.b_ih + l.b_hh, x[0], l.w_ih.t())[0];
  auto hs = [](torch::Tensor v) { return torch::clamp(0.2 * v + 0.5, 0, 1); };
  auto i = hs(g.slice(0, 0, 2)), gg = torch::relu(g.slice(0, 4, 6)), o = hs(g.slice(0, 6, 8));
  auto h = o * torch::relu(i * gg);
  EXPECT_LT((l.forward(x, false)[0] - h).abs().max().item<double>(), 1e-6);
}

// Keras 2.2's GRU (reset_after=False) applies r to h before W_hn: two steps by hand.
TEST(RecurrentLayer, GruResetBeforeTwoStepsByHand) {
  torch::manual_seed(7);
  CellOptions cell = Cell(false, /*relu=*/false);
  cell.reset_after = false;
  RecurrentLayer l(cell, 3, 2);
  {
    torch::NoGradGuard g;
    l.b_ih.normal_();
    l.b_hh.normal_();
  }
  auto x = torch::randn({1, 2, 3});
  auto h = torch::zeros({2});
  for (int t = 0; t < 2; ++t) {
    auto gx = torch::mv(l.w_ih, x[0][t]) + l.b_ih;
    auto w = l.w_hh, b = l.b_hh;
    auto r = torch::sigmoid(gx.slice(0, 0, 2) + torch::mv(w.slice(0, 0, 2), h) + b.slice(0, 0, 2));
    auto z = torch::sigmoid(gx.slice(0, 2, 4) + torch::mv(w.slice(0, 2, 4), h) + b.slice(0, 2, 4));
    auto n = torch::tanh(gx.slice(0, 4, 6) + torch::mv(w.slice(0, 4, 6), r * h) + b.slice(0, 4, 6));
    h = (1 - z) * n + z * h;
  }
  EXPECT_LT((l.forward(x, false)[0] - h).abs().max().item<double>(), 1e-6);
  // and it differs from reset_after (the two readings are not the same function)
  RecurrentLayer after(Cell(false, false), 3, 2);
  {
    torch::NoGradGuard g;
    for (auto& p : after.named_parameters()) p.value().copy_(l.named_parameters()[p.key()]);
  }
  EXPECT_GT((after.forward(x, false)[0] - h).abs().max().item<double>(), 1e-6);
}

TEST(RecurrentLayer, KerasLikeInit) {
  torch::manual_seed(5);
  RecurrentLayer l(Cell(true, true), 96, 32);
  auto wtw = torch::mm(l.w_hh.t(), l.w_hh);  // [4H, H] with orthonormal columns
  EXPECT_LT((wtw - torch::eye(32)).abs().max().item<double>(), 1e-5);
  EXPECT_TRUE(torch::equal(l.b_ih.slice(0, 32, 64), torch::ones({32})));  // forget gate
  EXPECT_EQ(l.b_ih.slice(0, 0, 32).abs().sum().item<double>(), 0.0);
  EXPECT_EQ(l.b_hh.abs().sum().item<double>(), 0.0);
  const double limit = std::sqrt(6.0 / (96 + 128));
  EXPECT_LE(l.w_ih.abs().max().item<double>(), limit);
}

}  // namespace
}  // namespace sed::models
