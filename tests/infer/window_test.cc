#include "sedmon/window.h"

#include <gtest/gtest.h>

#include <cmath>

namespace sed {
namespace {

Block MakeBlock(int64_t index, float value) {
  Block b;
  b.index = index;
  b.features.fill(value);
  return b;
}

TEST(WindowSpecTest, BlocksAndValidation) {
  EXPECT_EQ((WindowSpec{5, 2}).blocks(), 11);
  EXPECT_EQ((WindowSpec{5, 2}).eta_blocks(), 4);
  EXPECT_EQ((WindowSpec{0, 0}).blocks(), 1);
  EXPECT_FALSE(MakeWindowSpec(1.0, 1.5).ok());  // eta > tau
  EXPECT_FALSE(MakeWindowSpec(1.2, 0).ok());    // not a multiple of 0.5
  EXPECT_FALSE(MakeWindowSpec(-0.5, 0).ok());
  EXPECT_TRUE(MakeWindowSpec(6, 5).ok());
}

TEST(WindowAssemblerTest, FullOnceEnoughBlocksThenSlides) {
  WindowAssembler w(WindowSpec{1.0, 0.5});  // 3 blocks
  EXPECT_FALSE(w.Push(MakeBlock(0, 0)));
  EXPECT_FALSE(w.Push(MakeBlock(1, 1)));
  EXPECT_TRUE(w.Push(MakeBlock(2, 2)));
  std::vector<float> out(3 * kNumBlockFeatures);
  w.CopyWindow(out.data());
  EXPECT_EQ(out[0], 0);
  EXPECT_EQ(out[kNumBlockFeatures], 1);
  EXPECT_EQ(out[2 * kNumBlockFeatures], 2);
  EXPECT_TRUE(w.Push(MakeBlock(3, std::nanf(""))));
  w.CopyWindow(out.data());
  EXPECT_EQ(out[0], 1);
  EXPECT_TRUE(std::isnan(out[2 * kNumBlockFeatures]));
  EXPECT_NEAR(w.MissingFraction(), 1.0 / 3.0, 1e-12);
  EXPECT_EQ(w.last().index, 3);
}

TEST(WindowAssemblerTest, ProvenanceCountsBlocksWithEachStreamPartialAndLate) {
  WindowAssembler a(WindowSpec{1.0, 0.0});  // 3 blocks
  for (int64_t i = 0; i < 4; ++i) {
    Block b;
    b.index = i;
    b.samples[0] = 5;               // robot in every block
    b.samples[1] = i >= 2 ? 3 : 0;  // openface from block 2
    b.partial = i == 0;
    a.Push(b);
    if (i == 2) {
      WindowProvenance p = a.Provenance();  // blocks 0-2
      EXPECT_FLOAT_EQ(p.coverage[0], 1.0f);
      EXPECT_FLOAT_EQ(p.coverage[1], 1.0f / 3.0f);
      EXPECT_FLOAT_EQ(p.coverage[2], 0.0f);
      EXPECT_TRUE(p.partial);
      EXPECT_EQ(p.late, 0u);
      a.CountLate(1);
      a.CountLate(1);
      a.CountLate(7);   // not held: ignored
      a.CountLate(-1);  // dropped from the window already: ignored
      EXPECT_EQ(a.Provenance().late, 2u);
    }
  }
  WindowProvenance p = a.Provenance();  // blocks 1-3
  EXPECT_FLOAT_EQ(p.coverage[1], 2.0f / 3.0f);
  EXPECT_FALSE(p.partial);
  EXPECT_EQ(p.late, 2u);
}

}  // namespace
}  // namespace sed
