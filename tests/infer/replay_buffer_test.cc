#include "sedmon/replay_buffer.h"

#include <gtest/gtest.h>

#include <cmath>
#include <set>
#include <vector>

namespace sed {
namespace {

v1::Welcome WelcomeWith(double tau, double block_seconds = 0.5) {
  v1::Welcome w;
  w.set_tau(tau);
  w.set_block_seconds(block_seconds);
  w.set_lateness_s(0.5);
  return w;
}

v1::Sample SampleAt(v1::Stream stream, double t) {
  v1::Sample s;
  s.set_stream(stream);
  s.set_t(t);
  s.add_values(static_cast<float>(t));
  return s;
}

// Robot samples every 0.1 s and OpenFace every 0.05 s, OpenFace lagging by up to `lag` s (the
// merged order a bridge sends within its lateness), from t = 0 to `end`.
std::vector<v1::Sample> Stream(double end, double lag = 0.3) {
  std::vector<v1::Sample> out;
  int robot = 0, face = 0;
  for (;;) {
    const double tr = robot * 0.1, tf = face * 0.05;
    if (tr > end && tf > end) break;
    if (tr <= end && tr <= tf + lag) {
      out.push_back(SampleAt(v1::STREAM_ROBOT, tr));
      ++robot;
    } else {
      out.push_back(SampleAt(v1::STREAM_OPENFACE, tf));
      ++face;
    }
  }
  return out;
}

int64_t Block(double t) { return static_cast<int64_t>(std::floor(t / 0.5)); }

TEST(ReplayBufferTest, KeepsEverySampleUntilTheFirstDecision) {
  ReplayBuffer b;
  b.Configure(WelcomeWith(/*tau=*/2.0));
  EXPECT_EQ(b.window_blocks(), 5);
  const std::vector<v1::Sample> all = Stream(3.0);
  for (const v1::Sample& s : all) b.Add(s);
  ASSERT_EQ(b.samples().size(), all.size());
  for (size_t i = 0; i < all.size(); ++i) EXPECT_EQ(b.samples()[i].t(), all[i].t()) << i;
  EXPECT_EQ(b.last_decision_t(), std::nullopt);
}

// The samples kept after a decision at t are exactly those of the blocks the next decision's
// window reads, in the order they were given: what a new session needs to make it.
TEST(ReplayBufferTest, ADecisionTrimsToTheNextDecisionsWindow) {
  ReplayBuffer b;
  b.Configure(WelcomeWith(/*tau=*/2.0));  // 5 blocks a window
  const std::vector<v1::Sample> all = Stream(20.0);
  size_t given = 0;
  for (double t = 2.0; t <= 18.0; t += 0.5) {
    // Given up to the decision's block end plus the lateness, as a daemon would have it.
    while (given < all.size() && all[given].t() < t + 0.5 + 0.5) b.Add(all[given++]);
    ASSERT_TRUE(b.Decided(t));
    const int64_t next = Block(t) + 1;
    EXPECT_EQ(b.keep_from_block(), next - 4);
    std::vector<double> want;
    for (size_t i = 0; i < given; ++i) {
      if (Block(all[i].t()) >= next - 4) want.push_back(all[i].t());
    }
    ASSERT_EQ(b.samples().size(), want.size()) << "t=" << t;
    for (size_t i = 0; i < want.size(); ++i) EXPECT_EQ(b.samples()[i].t(), want[i]);
    // The bound: the window's blocks and the open ones, tau + lateness + a block.
    for (const v1::Sample& s : b.samples()) {
      EXPECT_GE(s.t(), (next - 4) * 0.5);
      EXPECT_LT(s.t(), t + 0.5 + 0.5 + 0.5);
    }
  }
}

TEST(ReplayBufferTest, ASampleOfATrimmedBlockIsNotKept) {
  ReplayBuffer b;
  b.Configure(WelcomeWith(/*tau=*/1.0));  // 3 blocks
  b.Add(SampleAt(v1::STREAM_ROBOT, 3.0));
  ASSERT_TRUE(b.Decided(3.0));  // the next, at 3.5, reads blocks from 2.5
  EXPECT_FALSE(b.Add(SampleAt(v1::STREAM_OPENFACE, 2.4)));  // a lagging stream's, block 2.0
  EXPECT_TRUE(b.Add(SampleAt(v1::STREAM_OPENFACE, 2.5)));
  ASSERT_EQ(b.samples().size(), 2u);
  EXPECT_EQ(b.samples()[0].t(), 3.0);
  EXPECT_EQ(b.samples()[1].t(), 2.5);
}

TEST(ReplayBufferTest, ADecisionIsNewOnceAndOnlyAboveTheLast) {
  ReplayBuffer b;
  b.Configure(WelcomeWith(/*tau=*/2.0));
  std::set<double> reported;
  // A session, then a reconnect whose new session makes 4.0 and 4.5 again before 5.0.
  for (double t : {2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 4.0, 4.5, 5.0, 5.5}) {
    if (b.Decided(t)) {
      EXPECT_TRUE(reported.insert(t).second) << t;
    }
  }
  EXPECT_EQ(reported, (std::set<double>{2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0, 5.5}));
  EXPECT_EQ(b.last_decision_t(), 5.5);
  EXPECT_FALSE(b.Decided(5.5));
  EXPECT_FALSE(b.Decided(1.0));
}

// The limit: over max_samples the oldest whole blocks go, counted; what is kept are whole blocks.
TEST(ReplayBufferTest, OverMaxSamplesTheOldestWholeBlocksGo) {
  ReplayBuffer b(/*max_samples=*/100);
  b.Configure(WelcomeWith(/*tau=*/2.0));
  const std::vector<v1::Sample> all = Stream(30.0);  // 30 samples a second, no decision
  for (const v1::Sample& s : all) b.Add(s);
  EXPECT_LE(b.samples().size(), 100u);
  EXPECT_EQ(b.dropped() + b.samples().size(), all.size());
  size_t in_kept_blocks = 0;
  for (const v1::Sample& s : all) in_kept_blocks += Block(s.t()) >= b.keep_from_block();
  EXPECT_EQ(in_kept_blocks, b.samples().size());  // every sample of every block kept
  EXPECT_GT(b.keep_from_block(), 0);
  // Exactly at the limit nothing goes.
  ReplayBuffer exact(/*max_samples=*/all.size());
  for (const v1::Sample& s : all) exact.Add(s);
  EXPECT_EQ(exact.dropped(), 0u);
  EXPECT_EQ(exact.samples().size(), all.size());
}

TEST(ReplayBufferTest, ClearForgetsSamplesAndDecisions) {
  ReplayBuffer b;
  b.Configure(WelcomeWith(/*tau=*/2.0));
  b.Add(SampleAt(v1::STREAM_ROBOT, 10.0));
  ASSERT_TRUE(b.Decided(10.0));
  b.Clear();
  EXPECT_TRUE(b.samples().empty());
  EXPECT_EQ(b.last_decision_t(), std::nullopt);
  // A new timeline starts again at t = 0: its decisions are new, its samples kept.
  b.Add(SampleAt(v1::STREAM_ROBOT, 0.0));
  EXPECT_EQ(b.samples().size(), 1u);
  EXPECT_TRUE(b.Decided(2.0));
}

// --resume: the last decision of the CSV is given first; the samples of the blocks it decided
// are refused, so the daemon gets only the next decision's window.
TEST(ReplayBufferTest, ADecisionGivenBeforeTheWelcomeTrimsOnceConfigured) {
  ReplayBuffer b;
  EXPECT_TRUE(b.Decided(10.0));
  b.Configure(WelcomeWith(/*tau=*/2.0));
  EXPECT_EQ(b.keep_from_block(), 21 + 1 - 5);
  EXPECT_FALSE(b.Add(SampleAt(v1::STREAM_ROBOT, 8.45)));
  EXPECT_TRUE(b.Add(SampleAt(v1::STREAM_ROBOT, 8.5)));
  EXPECT_FALSE(b.Decided(10.0));
  EXPECT_TRUE(b.Decided(10.5));
}

TEST(ReplayBufferTest, UnconfiguredTrimsNothingButTheLimit) {
  ReplayBuffer b;
  for (const v1::Sample& s : Stream(5.0)) b.Add(s);
  const size_t n = b.samples().size();
  EXPECT_TRUE(b.Decided(4.0));
  EXPECT_EQ(b.samples().size(), n);
}

}  // namespace
}  // namespace sed
