#include "sedmon/bootstrap.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "sedmon/metrics.h"

namespace sed {
namespace {

// 20 interactions of 50 windows; scorer 0 is informative only on the first half of them, scorer 1
// is scorer 0 plus noise, scorer 2 a copy of scorer 0.
ScoredWindows MakeWindows() {
  ScoredWindows w;
  w.score.resize(3);
  w.decision.resize(3);
  std::mt19937_64 rng(7);
  std::normal_distribution<double> noise(0.0, 1.0);
  for (int g = 0; g < 20; ++g) {
    for (int k = 0; k < 50; ++k) {
      const int8_t y = (k % 5 == 0) ? 1 : 0;
      const double signal = g < 10 ? 1.5 * y : 0.0;
      const float s0 = static_cast<float>(signal + noise(rng));
      const float s1 = static_cast<float>(s0 + 2.0 * noise(rng));
      w.group.push_back(100 + g);
      w.y.push_back(y);
      for (int s = 0; s < 3; ++s) {
        const float p = s == 1 ? s1 : s0;
        w.score[s].push_back(p);
        w.decision[s].push_back(p >= 0.75f);
      }
    }
  }
  return w;
}

TEST(BootstrapTest, EstimatesAreThePooledMetrics) {
  const ScoredWindows w = MakeWindows();
  const BootstrapResult r = BootstrapIntervals(w, /*reference=*/1, /*resamples=*/200, /*seed=*/3);
  std::vector<float> d(w.y.size());
  for (size_t i = 0; i < d.size(); ++i) d[i] = w.decision[0][i];
  const Confusion c = ConfusionAt(d, w.y, 0.5, TieRule::kSed);
  EXPECT_NEAR(r.metrics[0][kAuc].estimate, RocAuc(w.score[0], w.y), 1e-12);
  EXPECT_NEAR(r.metrics[0][kBalancedAccuracy].estimate, c.BalancedAccuracy(), 1e-12);
  // F1 with the engaged windows weighted down to as many as the SED ones (4 engaged per SED).
  Confusion balanced = c;
  balanced.tn /= 4;
  balanced.fp /= 4;
  EXPECT_NEAR(r.metrics[0][kF1].estimate, balanced.MacroF1(), 1e-12);
  const std::vector<double> ones(w.y.size(), 1.0);
  EXPECT_NEAR(WeightedMetrics(w, 0, ones)[kAuc], RocAuc(w.score[0], w.y), 1e-12);
  for (int m = 0; m < kNumBootstrapMetrics; ++m) {
    EXPECT_LE(r.metrics[0][m].lo, r.metrics[0][m].estimate) << m;
    EXPECT_GE(r.metrics[0][m].hi, r.metrics[0][m].estimate) << m;
  }
}

// Resampled by interaction, a weight per window: the fast per-resample pass must agree with the
// plain weighted formulas.
TEST(BootstrapTest, WeightsCountAWindowAsOftenAsItsInteractionWasDrawn) {
  const ScoredWindows w = MakeWindows();
  std::vector<double> weight(w.y.size());
  for (size_t i = 0; i < w.y.size(); ++i) weight[i] = (w.group[i] % 3);  // 0, 1 or 2 copies
  // Duplicate the windows explicitly and compare.
  ScoredWindows dup;
  dup.score.resize(1);
  dup.decision.resize(1);
  for (size_t i = 0; i < w.y.size(); ++i) {
    for (int c = 0; c < static_cast<int>(weight[i]); ++c) {
      dup.group.push_back(w.group[i]);
      dup.y.push_back(w.y[i]);
      dup.score[0].push_back(w.score[0][i]);
      dup.decision[0].push_back(w.decision[0][i]);
    }
  }
  const auto a = WeightedMetrics(w, 0, weight);
  const auto b = WeightedMetrics(dup, 0, std::vector<double>(dup.y.size(), 1.0));
  for (int m = 0; m < kNumBootstrapMetrics; ++m) EXPECT_NEAR(a[m], b[m], 1e-12) << m;
}

TEST(BootstrapTest, PairedDifferencesAndDeterminism) {
  const ScoredWindows w = MakeWindows();
  const BootstrapResult r = BootstrapIntervals(w, /*reference=*/1, 300, 5);
  // A scorer against itself: exactly zero in every resample.
  EXPECT_EQ(r.difference[1][kAuc].lo, 0.0);
  EXPECT_EQ(r.difference[1][kAuc].hi, 0.0);
  // A copy of scorer 0 differs from scorer 1 exactly as scorer 0 does: the resamples are shared.
  EXPECT_EQ(r.difference[2][kAuc].lo, r.difference[0][kAuc].lo);
  EXPECT_EQ(r.difference[2][kAuc].hi, r.difference[0][kAuc].hi);
  // Scorer 1 is scorer 0 plus noise: scorer 0 is better in (nearly) every resample.
  EXPECT_GT(r.difference[0][kAuc].lo, 0.0);
  // The paired interval is narrower than the two separate ones put side by side would suggest.
  EXPECT_LT(r.difference[0][kAuc].hi - r.difference[0][kAuc].lo,
            (r.metrics[0][kAuc].hi - r.metrics[0][kAuc].lo) +
                (r.metrics[1][kAuc].hi - r.metrics[1][kAuc].lo));
  const BootstrapResult again = BootstrapIntervals(w, 1, 300, 5);
  EXPECT_EQ(again.metrics[0][kAuc].lo, r.metrics[0][kAuc].lo);
  EXPECT_EQ(again.metrics[0][kF1].hi, r.metrics[0][kF1].hi);
  const BootstrapResult other = BootstrapIntervals(w, 1, 300, 6);
  EXPECT_NE(other.metrics[0][kAuc].lo, r.metrics[0][kAuc].lo);
}

// With strata (cv's folds), the AUC counts pairs of one stratum only: the stratum AUCs weighted by
// their pairs, whatever the scores' scales in the other strata.
TEST(BootstrapTest, StrataKeepTheAucWithinEachStratum) {
  ScoredWindows w = MakeWindows();
  for (size_t i = 0; i < w.y.size(); ++i) {
    const int stratum = w.group[i] % 2;
    w.stratum.push_back(stratum);
    if (stratum == 1) w.score[0][i] += 100.0f;  // another fold model's scale
  }
  double num = 0, pairs = 0;
  for (int st = 0; st < 2; ++st) {
    std::vector<float> p;
    std::vector<int8_t> y;
    double n1 = 0, n0 = 0;
    for (size_t i = 0; i < w.y.size(); ++i) {
      if (w.stratum[i] != st) continue;
      p.push_back(w.score[0][i]);
      y.push_back(w.y[i]);
      (w.y[i] ? n1 : n0) += 1;
    }
    num += RocAuc(p, y) * n1 * n0;
    pairs += n1 * n0;
  }
  const BootstrapResult r = BootstrapIntervals(w, 1, 100, 3);
  EXPECT_NEAR(r.metrics[0][kAuc].estimate, num / pairs, 1e-12);
  // Pooled, the shifted stratum's windows would all rank above the other's: a different number.
  EXPECT_GT(std::fabs(RocAuc(w.score[0], w.y) - num / pairs), 0.01);
}

// Resampling interactions, not windows: with the signal in half of the interactions only, the
// interval must be wider than one that treats the 1000 windows as independent would be.
TEST(BootstrapTest, ResamplesInteractionsNotWindows) {
  ScoredWindows w = MakeWindows();
  const BootstrapResult by_interaction = BootstrapIntervals(w, 1, 400, 9);
  for (size_t i = 0; i < w.group.size(); ++i) w.group[i] = static_cast<int>(i);
  const BootstrapResult by_window = BootstrapIntervals(w, 1, 400, 9);
  EXPECT_GT(by_interaction.metrics[0][kAuc].hi - by_interaction.metrics[0][kAuc].lo,
            1.3 * (by_window.metrics[0][kAuc].hi - by_window.metrics[0][kAuc].lo));
}

// Seeds as replicates: two runs that disagree (the second's scores are noise) give a wider AUC
// interval when the seeds are resampled too than when the two runs are only pooled.
TEST(BootstrapTest, ResamplingSeedsWidensTheIntervalByTheirDisagreement) {
  const ScoredWindows one = MakeWindows();
  ScoredWindows w;
  w.score.resize(3);
  w.decision.resize(3);
  std::mt19937_64 rng(11);
  std::normal_distribution<double> noise(0.0, 1.0);
  for (int r = 0; r < 2; ++r) {
    for (size_t i = 0; i < one.y.size(); ++i) {
      w.group.push_back(one.group[i]);
      w.stratum.push_back(r);
      w.replicate.push_back(r);
      w.y.push_back(one.y[i]);
      for (int s = 0; s < 3; ++s) {
        const float p = r == 0 || s != 0 ? one.score[s][i] : static_cast<float>(noise(rng));
        w.score[s].push_back(p);
        w.decision[s].push_back(p >= 0.75f);
      }
    }
  }
  const BootstrapResult with = BootstrapIntervals(w, 1, 400, 4);
  ScoredWindows pooled = w;
  pooled.replicate.clear();
  const BootstrapResult without = BootstrapIntervals(pooled, 1, 400, 4);
  // The same point estimate (all weights 1), a wider interval.
  EXPECT_DOUBLE_EQ(with.metrics[0][kAuc].estimate, without.metrics[0][kAuc].estimate);
  EXPECT_GT(with.metrics[0][kAuc].hi - with.metrics[0][kAuc].lo,
            1.3 * (without.metrics[0][kAuc].hi - without.metrics[0][kAuc].lo));
  EXPECT_EQ(BootstrapIntervals(w, 1, 400, 4).metrics[0][kAuc].lo, with.metrics[0][kAuc].lo);
}

}  // namespace
}  // namespace sed
