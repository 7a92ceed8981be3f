#include "sedmon/metrics.h"

#include <gtest/gtest.h>

#include <cmath>

namespace sed {
namespace {

TEST(MetricsTest, AucMatchesHandComputedExample) {
  // The scikit-learn documentation's example: 3 of the 4 positive-negative pairs are ordered.
  EXPECT_DOUBLE_EQ(RocAuc({0.1f, 0.4f, 0.35f, 0.8f}, {0, 0, 1, 1}), 0.75);
  EXPECT_DOUBLE_EQ(RocAuc({0.5f, 0.5f}, {0, 1}), 0.5);  // a tie counts half
  EXPECT_DOUBLE_EQ(RocAuc({0.9f, 0.1f, 0.2f}, {1, 0, 0}), 1.0);
  EXPECT_TRUE(std::isnan(RocAuc({0.1f, 0.2f}, {1, 1})));
}

TEST(MetricsTest, RocCurveGoesFromOriginToOne) {
  auto roc = RocCurve({0.1f, 0.4f, 0.35f, 0.8f}, {0, 0, 1, 1});
  ASSERT_EQ(roc.size(), 5u);
  EXPECT_DOUBLE_EQ(roc.front().fpr, 0);
  EXPECT_DOUBLE_EQ(roc.back().fpr, 1);
  EXPECT_DOUBLE_EQ(roc.back().tpr, 1);
  EXPECT_DOUBLE_EQ(roc[1].tpr, 0.5);  // 0.8 is a positive
  EXPECT_DOUBLE_EQ(roc[2].fpr, 0.5);  // 0.4 is a negative
}

TEST(MetricsTest, MacroF1AndAccuracyByHand) {
  Confusion c;
  c.tp = 2;
  c.fp = 1;
  c.fn = 1;
  c.tn = 4;
  EXPECT_DOUBLE_EQ(c.Accuracy(), 6.0 / 8.0);
  // F1(SED) = 2*2/(4+1+1) = 2/3; F1(engaged) = 2*4/(8+1+1) = 0.8.
  EXPECT_NEAR(c.MacroF1(), 0.5 * (2.0 / 3.0 + 0.8), 1e-12);
  EXPECT_NEAR(c.BalancedAccuracy(), 0.5 * (2.0 / 3.0 + 4.0 / 5.0), 1e-12);
}

TEST(MetricsTest, ConfusionAtThreshold) {
  Confusion c = ConfusionAt({0.2f, 0.5f, 0.7f, 0.4f}, {0, 0, 1, 1}, 0.5, TieRule::kSed);
  EXPECT_EQ(c.tn, 1);
  EXPECT_EQ(c.fp, 1);  // 0.5 >= threshold counts as SED
  EXPECT_EQ(c.tp, 1);
  EXPECT_EQ(c.fn, 1);
  // Under the engaged rule the window at the threshold is engaged (right here), nothing else moves.
  c = ConfusionAt({0.2f, 0.5f, 0.7f, 0.4f}, {0, 0, 1, 1}, 0.5, TieRule::kEngaged);
  EXPECT_EQ(c.tn, 2);
  EXPECT_EQ(c.fp, 0);
  EXPECT_EQ(c.tp, 1);
  EXPECT_EQ(c.fn, 1);
}

TEST(MetricsTest, BalancedEvaluationDrawsAsManyMajorityAsMinority) {
  // 2 SED, 6 engaged; the predictor is right on every SED and on 3 of 6 engaged windows.
  std::vector<float> p = {0.9f, 0.8f, 0.1f, 0.2f, 0.3f, 0.7f, 0.6f, 0.9f};
  std::vector<int8_t> y = {1, 1, 0, 0, 0, 0, 0, 0};
  BalancedResult r = BalancedEvaluation(p, y, 0.5, TieRule::kSed, /*draws=*/2000, /*seed=*/1);
  EXPECT_EQ(r.per_class, 2);
  EXPECT_NEAR(r.confusion.tp + r.confusion.fn, 2.0, 1e-9);
  EXPECT_NEAR(r.confusion.tn + r.confusion.fp, 2.0, 1e-9);
  // Expected engaged recall is 3/6, so the expected accuracy is (2 + 1) / 4.
  EXPECT_NEAR(r.accuracy, 0.75, 0.02);
  EXPECT_NEAR(r.confusion.tn, 1.0, 0.05);
  // With classes already balanced every draw is the whole set.
  BalancedResult same =
      BalancedEvaluation({0.9f, 0.1f, 0.6f, 0.4f}, {1, 0, 0, 1}, 0.5, TieRule::kSed, 5, 3);
  EXPECT_DOUBLE_EQ(same.accuracy, 0.5);
  // Same seed, same result.
  EXPECT_EQ(BalancedEvaluation(p, y, 0.5, TieRule::kSed, 7, 9).accuracy,
            BalancedEvaluation(p, y, 0.5, TieRule::kSed, 7, 9).accuracy);
}

TEST(MetricsTest, ExpectedCalibrationErrorByHand) {
  Reliability r = ReliabilityDiagram({0.05f, 0.05f, 0.95f, 0.95f}, {0, 1, 1, 1}, 10);
  EXPECT_EQ(r.bins[0].count, 2);
  EXPECT_NEAR(r.bins[0].frac_positive, 0.5, 1e-12);
  EXPECT_NEAR(r.ece, 0.5 * 0.45 + 0.5 * 0.05, 1e-6);
  EXPECT_EQ(ReliabilityDiagram({1.0f}, {1}, 10).bins[9].count, 1);  // p = 1 falls in the last bin
}

}  // namespace
}  // namespace sed
