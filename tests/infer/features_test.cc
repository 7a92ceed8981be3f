#include "sedmon/features.h"

#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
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

TEST(FeaturesTest, TheTableNamesEachFeaturesStreamColumnUnitAndTransform) {
  const auto& table = RawFeatureTable();
  for (int f = 0; f < kNumRawFeatures; ++f) {
    const StreamInfo& info = GetStreamInfo(table[f].stream);
    EXPECT_GE(f, info.first_feature) << table[f].name;
    EXPECT_LT(f, info.first_feature + info.width) << table[f].name;
    EXPECT_EQ(RawFeatureNames()[f], table[f].name);
    EXPECT_STRNE(table[f].column, "") << table[f].name;
    EXPECT_STRNE(table[f].unit, "") << table[f].name;
  }
  EXPECT_STREQ(table[feat::kAU12].column, "AU12_r");
  EXPECT_EQ(table[feat::kAU12].transform, Transform::kDivide);
  EXPECT_DOUBLE_EQ(table[feat::kAU12].divisor, 5.0);
  EXPECT_STREQ(table[feat::kGazeYaw].column, "gaze_angle_x");
  EXPECT_STREQ(table[feat::kLoudness].column, "pcm_loudness_sma");
  EXPECT_EQ(table[feat::kLoudness].transform, Transform::kNone);
}

TEST(FeaturesTest, ToModelIsTheOneTransform) {
  InputMapping m = InputMapping::Default();
  EXPECT_FLOAT_EQ(m.ToModel(feat::kAU01, 5.0f), 1.0f);
  EXPECT_FLOAT_EQ(m.ToModel(feat::kAU01, 2.5f), 0.5f);
  EXPECT_FLOAT_EQ(m.ToModel(feat::kGazeYaw, 0.3f), 0.3f);
  m.at(feat::kLogEnergy).transform = Transform::kLog;
  EXPECT_FLOAT_EQ(m.ToModel(feat::kLogEnergy, 1.0f), 0.0f);
  EXPECT_FLOAT_EQ(m.ToModel(feat::kLogEnergy, 0.0f), static_cast<float>(std::log(kLogFloor)));
  Sample s;
  s.stream = StreamId::kOpenFace;
  s.values.fill(2.0f);
  ASSERT_TRUE(m.ToModel(&s).ok());
  EXPECT_FLOAT_EQ(s.values[0], 2.0f);   // gaze: none
  EXPECT_FLOAT_EQ(s.values[5], 0.4f);   // AU01: / 5
  EXPECT_FLOAT_EQ(s.values[21], 0.4f);  // AU45
  const InputMapping raw = m.Untransformed();
  EXPECT_FLOAT_EQ(raw.ToModel(feat::kAU01, 5.0f), 5.0f);
  EXPECT_EQ(raw[feat::kAU01].column, "AU01_r");
}

TEST(FeaturesTest, InputMappingJsonRoundTripsAndNamesBadEntries) {
  InputMapping m = InputMapping::Default();
  m.at(feat::kLogEnergy) = {"pcm_RMSenergy_sma", Transform::kLog, 1.0};
  auto back = InputMapping::FromJson(m.ToJson());
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_TRUE(*back == m);
  nlohmann::json j = m.ToJson();
  j[feat::kAU02]["transform"] = "sqrt";
  auto bad = InputMapping::FromJson(j);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("AU02"), std::string::npos) << bad.status().message();
  j = m.ToJson();
  std::swap(j[0], j[1]);
  EXPECT_FALSE(InputMapping::FromJson(j).ok());
  EXPECT_FALSE(InputMapping::FromJson(nlohmann::json::array()).ok());
}

}  // namespace
}  // namespace sed
