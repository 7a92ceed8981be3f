#include "sedmon/windows.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <limits>

namespace sed {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

// One interaction of n blocks whose feature f of block k is 100 k + f (block 3's feature 0
// missing), every block usable and labelled k % 2, except those in `unusable`.
InteractionData Interaction(int n, std::vector<int> unusable = {}, bool labelled = true) {
  InteractionData d;
  d.id = "i";
  d.has_labels = labelled;
  for (int k = 0; k < n; ++k) {
    Block b;
    b.index = 10 + k;
    for (int f = 0; f < kNumBlockFeatures; ++f) b.features[f] = static_cast<float>(100 * k + f);
    if (k == 3) b.features[0] = kNaN;
    d.blocks.push_back(b);
    const bool usable = std::find(unusable.begin(), unusable.end(), k) == unusable.end();
    d.labels.usable.push_back(usable ? 1 : 0);
    d.labels.label.push_back(usable ? static_cast<int8_t>(k % 2) : kNoLabel);
  }
  return d;
}

TEST(WindowsTest, LabelledWindowsNeedUsableBlocksAndTheLabelOfBlockTMinusEta) {
  const std::vector<InteractionData> corpus = {Interaction(10, /*unusable=*/{5})};
  const WindowSpec spec{1.0, 0.5};  // 3 blocks, label of the previous block
  const std::vector<WindowRef> w = LabelledWindows(corpus, {0}, spec);
  // Runs of 3 usable blocks end at 2, 3, 4 (before block 5) and 8, 9 (after it).
  std::vector<int> ends;
  for (const WindowRef& r : w) {
    ends.push_back(r.end);
    EXPECT_EQ(r.label, (r.end - 1) % 2) << r.end;
  }
  EXPECT_EQ(ends, (std::vector<int>{2, 3, 4, 8, 9}));
  // An unlabelled interaction gives no training window, and predict's windows need no labels.
  const std::vector<InteractionData> unlabelled = {Interaction(10, {5}, /*labelled=*/false)};
  EXPECT_TRUE(LabelledWindows(unlabelled, {0}, spec).empty());
  EXPECT_EQ(AllWindows(unlabelled, 0, spec).size(), 8u);  // every full window: ends 2..9
  EXPECT_EQ(AllWindows(corpus, 0, spec).size(), 8u);
}

TEST(WindowsTest, GatherWindowsLaysBlocksOutRowMajorWithNaNKept) {
  const std::vector<InteractionData> corpus = {Interaction(6)};
  const WindowSpec spec{1.0, 0.0};
  const std::vector<WindowRef> w = {{0, 4, 1}};
  torch::Tensor x = GatherWindows(corpus, w, spec);
  ASSERT_EQ(x.sizes(), (std::vector<int64_t>{1, 3, kNumBlockFeatures}));
  const float* p = x.data_ptr<float>();
  EXPECT_FLOAT_EQ(p[0], 200.0f);                           // block 2, feature 0
  EXPECT_TRUE(std::isnan(p[kNumBlockFeatures]));           // block 3, feature 0
  EXPECT_FLOAT_EQ(p[kNumBlockFeatures + 7], 307.0f);       // block 3, feature 7
  EXPECT_FLOAT_EQ(p[2 * kNumBlockFeatures + 95], 495.0f);  // block 4, feature 95
  EXPECT_EQ(WindowLabels(w)[0].item<int64_t>(), 1);
}

TEST(WindowsTest, TheNormaliserIsFittedOnUsableLabelledTrainingBlocksOnly) {
  // Interaction 1 is not among the training interactions, interaction 0's block 0 is unusable: the
  // mean of feature 1 is that of blocks 1..4 of interaction 0 (101, 201, 301, 401).
  const std::vector<InteractionData> corpus = {Interaction(5, {0}), Interaction(5)};
  const Normalizer n = FitNormalizer(corpus, {0});
  EXPECT_EQ(n.blocks(), 4);
  EXPECT_DOUBLE_EQ(n.mean64()[1], 251.0);
  // Feature 0 is missing in block 3: mean of 100, 200, 400; the imputed block adds nothing to the
  // sum of squares but counts in N.
  EXPECT_NEAR(n.mean64()[0], 700.0 / 3, 1e-9);
  const double ss =
      std::pow(100 - 700.0 / 3, 2) + std::pow(200 - 700.0 / 3, 2) + std::pow(400 - 700.0 / 3, 2);
  EXPECT_NEAR(n.stddev64()[0], std::sqrt(ss / 4), 1e-9);
  // Applied: a missing value becomes exactly 0, the others are z-scores; the tensor path is the
  // same function.
  torch::Tensor raw = GatherWindows(corpus, {{0, 3, 0}}, WindowSpec{0.0, 0.0});
  torch::Tensor z = Normalize(n, raw);
  EXPECT_EQ(z.data_ptr<float>()[0], 0.0f);
  EXPECT_NEAR(z.data_ptr<float>()[1], (301 - 251) / n.stddev64()[1], 1e-5);
  EXPECT_TRUE(std::isnan(raw.data_ptr<float>()[0]));  // the input is not modified
}

}  // namespace
}  // namespace sed
