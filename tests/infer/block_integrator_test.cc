#include "sedmon/block_integrator.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>
#include <vector>

namespace sed {
namespace {

Sample Robot(double t, float sonar, uint64_t mask = ~uint64_t{0} & ~uint64_t{1}) {
  Sample s;
  s.stream = StreamId::kRobot;
  s.t = t;
  s.values[0] = sonar;
  s.missing_mask = mask;  // only sonar_front present by default
  return s;
}

bool SameBits(const Block& a, const Block& b) {
  return a.index == b.index && a.samples == b.samples &&
         std::memcmp(a.features.data(), b.features.data(), sizeof(a.features)) == 0;
}

TEST(BlockIntegratorTest, HandComputedMeanAndPopulationVariance) {
  auto blocks =
      IntegrateAll({Robot(0.1, 1.0f), Robot(0.3, 2.0f), Robot(0.45, 6.0f), Robot(0.6, 3.0f)});
  ASSERT_TRUE(blocks.ok()) << blocks.status().ToString();
  ASSERT_EQ(blocks->size(), 2u);
  const Block& b0 = (*blocks)[0];
  EXPECT_EQ(b0.index, 0);
  EXPECT_FLOAT_EQ(b0.features[feat::kSonarFront], 3.0f);  // (1+2+6)/3
  // population variance: ((1-3)^2 + (2-3)^2 + (6-3)^2) / 3 = 14/3
  EXPECT_FLOAT_EQ(b0.features[kNumRawFeatures + feat::kSonarFront], 14.0f / 3.0f);
  EXPECT_TRUE(std::isnan(b0.features[feat::kFaceDistance]));
  EXPECT_TRUE(std::isnan(b0.features[feat::kGazeYaw]));
  EXPECT_EQ(b0.samples[StreamIndex(StreamId::kRobot)], 3);
  const Block& b1 = (*blocks)[1];
  EXPECT_EQ(b1.index, 1);
  EXPECT_FLOAT_EQ(b1.features[feat::kSonarFront], 3.0f);
  EXPECT_FLOAT_EQ(b1.features[kNumRawFeatures + feat::kSonarFront], 0.0f);
  EXPECT_NEAR(b0.MissingFraction(), 94.0 / 96.0, 1e-12);
}

// The block sums are plain scalar double arithmetic, whichever build of the integrator's loop the
// CPU picked (its AVX2 clone on most machines): every block's means and variances equal, bit for
// bit, this test's own scalar shifted sums over the same samples, masked and unmasked, several
// streams and blocks, values over many magnitudes.
TEST(BlockIntegratorTest, SumsAreThePlainScalarArithmeticBitForBit) {
  std::mt19937 rng(23);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::vector<Sample> samples;
  const StreamId streams[] = {StreamId::kRobot, StreamId::kOpenFace, StreamId::kOpenSmile};
  for (int j = 0; j < 600; ++j) {  // 3 s: 6 blocks
    const StreamId id = streams[j % 3];
    const StreamInfo& info = GetStreamInfo(id);
    Sample s;
    s.stream = id;
    s.t = 100.0 + 0.005 * j;
    for (int i = 0; i < info.width; ++i) {
      s.values[i] =
          normal(rng) * std::pow(10.0f, static_cast<float>(i % 7) - 3.0f) + 1e3f * (i % 2);
    }
    if (j % 5 == 0) {
      for (int i = 0; i < info.width; ++i) {
        if (u(rng) < 0.3f) s.missing_mask |= uint64_t{1} << i;
      }
    }
    samples.push_back(s);
  }
  auto blocks = IntegrateAll(samples);
  ASSERT_TRUE(blocks.ok()) << blocks.status().ToString();
  ASSERT_EQ(blocks->size(), 6u);
  for (const Block& b : *blocks) {
    for (int f = 0; f < kNumRawFeatures; ++f) {
      uint32_t n = 0;
      double shift = 0, sum = 0, sum_sq = 0;
      for (const Sample& s : samples) {
        const StreamInfo& info = GetStreamInfo(s.stream);
        const int i = f - info.first_feature;
        if (BlockIndexOf(s.t) != b.index || i < 0 || i >= info.width) continue;
        if ((s.missing_mask >> i) & 1) continue;
        const double x = s.values[i];
        if (n == 0) shift = x;
        const double d = x - shift;
        sum += d;
        const double dd = d * d;  // its own statement: a multiply, then an add
        sum_sq += dd;
        ++n;
      }
      if (n == 0) {
        EXPECT_TRUE(std::isnan(b.features[f])) << "block " << b.index << " feature " << f;
        continue;
      }
      const double dn = n;
      const float mean = static_cast<float>(shift + sum / dn);
      const float var = static_cast<float>(std::max(0.0, (sum_sq - sum * sum / dn) / dn));
      EXPECT_EQ(std::memcmp(&b.features[f], &mean, sizeof mean), 0)
          << "block " << b.index << " feature " << f << ": " << b.features[f] << " vs " << mean;
      EXPECT_EQ(std::memcmp(&b.features[kNumRawFeatures + f], &var, sizeof var), 0)
          << "block " << b.index << " feature " << f << " variance";
    }
  }
}

// The shifted sums against a two-pass reference in long double: values far from 0 with a small
// spread (a sonar at 1e4 cm with 1e-2 of noise, where plain sums of x and x^2 in double would keep
// about 2 digits of the variance) and a constant feature, whose variance must be exactly 0.
TEST(BlockIntegratorTest, VarianceKeepsItsDigitsFarFromZeroAndIsExactlyZeroForAConstant) {
  std::mt19937 rng(7);
  std::normal_distribution<float> noise(0.0f, 0.01f);
  std::vector<Sample> samples;
  std::vector<long double> x;
  for (int i = 0; i < 40; ++i) {
    samples.push_back(Robot(i * 0.01, 10000.0f + noise(rng)));
    x.push_back(samples.back().values[0]);
  }
  for (int i = 0; i < 40; ++i) samples.push_back(Robot(0.5 + i * 0.01, 123.456f));
  auto blocks = IntegrateAll(samples);
  ASSERT_TRUE(blocks.ok()) << blocks.status().ToString();
  ASSERT_EQ(blocks->size(), 2u);
  long double mean = 0, var = 0;
  for (long double v : x) mean += v;
  mean /= x.size();
  for (long double v : x) var += (v - mean) * (v - mean);
  var /= x.size();
  const Block& b0 = (*blocks)[0];
  EXPECT_FLOAT_EQ(b0.features[feat::kSonarFront], static_cast<float>(mean));
  EXPECT_NEAR(b0.features[kNumRawFeatures + feat::kSonarFront], static_cast<double>(var),
              1e-6 * static_cast<double>(var));
  const Block& b1 = (*blocks)[1];
  EXPECT_EQ(b1.features[feat::kSonarFront], 123.456f);
  EXPECT_EQ(b1.features[kNumRawFeatures + feat::kSonarFront], 0.0f);
}

TEST(BlockIntegratorTest, ABlockThatBeganBeforeTheSamplesIsPartial) {
  auto blocks = IntegrateAll({Robot(0.3, 1.0f), Robot(0.6, 2.0f), Robot(1.1, 3.0f)});
  ASSERT_TRUE(blocks.ok()) << blocks.status().ToString();
  ASSERT_EQ(blocks->size(), 3u);
  EXPECT_TRUE((*blocks)[0].partial);  // [0, 0.5) from 0.3 only
  EXPECT_FALSE((*blocks)[1].partial);
  EXPECT_FALSE((*blocks)[2].partial);
  // From a block's start: complete.
  blocks = IntegrateAll({Robot(0.5, 1.0f), Robot(0.7, 2.0f)});
  ASSERT_TRUE(blocks.ok());
  EXPECT_FALSE((*blocks)[0].partial);
  // The sender says it has everything from 0.9 on: blocks 0 and 1 began before.
  BlockIntegrator::Options o;
  o.complete_from_t = 0.9;
  blocks = IntegrateAll({Robot(0.3, 1.0f), Robot(0.6, 2.0f), Robot(1.1, 3.0f)}, o);
  ASSERT_TRUE(blocks.ok());
  EXPECT_TRUE((*blocks)[0].partial);
  EXPECT_TRUE((*blocks)[1].partial);
  EXPECT_FALSE((*blocks)[2].partial);
}

TEST(BlockIntegratorTest, BlocksAreAlignedToMultiplesOfHalfASecond) {
  EXPECT_EQ(BlockIndexOf(0.0), 0);
  EXPECT_EQ(BlockIndexOf(0.4999), 0);
  EXPECT_EQ(BlockIndexOf(0.5), 1);
  EXPECT_EQ(BlockIndexOf(12.25), 24);
  EXPECT_EQ(BlockIndexOf(-0.1), -1);
  EXPECT_EQ(BlockIndexOf(-0.5), -1);
  EXPECT_EQ(BlockIndexOf(-0.5000001), -2);
  EXPECT_EQ(BlockIndexOf(1e12), 2000000000000);
  EXPECT_EQ(BlockIndexOf(-1e12), -2000000000000);
  // floor's value everywhere: block ends, their neighbours one ulp away, and random times.
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-1e6, 1e6);
  for (int i = 0; i < 100000; ++i) {
    double t = i < 50000 ? 0.5 * static_cast<double>(i - 25000) : u(rng);
    if (i % 3 == 1) t = std::nextafter(t, INFINITY);
    if (i % 3 == 2) t = std::nextafter(t, -INFINITY);
    ASSERT_EQ(BlockIndexOf(t), static_cast<int64_t>(std::floor(t / kBlockSeconds))) << t;
  }
  auto blocks = IntegrateAll({Robot(7.3, 1.0f)});
  ASSERT_TRUE(blocks.ok());
  ASSERT_EQ(blocks->size(), 1u);
  EXPECT_EQ((*blocks)[0].index, 14);
  EXPECT_DOUBLE_EQ((*blocks)[0].start(), 7.0);
}

TEST(BlockIntegratorTest, MaskedValuesAreMissingNotZero) {
  Sample s;
  s.stream = StreamId::kOpenFace;
  s.t = 0.2;
  for (int i = 0; i < 22; ++i) s.values[i] = 9.0f;
  s.missing_mask = 0b10;  // gaze_pitch missing
  Sample s2 = s;
  s2.t = 0.3;
  s2.values[0] = 1.0f;
  s2.missing_mask = 0b11;  // gaze yaw and pitch missing
  auto blocks = IntegrateAll({s, s2});
  ASSERT_TRUE(blocks.ok());
  const Block& b = (*blocks)[0];
  EXPECT_FLOAT_EQ(b.features[feat::kGazeYaw], 9.0f);  // the masked 1.0 did not count
  EXPECT_TRUE(std::isnan(b.features[feat::kGazePitch]));
  EXPECT_FLOAT_EQ(b.features[feat::kHeadYaw], 9.0f);
}

TEST(BlockIntegratorTest, AFullyMaskedSampleIsNoSampleButKeepsTheBlock) {
  Sample empty = Robot(1.2, 0.0f, ~uint64_t{0});
  auto blocks = IntegrateAll({Robot(0.1, 1.0f), empty});
  ASSERT_TRUE(blocks.ok());
  ASSERT_EQ(blocks->size(), 3u);  // blocks 0, 1 (empty gap) and 2 (the empty sample's block)
  EXPECT_TRUE(std::isnan((*blocks)[1].features[feat::kSonarFront]));
  EXPECT_TRUE(std::isnan((*blocks)[2].features[feat::kSonarFront]));
  EXPECT_EQ((*blocks)[2].samples[0], 0);
}

TEST(BlockIntegratorTest, WatermarkClosesABlockWhenAnyStreamPassesItsEnd) {
  BlockIntegrator integrator;
  std::vector<Block> closed;
  ASSERT_TRUE(integrator.Add(Robot(0.1, 1.0f), &closed).ok());
  ASSERT_TRUE(integrator.Add(Robot(0.49, 1.0f), &closed).ok());
  EXPECT_TRUE(closed.empty());
  Sample smile;
  smile.stream = StreamId::kOpenSmile;
  smile.t = 0.5;
  smile.missing_mask = 0;
  ASSERT_TRUE(integrator.Add(smile, &closed).ok());
  ASSERT_EQ(closed.size(), 1u);
  EXPECT_EQ(closed[0].index, 0);
  // A robot sample for the closed block is now late.
  Status late = integrator.Add(Robot(0.495, 1.0f), &closed);
  EXPECT_EQ(late.code(), StatusCode::kOutOfRange);
  EXPECT_NE(late.message().find("after its block closed"), std::string::npos) << late.message();
  integrator.Finish(&closed);
  ASSERT_EQ(closed.size(), 2u);
  EXPECT_EQ(closed[1].index, 1);
}

TEST(BlockIntegratorTest, LatenessKeepsBlocksOpen) {
  BlockIntegrator integrator(BlockIntegrator::Options{/*lateness_seconds=*/0.5});
  std::vector<Block> closed;
  ASSERT_TRUE(integrator.Add(Robot(0.1, 1.0f), &closed).ok());
  Sample smile;
  smile.stream = StreamId::kOpenSmile;
  smile.t = 0.7;
  ASSERT_TRUE(integrator.Add(smile, &closed).ok());
  EXPECT_TRUE(closed.empty());
  ASSERT_TRUE(integrator.Add(Robot(0.3, 3.0f), &closed).ok());  // late but within the allowance
  smile.t = 1.0;
  ASSERT_TRUE(integrator.Add(smile, &closed).ok());
  ASSERT_EQ(closed.size(), 1u);
  EXPECT_FLOAT_EQ(closed[0].features[feat::kSonarFront], 2.0f);
}

TEST(BlockIntegratorTest, ASampleAfterItsBlockClosedIsLateAndChangesNothing) {
  BlockIntegrator integrator(BlockIntegrator::Options{/*lateness_seconds=*/0.5});
  std::vector<Block> closed;
  ASSERT_TRUE(integrator.Add(Robot(0.1, 1.0f), &closed).ok());
  Sample smile;
  smile.stream = StreamId::kOpenSmile;
  smile.t = 1.2;  // closes block 0 ([0, 0.5) + 0.5 s)
  ASSERT_TRUE(integrator.Add(smile, &closed).ok());
  ASSERT_EQ(closed.size(), 1u);
  Sample face;
  face.stream = StreamId::kOpenFace;
  face.t = 0.4;  // block 0, closed
  bool late = false;
  EXPECT_EQ(integrator.Add(face, &closed, &late).code(), StatusCode::kOutOfRange);
  EXPECT_TRUE(late);
  const Status s = integrator.Add(face, &closed);  // the first call changed nothing
  EXPECT_EQ(s.code(), StatusCode::kOutOfRange);
  EXPECT_NE(s.message().find("arrived after its block closed"), std::string::npos) << s.message();
  face.t = 0.75;  // block 1 is still open
  late = false;
  ASSERT_TRUE(integrator.Add(face, &closed, &late).ok());
  EXPECT_FALSE(late);
  EXPECT_EQ(closed.size(), 1u);
  // A stream going back in time is an error of its own, not lateness.
  face.t = 0.7;
  EXPECT_EQ(integrator.Add(face, &closed, &late).code(), StatusCode::kOutOfRange);
  EXPECT_FALSE(late);
}

TEST(BlockIntegratorTest, ALaggingStreamMayOpenBlocksBeforeTheFirstUntilOneIsEmitted) {
  // OpenFace's first sample (t = 0.45) arrives after the microphone's first ones (t = 0.5...):
  // offline, merged by time, block 0 exists; online it must too.
  BlockIntegrator integrator(BlockIntegrator::Options{/*lateness_seconds=*/0.5});
  std::vector<Block> closed;
  Sample smile;
  smile.stream = StreamId::kOpenSmile;
  smile.t = 0.5;
  ASSERT_TRUE(integrator.Add(smile, &closed).ok());
  smile.t = 0.7;
  ASSERT_TRUE(integrator.Add(smile, &closed).ok());
  Sample face;
  face.stream = StreamId::kOpenFace;
  face.t = 0.45;
  face.values[0] = 2.0f;
  bool late = false;
  ASSERT_TRUE(integrator.Add(face, &closed, &late).ok());
  EXPECT_FALSE(late);
  integrator.Finish(&closed);
  ASSERT_EQ(closed.size(), 2u);
  EXPECT_EQ(closed[0].index, 0);
  EXPECT_FLOAT_EQ(closed[0].features[feat::kGazeYaw], 2.0f);

  auto offline = IntegrateAll({face, smile});
  ASSERT_TRUE(offline.ok());
  EXPECT_EQ(offline->front().index, 0);
  // Once a block was emitted, the first block is fixed: an earlier sample is late.
  BlockIntegrator fixed(BlockIntegrator::Options{/*lateness_seconds=*/0.5});
  closed.clear();
  smile.t = 0.5;
  ASSERT_TRUE(fixed.Add(smile, &closed).ok());
  smile.t = 1.6;
  ASSERT_TRUE(fixed.Add(smile, &closed).ok());
  ASSERT_FALSE(closed.empty());
  face.t = 0.45;
  EXPECT_EQ(fixed.Add(face, &closed, &late).code(), StatusCode::kOutOfRange);
  EXPECT_TRUE(late);
}

TEST(BlockIntegratorTest, RejectsAStreamGoingBackInTimeAndChangesNothing) {
  BlockIntegrator integrator(BlockIntegrator::Options{/*lateness_seconds=*/1.0});
  std::vector<Block> closed;
  ASSERT_TRUE(integrator.Add(Robot(0.3, 1.0f), &closed).ok());
  Status s = integrator.Add(Robot(0.2, 5.0f), &closed);
  EXPECT_EQ(s.code(), StatusCode::kOutOfRange);
  EXPECT_NE(s.message().find("went back in time"), std::string::npos);
  integrator.Finish(&closed);
  ASSERT_EQ(closed.size(), 1u);
  EXPECT_FLOAT_EQ(closed[0].features[feat::kSonarFront], 1.0f);
}

TEST(BlockIntegratorTest, GapsGiveEmptyBlocksAndHugeJumpsAreErrors) {
  auto blocks = IntegrateAll({Robot(0.1, 1.0f), Robot(2.1, 1.0f)});
  ASSERT_TRUE(blocks.ok());
  ASSERT_EQ(blocks->size(), 5u);
  for (int k = 1; k < 4; ++k) EXPECT_EQ((*blocks)[k].MissingFraction(), 1.0);
  auto jump = IntegrateAll({Robot(0.1, 1.0f), Robot(0.1 + kMaxGapSeconds + 1, 1.0f)});
  EXPECT_EQ(jump.status().code(), StatusCode::kOutOfRange);
}

// Found by tests/fuzz/session_fuzz.cc: the first sample of a session or file may be at any time,
// and t = 1e300 is finite; its block index does not fit in int64. An error, and nothing changes.
TEST(BlockIntegratorTest, TimestampLimitIsCrossedOnTheFirstSample) {
  BlockIntegrator integrator;
  std::vector<Block> closed;
  for (double t : {1e300, -1e300, std::nextafter(kMaxTimestampSeconds, 2e12)}) {
    Status s = integrator.Add(Robot(t, 1.0f), &closed);
    EXPECT_EQ(s.code(), StatusCode::kInvalidArgument) << t;
    EXPECT_NE(s.message().find("beyond +-1e12 s"), std::string::npos) << s.ToString();
    EXPECT_FALSE(integrator.started());
  }
  ASSERT_TRUE(integrator.Add(Robot(kMaxTimestampSeconds, 1.0f), &closed).ok());
  EXPECT_EQ(integrator.next_block(), static_cast<int64_t>(2e12));
  EXPECT_TRUE(closed.empty());
}

// Many streams at their native rates, with missing values: feeding the samples one at a time, with
// the closed blocks collected as they come, gives exactly the blocks of the offline path.
TEST(BlockIntegratorTest, OnlineEqualsOffline) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<float> u(-2.0f, 2.0f);
  std::vector<Sample> samples;
  const struct {
    StreamId id;
    double rate;
  } streams[] = {{StreamId::kRobot, 10},
                 {StreamId::kOpenFace, 15},
                 {StreamId::kOpenSmile, 100},
                 {StreamId::kDialog, 10}};
  for (const auto& st : streams) {
    const int width = GetStreamInfo(st.id).width;
    for (double t = 0.013; t < 30.0; t += 1.0 / st.rate) {
      Sample s;
      s.stream = st.id;
      s.t = t;
      for (int i = 0; i < width; ++i) s.values[i] = u(rng);
      s.missing_mask = (rng() % 5 == 0) ? rng() : 0;
      if (st.id == StreamId::kOpenFace && t > 10 && t < 14) s.missing_mask = ~uint64_t{0};
      samples.push_back(s);
    }
  }
  auto offline = IntegrateAll(samples);
  ASSERT_TRUE(offline.ok());
  std::stable_sort(samples.begin(), samples.end(), [](const Sample& a, const Sample& b) {
    return a.t != b.t ? a.t < b.t : static_cast<int>(a.stream) < static_cast<int>(b.stream);
  });
  BlockIntegrator online;
  std::vector<Block> got;
  for (const Sample& s : samples) {
    std::vector<Block> closed;
    ASSERT_TRUE(online.Add(s, &closed).ok());
    for (const Block& b : closed) got.push_back(b);
  }
  online.Finish(&got);
  ASSERT_EQ(got.size(), offline->size());
  EXPECT_EQ(got.size(), 60u);
  for (size_t k = 0; k < got.size(); ++k) EXPECT_TRUE(SameBits(got[k], (*offline)[k])) << k;
}

}  // namespace
}  // namespace sed
