#include "sedmon/samples_decoder.h"

#include <cstring>

#include "sedmon/sed.pb.h"

namespace sed {
namespace {

// Protobuf's varint: up to 10 bytes, the tenth holding bit 63. A longer one is malformed.
bool ReadVarint(const uint8_t*& p, const uint8_t* end, uint64_t* value) {
  uint64_t v = 0;
  for (int shift = 0; shift < 64 && p < end; shift += 7) {
    const uint8_t b = *p++;
    v |= static_cast<uint64_t>(b & 0x7f) << shift;
    if ((b & 0x80) == 0) {
      *value = v;
      return true;
    }
  }
  return false;
}

// Wire tags (field number << 3 | wire type) of the canonical encoding.
constexpr uint8_t kSampleTag = (1 << 3) | 2;       // Samples.samples, length-delimited
constexpr uint8_t kStreamTag = (1 << 3) | 0;       // Sample.stream, varint
constexpr uint8_t kTimeTag = (2 << 3) | 1;         // Sample.t, fixed64
constexpr uint8_t kValuesTag = (3 << 3) | 2;       // Sample.values, packed
constexpr uint8_t kMissingMaskTag = (4 << 3) | 0;  // Sample.missing_mask, varint

bool DecodeSample(const uint8_t* p, const uint8_t* end, DecodedSamples* out) {
  DecodedSample s;
  bool have_values = false;
  while (p < end) {
    const uint8_t tag = *p++;  // every tag here is one byte; a longer one is not ours
    uint64_t v = 0;
    switch (tag) {
      case kStreamTag:
        if (!ReadVarint(p, end, &v)) return false;
        s.stream = static_cast<int32_t>(v);  // protobuf keeps the low 32 bits of an int32's varint
        break;
      case kTimeTag:
        if (end - p < 8) return false;
        std::memcpy(&s.t, p, 8);  // little-endian on every machine sedmon builds for
        p += 8;
        break;
      case kValuesTag:
        // A second values field would append to the first: not in one span, so protobuf's.
        if (have_values || !ReadVarint(p, end, &v) || v > static_cast<uint64_t>(end - p) ||
            v % 4 != 0) {
          return false;
        }
        have_values = true;
        s.values = p;
        s.value_count = static_cast<uint32_t>(v / 4);
        p += v;
        break;
      case kMissingMaskTag:
        if (!ReadVarint(p, end, &v)) return false;
        s.missing_mask = v;
        break;
      default:
        return false;
    }
  }
  out->samples.push_back(s);
  return true;
}

}  // namespace

bool DecodeSamplesFast(const uint8_t* data, size_t size, DecodedSamples* out) {
  static_assert(sizeof(float) == 4 && sizeof(double) == 8);
  // The wire's fixed32 / fixed64 are little-endian and are copied as they are (C++17 has no
  // std::endian; GCC and Clang define the byte order macro).
  static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__,
                "a big-endian host needs byte swaps here");
  out->samples.clear();
  const uint8_t* p = data;
  const uint8_t* const end = data + size;
  // protobuf refuses a length above INT_MAX; a frame is far smaller (limits.h), so every length
  // that fits the buffer fits that too.
  while (p < end) {
    if (*p++ != kSampleTag) return false;
    uint64_t length = 0;
    if (!ReadVarint(p, end, &length) || length > static_cast<uint64_t>(end - p)) return false;
    if (!DecodeSample(p, p + length, out)) return false;
    p += length;
  }
  return true;
}

void CopySamples(const v1::Samples& in, DecodedSamples* out) {
  out->samples.clear();
  out->samples.reserve(static_cast<size_t>(in.samples_size()));
  for (const v1::Sample& s : in.samples()) {
    DecodedSample d;
    d.stream = static_cast<int32_t>(s.stream());
    d.t = s.t();
    d.values = reinterpret_cast<const uint8_t*>(s.values().data());
    d.value_count = static_cast<uint32_t>(s.values_size());
    d.missing_mask = s.missing_mask();
    out->samples.push_back(d);
  }
}

}  // namespace sed
