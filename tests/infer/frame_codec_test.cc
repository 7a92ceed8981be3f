#include "infer/frame_codec.h"

#include <gtest/gtest.h>

#include <string>

#include "proto/sed.pb.h"

namespace sed {
namespace {

const uint8_t* U(const std::string& s) { return reinterpret_cast<const uint8_t*>(s.data()); }

std::string HelloFrame() {
  v1::ClientMessage m;
  m.mutable_hello()->set_protocol_version(1);
  m.mutable_hello()->set_robot_id("pepper-7");
  std::string out;
  EXPECT_TRUE(AppendFrame(m, &out));
  return out;
}

TEST(FrameCodecTest, RoundTrip) {
  const std::string bytes = HelloFrame() + HelloFrame();
  Frame f;
  std::string error;
  ASSERT_EQ(DecodeFrame(U(bytes), U(bytes) + bytes.size(), &f, &error), DecodeResult::kGood);
  v1::ClientMessage m;
  ASSERT_TRUE(m.ParseFromArray(f.payload, static_cast<int>(f.size)));
  EXPECT_EQ(m.hello().robot_id(), "pepper-7");
  EXPECT_EQ(f.consumed * 2, bytes.size());
  ASSERT_EQ(DecodeFrame(U(bytes) + f.consumed, U(bytes) + bytes.size(), &f, &error),
            DecodeResult::kGood);
}

TEST(FrameCodecTest, EveryShorterPrefixNeedsMore) {
  const std::string bytes = HelloFrame();
  for (size_t n = 0; n < bytes.size(); ++n) {
    Frame f;
    std::string error;
    EXPECT_EQ(DecodeFrame(U(bytes), U(bytes) + n, &f, &error), DecodeResult::kNeedMore) << n;
  }
}

TEST(FrameCodecTest, EmptyFrameIsGood) {
  const std::string bytes(1, '\0');
  Frame f;
  std::string error;
  ASSERT_EQ(DecodeFrame(U(bytes), U(bytes) + 1, &f, &error), DecodeResult::kGood);
  EXPECT_EQ(f.size, 0u);
  EXPECT_EQ(f.consumed, 1u);
}

TEST(FrameCodecTest, LengthAtTheLimitIsAcceptedAndOneMoreIsBad) {
  std::string at, over;
  AppendVarint32(kMaxFrameBytes, &at);
  AppendVarint32(kMaxFrameBytes + 1, &over);
  Frame f;
  std::string error;
  // At the limit: the header is fine, the payload has not arrived yet.
  EXPECT_EQ(DecodeFrame(U(at), U(at) + at.size(), &f, &error), DecodeResult::kNeedMore);
  std::string full = at + std::string(kMaxFrameBytes, 'x');
  EXPECT_EQ(DecodeFrame(U(full), U(full) + full.size(), &f, &error), DecodeResult::kGood);
  // Over it: bad as soon as the length is known, before any payload.
  EXPECT_EQ(DecodeFrame(U(over), U(over) + over.size(), &f, &error), DecodeResult::kBad);
  EXPECT_NE(error.find("exceeds the maximum of 1048576"), std::string::npos) << error;
}

TEST(FrameCodecTest, SmallerConfiguredLimit) {
  std::string bytes;
  AppendVarint32(101, &bytes);
  Frame f;
  std::string error;
  EXPECT_EQ(DecodeFrame(U(bytes), U(bytes) + bytes.size(), &f, &error, 100), DecodeResult::kBad);
}

TEST(FrameCodecTest, VarintLongerThan32BitsIsBad) {
  Frame f;
  std::string error;
  const std::string six("\xff\xff\xff\xff\xff\x01", 6);
  EXPECT_EQ(DecodeFrame(U(six), U(six) + six.size(), &f, &error), DecodeResult::kBad);
  EXPECT_NE(error.find("byte 4"), std::string::npos) << error;
  const std::string big("\xff\xff\xff\xff\x10", 5);  // 2^32 + ...: bit 33 set
  EXPECT_EQ(DecodeFrame(U(big), U(big) + big.size(), &f, &error), DecodeResult::kBad);
  // Every prefix of a bad varint that is still a valid prefix needs more.
  for (size_t n = 0; n < 5; ++n) {
    EXPECT_EQ(DecodeFrame(U(six), U(six) + n, &f, &error), DecodeResult::kNeedMore) << n;
  }
  // The largest varint32 is a valid length (and over our limit).
  const std::string max32("\xff\xff\xff\xff\x0f", 5);
  EXPECT_EQ(DecodeFrame(U(max32), U(max32) + max32.size(), &f, &error), DecodeResult::kBad);
  EXPECT_NE(error.find("4294967295"), std::string::npos) << error;
}

TEST(FrameCodecTest, AppendFrameRefusesOversizedMessages) {
  v1::ClientMessage m;
  m.mutable_hello()->set_robot_id(std::string(200, 'r'));
  std::string out;
  EXPECT_FALSE(AppendFrame(m, &out, /*max_frame_bytes=*/100));
  EXPECT_TRUE(out.empty());
}

TEST(FrameCodecTest, Varint32Encodings) {
  for (uint32_t v : {0u, 1u, 127u, 128u, 16383u, 16384u, kMaxFrameBytes, 0xffffffffu}) {
    std::string s;
    AppendVarint32(v, &s);
    s.append(v <= 16384 ? v : 0, 'x');
    Frame f;
    std::string error;
    const DecodeResult r = DecodeFrame(U(s), U(s) + s.size(), &f, &error, 0xffffffffu);
    if (v <= 16384) {
      ASSERT_EQ(r, DecodeResult::kGood) << v;
      EXPECT_EQ(f.size, v);
    } else {
      EXPECT_EQ(r, DecodeResult::kNeedMore) << v;
    }
  }
}

}  // namespace
}  // namespace sed
