#include "sedmon/stream_transform.h"

#include <gtest/gtest.h>

#include <cstring>
#include <string>

namespace sed {
namespace {

// The whole-sample form the daemon keeps per stream gives InputMapping::ToModel(feature, raw) bit
// for bit, for every transform (a divisor that is not a power of two, a log), and leaves the
// untransformed values alone.
TEST(StreamTransformTest, EqualsTheOneTransformBitForBit) {
  InputMapping m = InputMapping::Default();
  m.at(feat::kLogEnergy).transform = Transform::kLog;
  m.at(feat::kAU12).divisor = 3.7;
  uint32_t seed = 12345;
  auto next = [&seed] {
    seed = seed * 1664525u + 1013904223u;
    return static_cast<float>(seed >> 8) / static_cast<float>(1 << 24);
  };
  for (StreamId id : kAllStreams) {
    const StreamInfo& info = GetStreamInfo(id);
    const StreamTransform t(m, id);
    for (int k = 0; k < 2000; ++k) {
      Sample s;
      s.stream = id;
      for (int i = 0; i < info.width; ++i) s.values[i] = (next() - 0.25f) * 7.0f;
      const Sample raw = s;
      ASSERT_TRUE(t.Apply(&s).ok());
      for (int i = 0; i < info.width; ++i) {
        const float want = m.ToModel(info.first_feature + i, raw.values[i]);
        ASSERT_EQ(std::memcmp(&s.values[i], &want, sizeof want), 0)
            << info.name << " value " << i << " raw " << raw.values[i];
      }
    }
  }
  EXPECT_FALSE(StreamTransform(m, StreamId::kRobot).any());
  EXPECT_TRUE(StreamTransform(m, StreamId::kOpenFace).any());
  EXPECT_TRUE(StreamTransform(m, StreamId::kOpenSmile).any());  // the log above
  EXPECT_FALSE(StreamTransform(InputMapping::Default(), StreamId::kOpenSmile).any());
  EXPECT_FALSE(StreamTransform().any());
}

TEST(StreamTransformTest, AFailedValueIsNamedAndNothingChanges) {
  InputMapping m = InputMapping::Default();
  m.at(feat::kAU12).divisor = 1e-300;  // 1 / 1e-300 is beyond float
  Sample s;
  s.stream = StreamId::kOpenFace;
  s.values.fill(1.0f);
  const Sample before = s;
  const Status st = StreamTransform(m, StreamId::kOpenFace).Apply(&s);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.message().find("AU12_r"), std::string::npos) << st.message();
  EXPECT_EQ(s.values, before.values);
  // InputMapping::ToModel(Sample*) is the same function.
  const Status same = m.ToModel(&s);
  EXPECT_EQ(same.message(), st.message());
  EXPECT_EQ(s.values, before.values);
}

}  // namespace
}  // namespace sed
