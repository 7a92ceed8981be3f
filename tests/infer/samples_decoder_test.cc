#include "sedmon/samples_decoder.h"

#include <gtest/gtest.h>

#include <cstring>
#include <random>
#include <string>

#include "sedmon/sed.pb.h"

namespace sed {
namespace {

const uint8_t* U(const std::string& s) { return reinterpret_cast<const uint8_t*>(s.data()); }

uint64_t Bits(double d) {
  uint64_t b;
  std::memcpy(&b, &d, 8);
  return b;
}
float Value(const DecodedSample& s, uint32_t k) {
  float v;
  std::memcpy(&v, s.values + 4 * k, 4);
  return v;
}

// Equal as protobuf's reading would make them, to the bit (a NaN t or value included).
::testing::AssertionResult Same(const DecodedSamples& a, const DecodedSamples& b) {
  if (a.samples.size() != b.samples.size())
    return ::testing::AssertionFailure()
           << a.samples.size() << " samples against " << b.samples.size();
  for (size_t i = 0; i < a.samples.size(); ++i) {
    const DecodedSample& x = a.samples[i];
    const DecodedSample& y = b.samples[i];
    if (x.stream != y.stream || Bits(x.t) != Bits(y.t) || x.missing_mask != y.missing_mask ||
        x.value_count != y.value_count)
      return ::testing::AssertionFailure() << "sample " << i << " differs";
    if (x.value_count > 0 && std::memcmp(x.values, y.values, 4 * x.value_count) != 0)
      return ::testing::AssertionFailure() << "sample " << i << "'s values differ";
  }
  return ::testing::AssertionSuccess();
}

// protobuf's reading of the bytes, in the decoder's shape (pointing into *parsed); false when
// protobuf refuses them.
bool Reference(const std::string& bytes, v1::Samples* parsed, DecodedSamples* out) {
  if (!parsed->ParseFromString(bytes)) return false;
  CopySamples(*parsed, out);
  return true;
}

v1::Samples RandomSamples(std::mt19937_64& rng) {
  v1::Samples m;
  const int n = static_cast<int>(rng() % 12);
  for (int i = 0; i < n; ++i) {
    v1::Sample* s = m.add_samples();
    // Unknown and negative stream numbers are the session's to refuse, not the decoder's.
    const int64_t streams[] = {0, 1, 2, 3, 4, 5, -1, 127, 128, 1 << 20, INT32_MIN};
    s->set_stream(static_cast<v1::Stream>(streams[rng() % 11]));
    double t;
    const uint64_t tb = rng();
    std::memcpy(&t, &tb, 8);
    s->set_t(rng() % 4 == 0 ? t : static_cast<double>(rng() % 100000) / 7.0);
    const int width = static_cast<int>(rng() % 50);
    for (int k = 0; k < width; ++k) {
      float v;
      const uint32_t vb = static_cast<uint32_t>(rng());
      std::memcpy(&v, &vb, 4);
      s->add_values(rng() % 4 == 0 ? v : static_cast<float>(rng() % 1000) / 3.0f);
    }
    if (rng() % 2) s->set_missing_mask(rng() >> (rng() % 64));
  }
  return m;
}

TEST(SamplesDecoderTest, ReadsWhatProtobufWritesAsProtobufReadsIt) {
  std::mt19937_64 rng(7);
  DecodedSamples fast, reference;
  v1::Samples parsed;
  for (int trial = 0; trial < 2000; ++trial) {
    const std::string bytes = RandomSamples(rng).SerializeAsString();
    ASSERT_TRUE(DecodeSamplesFast(U(bytes), bytes.size(), &fast)) << "trial " << trial;
    ASSERT_TRUE(Reference(bytes, &parsed, &reference));
    ASSERT_TRUE(Same(fast, reference)) << "trial " << trial;
  }
}

// Field order and repeated scalars (the last wins): legal encodings protobuf reads, which no sedmon
// client writes but another writer may.
TEST(SamplesDecoderTest, ReadsReorderedAndRepeatedFieldsAsProtobufDoes) {
  v1::Sample a, b;
  a.set_stream(v1::STREAM_OPENSMILE);
  a.set_t(1.5);
  a.set_missing_mask(1);
  b.set_missing_mask(4);
  b.add_values(3);
  b.set_t(2.5);
  b.set_stream(v1::STREAM_OPENFACE);
  // One Sample's bytes: b's fields, then a's: stream, t and mask are a's, the values b's.
  const std::string sample = b.SerializeAsString() + a.SerializeAsString();
  std::string bytes;
  bytes += static_cast<char>(0x0a);
  bytes += static_cast<char>(sample.size());
  bytes += sample;
  DecodedSamples fast, reference;
  v1::Samples parsed;
  ASSERT_TRUE(DecodeSamplesFast(U(bytes), bytes.size(), &fast));
  ASSERT_TRUE(Reference(bytes, &parsed, &reference));
  EXPECT_TRUE(Same(fast, reference));
  ASSERT_EQ(fast.samples.size(), 1u);
  EXPECT_EQ(fast.samples[0].stream, v1::STREAM_OPENSMILE);
  EXPECT_EQ(fast.samples[0].t, 1.5);
  EXPECT_EQ(fast.samples[0].missing_mask, 1u);
  ASSERT_EQ(fast.samples[0].value_count, 1u);
  EXPECT_EQ(Value(fast.samples[0], 0), 3.0f);
}

// Encodings protobuf takes and the fast path leaves to it: the caller falls back, nothing is lost.
TEST(SamplesDecoderTest, LeavesOtherLegalEncodingsToProtobuf) {
  DecodedSamples fast, reference;
  v1::Samples parsed;
  // values unpacked: field 3 as fixed32 (tag 0x1d), one float 1.0f.
  const std::string unpacked = std::string("\x0a\x05\x1d\x00\x00\x80\x3f", 7);
  EXPECT_FALSE(DecodeSamplesFast(U(unpacked), unpacked.size(), &fast));
  ASSERT_TRUE(Reference(unpacked, &parsed, &reference));
  EXPECT_EQ(reference.samples[0].value_count, 1u);
  // values in two packed fields, which protobuf appends: 3, then 1 and 2.
  const std::string split = std::string(
      "\x0a\x10\x1a\x04\x00\x00\x40\x40\x1a\x08"
      "\x00\x00\x80\x3f\x00\x00\x00\x40",
      18);
  EXPECT_FALSE(DecodeSamplesFast(U(split), split.size(), &fast));
  ASSERT_TRUE(Reference(split, &parsed, &reference));
  ASSERT_EQ(reference.samples[0].value_count, 3u);
  EXPECT_EQ(Value(reference.samples[0], 0), 3.0f);
  EXPECT_EQ(Value(reference.samples[0], 2), 2.0f);
  // an unknown field (9, varint) inside a Sample, and one in Samples itself.
  const std::string unknown_inner = std::string("\x0a\x04\x08\x02\x48\x01", 6);
  const std::string unknown_outer = std::string("\x48\x01\x0a\x02\x08\x02", 6);
  for (const std::string& bytes : {unknown_inner, unknown_outer}) {
    EXPECT_FALSE(DecodeSamplesFast(U(bytes), bytes.size(), &fast));
    EXPECT_TRUE(Reference(bytes, &parsed, &reference));
  }
}

// Random damage to valid messages: whatever the fast path accepts, protobuf accepts and reads
// the same. Both outcomes must occur, or the test would not be testing the decoder.
TEST(SamplesDecoderTest, NeverAcceptsWhatProtobufRefusesOrReadsItDifferently) {
  std::mt19937_64 rng(11);
  DecodedSamples fast, reference;
  v1::Samples parsed;
  int accepted = 0, refused = 0;
  for (int trial = 0; trial < 20000; ++trial) {
    std::string bytes = RandomSamples(rng).SerializeAsString();
    if (bytes.empty()) continue;
    const int edits = 1 + static_cast<int>(rng() % 3);
    for (int e = 0; e < edits && !bytes.empty(); ++e) {
      const size_t at = rng() % bytes.size();
      switch (rng() % 4) {
        case 0:
          bytes[at] = static_cast<char>(rng());
          break;  // a byte changed
        case 1:
          bytes[at] ^= static_cast<char>(1 << (rng() % 8));
          break;  // a bit flipped
        case 2:
          bytes.resize(at);
          break;  // cut short
        case 3:
          bytes.insert(at, 1, static_cast<char>(rng()));
          break;  // a byte inserted
      }
    }
    if (DecodeSamplesFast(U(bytes), bytes.size(), &fast)) {
      ++accepted;
      ASSERT_TRUE(Reference(bytes, &parsed, &reference))
          << "trial " << trial << ": protobuf refuses it";
      ASSERT_TRUE(Same(fast, reference)) << "trial " << trial;
    } else {
      ++refused;
    }
  }
  EXPECT_GT(accepted, 1000);
  EXPECT_GT(refused, 1000);
}

TEST(SamplesDecoderTest, RefusesAnOverlongVarintAndALengthPastTheEnd) {
  DecodedSamples fast;
  const std::string overlong = std::string("\x0a\x0c\x08", 3) + std::string(10, '\xff') + "\x01";
  EXPECT_FALSE(DecodeSamplesFast(U(overlong), overlong.size(), &fast));
  const std::string past_end = std::string("\x0a\x05\x08\x02", 4);
  EXPECT_FALSE(DecodeSamplesFast(U(past_end), past_end.size(), &fast));
  const std::string odd_packed = std::string("\x0a\x05\x1a\x03\x00\x00\x00", 7);
  EXPECT_FALSE(DecodeSamplesFast(U(odd_packed), odd_packed.size(), &fast));
  EXPECT_TRUE(DecodeSamplesFast(nullptr, 0, &fast));  // no samples: an empty message
  EXPECT_TRUE(fast.samples.empty());
}

}  // namespace
}  // namespace sed
