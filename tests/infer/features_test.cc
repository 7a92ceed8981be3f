#include "infer/features.h"

#include <gtest/gtest.h>

#include <cmath>
#include <set>

namespace sed {
namespace {

TEST(FeaturesTest, StreamsPartitionThe48Features) {
  int next = 0;
  for (StreamId id : kAllStreams) {
    const StreamInfo& s = GetStreamInfo(id);
    EXPECT_EQ(s.first_feature, next) << s.name;
    EXPECT_LE(s.width, kMaxStreamWidth);
    next += s.width;
  }
  EXPECT_EQ(next, kNumRawFeatures);
}

TEST(FeaturesTest, NamesAreUniqueAndOrdered) {
  const auto& raw = RawFeatureNames();
  std::set<std::string> unique(raw.begin(), raw.end());
  EXPECT_EQ(unique.size(), 48u);
  EXPECT_EQ(raw[feat::kGazeYaw], "gaze_yaw");
  EXPECT_EQ(raw[feat::kAU45], "AU45");
  EXPECT_EQ(raw[feat::kMfcc12], "mfcc12");
  EXPECT_EQ(raw[feat::kUserSpeechDuration], "user_speech_duration");
  const auto& block = BlockFeatureNames();
  ASSERT_EQ(block.size(), 96u);
  EXPECT_EQ(block[0], "sonar_front_mean");
  EXPECT_EQ(block[48], "sonar_front_var");
  EXPECT_EQ(block[95], "user_speech_duration_var");
}

TEST(FeaturesTest, StreamLookups) {
  EXPECT_EQ(*StreamFromName("opensmile"), StreamId::kOpenSmile);
  EXPECT_FALSE(StreamFromName("lidar").ok());
  EXPECT_EQ(*StreamFromNumber(4), StreamId::kDialog);
  EXPECT_FALSE(StreamFromNumber(0).ok());
  EXPECT_FALSE(StreamFromNumber(5).ok());
}

TEST(FeaturesTest, ValidateSampleNamesTheProblem) {
  float v[kMaxStreamWidth] = {};
  EXPECT_TRUE(ValidateSample(StreamId::kDialog, 3, v, 1.0).ok());
  Status wrong_width = ValidateSample(StreamId::kDialog, 4, v, 1.0);
  EXPECT_NE(wrong_width.message().find("takes 3 values, got 4"), std::string::npos);
  v[1] = std::nanf("");
  Status nan = ValidateSample(StreamId::kDialog, 3, v, 1.0);
  EXPECT_NE(nan.message().find("robot_speech_duration"), std::string::npos) << nan.ToString();
  v[1] = 0;
  EXPECT_FALSE(ValidateSample(StreamId::kDialog, 3, v, INFINITY).ok());
}

// Found by tests/fuzz/session_fuzz.cc: a finite t whose block index overflows int64.
TEST(FeaturesTest, TimestampLimitIsCrossed) {
  float v[kMaxStreamWidth] = {};
  EXPECT_TRUE(ValidateSample(StreamId::kDialog, 3, v, 1.7e9).ok());  // Unix time in seconds
  EXPECT_TRUE(ValidateSample(StreamId::kDialog, 3, v, kMaxTimestampSeconds).ok());
  EXPECT_TRUE(ValidateSample(StreamId::kDialog, 3, v, -kMaxTimestampSeconds).ok());
  Status over = ValidateSample(StreamId::kDialog, 3, v, std::nextafter(kMaxTimestampSeconds, 2e12));
  EXPECT_NE(over.message().find("beyond +-1e12 s"), std::string::npos) << over.ToString();
  EXPECT_FALSE(ValidateSample(StreamId::kDialog, 3, v, 1e300).ok());
  EXPECT_FALSE(ValidateSample(StreamId::kDialog, 3, v, -1e300).ok());
}

}  // namespace
}  // namespace sed
