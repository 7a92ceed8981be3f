#include "metrics.h"

#include <gtest/gtest.h>

#include <cmath>

namespace sed::models {
namespace {

// Rows: SED right, engaged right, an exact tie on an engaged window (counted as SED under the tie
// rule sed, p >= threshold), engaged right.
TEST(Metrics, TieCountsAsSedAndBalancedAccuracyAveragesTheRecalls) {
  const auto logits = torch::tensor({0.f, 1.f, 1.f, 0.f, 2.f, 2.f, 3.f, 0.f}).reshape({4, 2});
  const auto y = torch::tensor({1, 0, 0, 0}, torch::kInt64);
  const Metrics m = Evaluate(logits, y, TieRule::kSed);
  EXPECT_DOUBLE_EQ(m.accuracy, 0.75);
  EXPECT_NEAR(m.balanced_accuracy, (2.0 / 3 + 1.0) / 2, 1e-12);
  const double e = std::exp(1.0);
  const double loss =
      (2 * (std::log(1 + e) - 1) + std::log(2.0) + (std::log(std::exp(3.0) + 1) - 3)) / 4;
  EXPECT_NEAR(m.loss, loss, 1e-6);
}

// The same rows under the tie rule engaged (Keras's argmax): the tie is right, and a tie on a SED
// window is wrong.
TEST(Metrics, TieCountsAsEngagedUnderTheEngagedRule) {
  const auto logits = torch::tensor({0.f, 1.f, 1.f, 0.f, 2.f, 2.f, 3.f, 0.f}).reshape({4, 2});
  EXPECT_DOUBLE_EQ(
      Evaluate(logits, torch::tensor({1, 0, 0, 0}, torch::kInt64), TieRule::kEngaged).accuracy,
      1.0);
  EXPECT_DOUBLE_EQ(
      Evaluate(logits, torch::tensor({1, 0, 1, 0}, torch::kInt64), TieRule::kEngaged).accuracy,
      0.75);
}

TEST(Metrics, OneClassOnlyAveragesTheRecallThatExists) {
  const auto logits = torch::tensor({1.f, 0.f, 0.f, 1.f}).reshape({2, 2});
  const auto y = torch::tensor({0, 0}, torch::kInt64);
  const Metrics m = Evaluate(logits, y, TieRule::kSed);
  EXPECT_DOUBLE_EQ(m.accuracy, 0.5);
  EXPECT_DOUBLE_EQ(m.balanced_accuracy, 0.5);
}

TEST(Metrics, EarlyStopScoreIsTheMetricToMaximise) {
  Metrics m;
  m.loss = 0.25;
  m.accuracy = 0.5;
  m.balanced_accuracy = 0.75;
  EXPECT_EQ(EarlyStopScore(m, "loss"), -0.25);
  EXPECT_EQ(EarlyStopScore(m, "balanced_accuracy"), 0.75);
  EXPECT_EQ(EarlyStopScore(m, "accuracy"), 0.5);
}

}  // namespace
}  // namespace sed::models
