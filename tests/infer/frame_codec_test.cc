#include "sedmon/frame_codec.h"

#include <gtest/gtest.h>

#include <random>
#include <string>
#include <vector>

#include "sedmon/sed.pb.h"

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

// A stream of frames of assorted sizes (empty, 1-byte and 2-byte length prefixes).
std::vector<std::string> Payloads() {
  std::vector<std::string> out;
  for (size_t size : {0, 1, 5, 127, 128, 300, 20000, 3}) {
    std::string p(size, '\0');
    for (size_t i = 0; i < size; ++i) p[i] = static_cast<char>('a' + (i + size) % 26);
    out.push_back(p);
  }
  return out;
}

std::string Encode(const std::vector<std::string>& payloads) {
  std::string out;
  for (const std::string& p : payloads) {
    AppendVarint32(static_cast<uint32_t>(p.size()), &out);
    out += p;
  }
  return out;
}

// Takes every complete frame now in the reader; false on kBad.
bool TakeAll(FrameReader* reader, std::vector<std::string>* got, std::string* error) {
  Frame f;
  for (;;) {
    const DecodeResult r = reader->Next(&f, error);
    if (r == DecodeResult::kNeedMore) return true;
    if (r == DecodeResult::kBad) return false;
    got->emplace_back(reinterpret_cast<const char*>(f.payload), f.size);
  }
}

TEST(FrameReaderTest, AnyChunkingGivesTheSameFrames) {
  const std::vector<std::string> payloads = Payloads();
  const std::string stream = Encode(payloads);
  std::mt19937 rng(7);
  for (size_t max_chunk :
       {size_t{1}, size_t{2}, size_t{3}, size_t{7}, size_t{64}, size_t{4096}, stream.size()}) {
    for (int trial = 0; trial < 5; ++trial) {
      FrameReader reader(kMaxFrameBytes, /*release_above_bytes=*/1024);
      std::vector<std::string> got;
      std::string error;
      size_t at = 0;
      while (at < stream.size()) {
        const size_t n =
            std::min(stream.size() - at, std::uniform_int_distribution<size_t>(1, max_chunk)(rng));
        // Half the chunks through Prepare/Commit with spare room, half through Append.
        if (trial % 2 == 0) {
          uint8_t* into = reader.Prepare(n + 10);
          std::copy(stream.begin() + at, stream.begin() + at + n, into);
          reader.Commit(n);
        } else {
          reader.Append(U(stream) + at, n);
        }
        at += n;
        ASSERT_TRUE(TakeAll(&reader, &got, &error)) << error;
        reader.Compact();
        EXPECT_EQ(reader.offset() + reader.buffered(), at);
      }
      EXPECT_EQ(got, payloads) << "chunks of at most " << max_chunk;
      EXPECT_EQ(reader.buffered(), 0u);
      EXPECT_EQ(reader.offset(), stream.size());
      // The 20000-byte frame grew the buffer past 1024; empty again, it was released.
      EXPECT_LE(reader.capacity(), 1024u);
    }
  }
}

TEST(FrameReaderTest, EveryShorterPrefixNeedsMore) {
  const std::string stream = HelloFrame() + HelloFrame();
  const size_t first = HelloFrame().size();
  for (size_t n = 0; n < stream.size(); ++n) {
    FrameReader reader;
    reader.Append(U(stream), n);
    Frame f;
    std::string error;
    if (n >= first) {
      ASSERT_EQ(reader.Next(&f, &error), DecodeResult::kGood) << n;
      EXPECT_EQ(f.consumed, first);
    }
    EXPECT_EQ(reader.Next(&f, &error), DecodeResult::kNeedMore) << n;
    EXPECT_EQ(reader.buffered(), n >= first ? n - first : n);
  }
}

TEST(FrameReaderTest, OversizedLengthIsBadBeforeThePayload) {
  FrameReader reader(/*max_frame_bytes=*/100);
  std::string header;
  AppendVarint32(101, &header);
  reader.Append(U(header), header.size());  // the length alone, not one payload byte
  Frame f;
  std::string error;
  EXPECT_EQ(reader.Next(&f, &error), DecodeResult::kBad);
  EXPECT_NE(error.find("exceeds the maximum of 100 bytes"), std::string::npos) << error;
  // Final: more bytes do not make the stream readable again.
  reader.Append(U(std::string(200, 'x')), 200);
  EXPECT_EQ(reader.Next(&f, &error), DecodeResult::kBad);
}

TEST(FrameReaderTest, ErrorNamesTheStreamOffsetOfTheBadFrame) {
  const std::string good = Encode(Payloads());
  std::string stream = good + std::string("\xff\xff\xff\xff\xff\x01", 6);
  FrameReader reader;
  std::vector<std::string> got;
  std::string error;
  // In two reads, with a Compact between, so that the offset is not just the buffer's.
  const size_t half = good.size() / 2;
  reader.Append(U(stream), half);
  ASSERT_TRUE(TakeAll(&reader, &got, &error)) << error;
  reader.Compact();
  reader.Append(U(stream) + half, stream.size() - half);
  EXPECT_FALSE(TakeAll(&reader, &got, &error));
  EXPECT_EQ(got, Payloads());
  EXPECT_EQ(reader.offset(), good.size());
  EXPECT_NE(error.find("frame at stream byte " + std::to_string(good.size()) +
                       ": byte 4: frame length is not a varint32"),
            std::string::npos)
      << error;
}

TEST(FrameReaderTest, LargeBufferIsKeptWhileAFrameIsPartial) {
  FrameReader reader(kMaxFrameBytes, /*release_above_bytes=*/1024);
  const std::string stream = Encode({std::string(5000, 'p')});
  reader.Append(U(stream), 4000);
  reader.Compact();
  EXPECT_GE(reader.capacity(), 4000u);  // the partial frame stays
  EXPECT_EQ(reader.buffered(), 4000u);
  reader.Append(U(stream) + 4000, stream.size() - 4000);
  Frame f;
  std::string error;
  ASSERT_EQ(reader.Next(&f, &error), DecodeResult::kGood);
  EXPECT_EQ(f.size, 5000u);
  reader.Compact();
  EXPECT_EQ(reader.capacity(), 0u);
}

// A fast stream's reader keeps its large buffer between reads; once its threshold is lowered (the
// stream is quiet again) the next Compact of an empty buffer releases it.
TEST(FrameReaderTest, ALoweredThresholdReleasesTheBufferOnceEmpty) {
  FrameReader reader(kMaxFrameBytes, /*release_above_bytes=*/1 << 20);
  const std::string stream = Encode({std::string(300 * 1024, 'p')});
  reader.Append(U(stream), stream.size());
  Frame f;
  std::string error;
  ASSERT_EQ(reader.Next(&f, &error), DecodeResult::kGood);
  reader.Compact();
  EXPECT_GE(reader.capacity(), 300u * 1024);  // kept: below the fast threshold
  reader.set_release_above(128 * 1024);
  reader.Compact();
  EXPECT_EQ(reader.capacity(), 0u);
}

}  // namespace
}  // namespace sed
