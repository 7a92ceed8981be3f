#include "sedmon/model.h"

#include <gtest/gtest.h>

#include "networks.h"
#include "sedmon/dataset.h"

namespace sed::models {
namespace {

// Windows whose label is visible only across steps: every step is N(0, 1), and the label says
// whether feature 0 rose from the first to the last step. Balanced classes.
Dataset RisingPattern(int64_t n, int64_t steps, int64_t features, uint64_t seed) {
  torch::manual_seed(seed);
  auto x = torch::randn({n, steps, features});
  auto y = x.select(2, 0).select(1, steps - 1).gt(x.select(2, 0).select(1, 0)).to(torch::kInt64);
  return {x, y};
}

double Accuracy(const TrainedModel& m, const Dataset& d) {
  return m.Logits(d.x).argmax(1).eq(d.y).to(torch::kFloat64).mean().item<double>();
}

std::vector<torch::Tensor> Weights(const TrainedModel& m) {
  std::vector<torch::Tensor> out;
  for (auto& [name, t] : m.NamedParameters()) out.push_back(t);
  return out;
}

TEST(Dataset, RejectsBadInput) {
  Dataset d{torch::zeros({4, 2, 3}), torch::zeros({4}, torch::kInt64)};
  EXPECT_TRUE(ValidateDataset(d, "train").ok());
  Dataset nan = d;
  nan.x = d.x.clone();
  nan.x[1][0][2] = NAN;
  auto s = ValidateDataset(nan, "train");
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find("NaN"), std::string::npos);
  Dataset label{d.x, torch::full({4}, 2, torch::kInt64)};
  EXPECT_FALSE(ValidateDataset(label, "train").ok());
  Dataset shape{torch::zeros({4, 3}), d.y};
  EXPECT_FALSE(ValidateDataset(shape, "train").ok());
  Dataset dtype{d.x.to(torch::kFloat64), d.y};
  EXPECT_FALSE(ValidateDataset(dtype, "train").ok());
  auto train = Train(ModelKind::kLstm, HyperParams(), nan, d);
  ASSERT_FALSE(train.ok());
  EXPECT_NE(train.status().message().find("training set"), std::string::npos);
}

TEST(ClassWeights, Balanced) {
  auto w = BalancedClassWeights(torch::tensor({0, 0, 0, 1}, torch::kInt64));
  EXPECT_NEAR(w[0].item<double>(), 4.0 / 6.0, 1e-6);
  EXPECT_NEAR(w[1].item<double>(), 2.0, 1e-6);
}

// Newton's method on scikit-learn's objective, float64, explicit Hessian.
std::pair<torch::Tensor, double> NewtonLogReg(const torch::Tensor& x, const torch::Tensor& y,
                                              double c) {
  const int64_t n = x.size(0), d = x.size(1);
  auto xa = torch::cat({x, torch::ones({n, 1}, torch::kFloat64)}, 1);
  auto sw = BalancedClassWeights(y).to(torch::kFloat64).index_select(0, y) * c;
  auto yd = y.to(torch::kFloat64);
  auto reg = torch::eye(d + 1, torch::kFloat64);
  reg[d][d] = 0;  // intercept not penalised
  auto theta = torch::zeros({d + 1}, torch::kFloat64);
  for (int it = 0; it < 50; ++it) {
    auto p = torch::sigmoid(xa.mv(theta));
    auto g = xa.t().mv(sw * (p - yd)) + reg.mv(theta);
    auto h = xa.t().mm(xa * (sw * p * (1 - p)).unsqueeze(1)) + reg;
    theta = theta - torch::linalg_solve(h, g);
  }
  return {theta, 0};
}

TEST(LogReg, ReachesTheOptimumOfScikitLearnsObjective) {
  torch::manual_seed(11);
  const int64_t n = 300;
  auto x = torch::randn({n, 2, 3});
  auto score =
      x.select(1, 0).select(1, 0) - 0.5 * x.select(1, 1).select(1, 2) + 0.3 * torch::randn({n});
  auto y = score.gt(0.8).to(torch::kInt64);  // imbalanced: class weights matter
  HyperParams hp;
  hp.lbfgs_tol = 1e-8;
  auto m = Train(ModelKind::kLogReg, hp, {x, y}, {});
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  const auto& h = m->history();
  EXPECT_TRUE(h["converged"].get<bool>()) << h.dump();
  EXPECT_LT(h["grad_max_abs"].get<double>(), 1e-8);
  EXPECT_GT(h["iterations"].get<int>(), 0);
  auto [theta, unused] = NewtonLogReg(x.reshape({n, 6}).to(torch::kFloat64), y, 1.0);
  auto w = m->NamedParameters();
  ASSERT_EQ(w[0].first, "lr_w");
  EXPECT_LT((w[0].second.to(torch::kFloat64) - theta.slice(0, 0, 6)).abs().max().item<double>(),
            1e-5);
  EXPECT_NEAR(w[1].second.item<double>(), theta[6].item<double>(), 1e-5);
  // C scales the data term: a tiny C drives the weights (not the intercept) to zero.
  hp.lr_c = 1e-6;
  auto weak = Train(ModelKind::kLogReg, hp, {x, y}, {});
  ASSERT_TRUE(weak.ok());
  EXPECT_LT(weak->NamedParameters()[0].second.abs().max().item<double>(), 1e-4);
}

TEST(Recurrent, LstmAndGruLearnAPatternOnlyVisibleAcrossSteps) {
  auto train = RisingPattern(3000, 5, 4, 1), val = RisingPattern(500, 5, 4, 2),
       test = RisingPattern(1000, 5, 4, 3);
  HyperParams hp;
  hp.learning_rate = 5e-3;
  hp.max_epochs = 15;
  hp.threads = 1;
  hp.patience = 5;
  for (ModelKind k : {ModelKind::kLstm, ModelKind::kGru}) {
    auto m = Train(k, hp, train, val);
    ASSERT_TRUE(m.ok()) << m.status().ToString();
    EXPECT_GT(Accuracy(*m, test), 0.85) << ModelKindName(k) << " " << m->history().dump();
  }
}

TEST(Training, EarlyStoppingRestoresTheBestWeights) {
  auto train = RisingPattern(400, 3, 4, 5), val = RisingPattern(200, 3, 4, 6);
  HyperParams hp;
  hp.learning_rate = 3e-2;  // noisy on purpose: validation accuracy goes up and down
  hp.max_epochs = 40;
  hp.patience = 3;
  std::vector<EpochReport> reports;
  auto m =
      Train(ModelKind::kDnn, hp, train, val, [&](const EpochReport& r) { reports.push_back(r); });
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  const auto& h = m->history();
  const int best = h["best_epoch"], stopped = h["stopped_epoch"];
  ASSERT_EQ(static_cast<int>(reports.size()), stopped);
  EXPECT_TRUE(h["restored_best_weights"].get<bool>());
  if (stopped < hp.max_epochs) {
    EXPECT_EQ(stopped - best, hp.patience);
  }
  EXPECT_DOUBLE_EQ(Accuracy(*m, val), reports[best - 1].val_accuracy);
  for (const auto& r : reports) EXPECT_LE(r.val_accuracy, reports[best - 1].val_accuracy);
}

// Keras's EarlyStopping(monitor='val_acc') with patience 0 and no restoring (`--protocol paper`):
// training stops at the first epoch that does not improve on the previous one and keeps its
// weights.
TEST(Training, KerasEarlyStoppingStopsAtTheFirstDecreaseAndKeepsThatEpoch) {
  auto train = RisingPattern(400, 3, 4, 5), val = RisingPattern(200, 3, 4, 6);
  HyperParams hp;
  hp.learning_rate = 3e-2;
  hp.max_epochs = 40;
  hp.patience = 0;
  hp.restore_best_weights = false;
  std::vector<EpochReport> reports;
  auto m =
      Train(ModelKind::kDnn, hp, train, val, [&](const EpochReport& r) { reports.push_back(r); });
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  const auto& h = m->history();
  const int stopped = h["stopped_epoch"];
  ASSERT_EQ(static_cast<int>(reports.size()), stopped);
  ASSERT_LT(stopped, hp.max_epochs) << "the noisy schedule must stop early for this test to see it";
  EXPECT_FALSE(h["restored_best_weights"].get<bool>());
  EXPECT_EQ(h["kept_epoch"].get<int>(), stopped);
  for (int e = 1; e < stopped - 1; ++e) {
    EXPECT_GT(reports[e].val_accuracy, reports[e - 1].val_accuracy) << "epoch " << e + 1;
  }
  EXPECT_LE(reports[stopped - 1].val_accuracy, reports[stopped - 2].val_accuracy);
  // The kept weights are the stopped epoch's, not the best one's.
  EXPECT_DOUBLE_EQ(Accuracy(*m, val), reports[stopped - 1].val_accuracy);
}

TEST(Training, SameSeedSameWeightsOtherSeedOtherWeights) {
  auto train = RisingPattern(300, 3, 4, 7), val = RisingPattern(100, 3, 4, 8);
  HyperParams hp;
  hp.max_epochs = 3;
  for (ModelKind k : {ModelKind::kDnn, ModelKind::kGru, ModelKind::kLstm}) {
    auto a = Train(k, hp, train, val), b = Train(k, hp, train, val);
    ASSERT_TRUE(a.ok() && b.ok());
    auto wa = Weights(*a), wb = Weights(*b);
    for (size_t i = 0; i < wa.size(); ++i)
      EXPECT_TRUE(torch::equal(wa[i], wb[i])) << ModelKindName(k);
    hp.seed = 2;
    auto c = Train(k, hp, train, val);
    hp.seed = 1;
    ASSERT_TRUE(c.ok());
    EXPECT_FALSE(torch::equal(Weights(*c)[0], wa[0]));
  }
}

// --rnn-bias single (Keras 2.2's one bias vector): b_hh stays 0 through training, in both
// implementations of the recurrent layer, while b_ih learns; double trains both.
TEST(Training, SingleRnnBiasHoldsTheRecurrentBiasAtZero) {
  auto train = RisingPattern(300, 3, 4, 7), val = RisingPattern(100, 3, 4, 8);
  HyperParams hp;
  hp.max_epochs = 2;
  hp.threads = 1;
  hp.gru_reset_after = false;
  for (const char* impl : {"fused", "libtorch"}) {
    for (ModelKind k : {ModelKind::kGru, ModelKind::kLstm}) {
      for (const char* bias : {"single", "double"}) {
        hp.rnn_impl = impl;
        hp.rnn_bias = bias;
        auto m = Train(k, hp, train, val);
        ASSERT_TRUE(m.ok()) << m.status().ToString();
        for (auto& [name, t] : m->NamedParameters()) {
          const double largest = t.abs().max().item<double>();
          const std::string what = std::string(impl) + " " + ModelKindName(k) + " " + bias;
          if (name.find("b_hh") != std::string::npos) {
            if (hp.rnn_bias == "single") {
              EXPECT_EQ(largest, 0.0) << what << " " << name;
            } else {
              EXPECT_GT(largest, 0.0) << what << " " << name;
            }
          }
          if (name.find("b_ih") != std::string::npos) {
            EXPECT_GT(largest, 0.0) << what << " " << name;
          }
        }
      }
    }
  }
  // Keras's reset_after GRU has two biases: single names no Keras layer there.
  hp.rnn_bias = "single";
  hp.gru_reset_after = true;
  auto gru = Train(ModelKind::kGru, hp, train, val);
  ASSERT_FALSE(gru.ok());
  EXPECT_NE(gru.status().message().find("gru_reset_after"), std::string::npos);
  EXPECT_TRUE(Train(ModelKind::kLstm, hp, train, val).ok());  // the LSTM has no reset gate
}

TEST(Calibration, FitTemperatureRecoversTheTrueScale) {
  auto m = TrainedModel::Create(ModelKind::kLogReg, HyperParams(), 1, 1);
  ASSERT_TRUE(m.ok());
  {
    torch::NoGradGuard g;
    for (auto& p : m->net().named_parameters()) p.value().fill_(p.key() == "lr_w" ? 1.0 : 0.0);
  }
  torch::manual_seed(9);
  auto x = 3 * torch::randn({40000, 1, 1});
  auto y = torch::bernoulli(torch::sigmoid(x.flatten() / 2.5)).to(torch::kInt64);
  auto t = FitTemperature(*m, {x, y});
  ASSERT_TRUE(t.ok()) << t.status().ToString();
  EXPECT_NEAR(*t, 2.5, 0.15);
  m->set_temperature(*t);
  EXPECT_NEAR(m->PredictProba(torch::ones({1, 1, 1}) * 2.5)[0].item<double>(), 0.7311, 0.01);
}

TEST(Calibration, FitPlattRecoversScaleAndShiftAndKeepsDecisions) {
  auto m = TrainedModel::Create(ModelKind::kLogReg, HyperParams(), 1, 1);
  ASSERT_TRUE(m.ok());
  {
    torch::NoGradGuard g;
    for (auto& p : m->net().named_parameters()) p.value().fill_(p.key() == "lr_w" ? 1.0 : 0.0);
  }
  torch::manual_seed(10);
  // Scores shifted towards SED, as class weighting leaves them: true p = sigmoid(0.5 z - 2).
  auto x = 3 * torch::randn({40000, 1, 1});
  auto y = torch::bernoulli(torch::sigmoid(x.flatten() * 0.5 - 2.0)).to(torch::kInt64);
  auto platt = FitPlatt(*m, {x, y});
  ASSERT_TRUE(platt.ok()) << platt.status().ToString();
  EXPECT_NEAR(platt->a, 0.5, 0.05);
  EXPECT_NEAR(platt->b, -2.0, 0.1);
  m->set_platt(platt->a, platt->b);
  // The decision threshold is where the raw scores tie (z = 0): no decision changes.
  const double thr = m->decision_threshold();
  EXPECT_NEAR(thr, 1.0 / (1.0 + std::exp(2.0)), 0.02);
  EXPECT_GE(m->PredictProba(torch::full({1, 1, 1}, 1e-3))[0].item<double>(), thr);
  EXPECT_LT(m->PredictProba(torch::full({1, 1, 1}, -1e-3))[0].item<double>(), thr);
  // Scores that rank the classes the wrong way cannot be calibrated: an error, not a silent flip.
  auto inverted = torch::bernoulli(torch::sigmoid(-x.flatten())).to(torch::kInt64);
  EXPECT_EQ(FitPlatt(*m, {x, inverted}).status().code(), StatusCode::kFailedPrecondition);
}

TEST(TrainedModel, BadShapeIsAStatus) {
  auto m = TrainedModel::Create(ModelKind::kLstm, HyperParams(), 3, 96);
  ASSERT_TRUE(m.ok());
  EXPECT_FALSE(m->TryPredictProba(torch::zeros({2, 4, 96})).ok());
  auto p = m->TryPredictProba(torch::zeros({2, 3, 96}));
  ASSERT_TRUE(p.ok());
  EXPECT_EQ(p->sizes(), (std::vector<int64_t>{2}));
}

}  // namespace
}  // namespace sed::models
