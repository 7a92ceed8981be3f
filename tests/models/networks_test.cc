#include "models/networks.h"

#include <gtest/gtest.h>

namespace sed::models {
namespace {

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
}

// With tanh our cells are exactly torch.nn.LSTM / torch.nn.GRU: this pins the gate order and the
// equations; the ReLU variant differs only in `act`.
void ExpectMatchesTorch(bool lstm) {
  torch::manual_seed(3);
  RecurrentLayer ours(lstm, /*input_size=*/6, /*hidden=*/5, /*relu=*/false);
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
  RecurrentLayer l(true, 3, 2, /*relu=*/true);
  auto x = torch::randn({1, 1, 3});
  auto g = torch::addmm(l.b_ih + l.b_hh, x[0], l.w_ih.t())[0];
  auto sig = [](torch::Tensor v) { return torch::sigmoid(v); };
  auto i = sig(g.slice(0, 0, 2)), gg = torch::relu(g.slice(0, 4, 6)), o = sig(g.slice(0, 6, 8));
  auto c = i * gg;
  auto h = o * torch::relu(c);
  EXPECT_LT((l.forward(x, false)[0] - h).abs().max().item<double>(), 1e-6);
}

TEST(RecurrentLayer, KerasLikeInit) {
  torch::manual_seed(5);
  RecurrentLayer l(true, 96, 32, true);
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
