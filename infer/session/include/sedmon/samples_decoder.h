#pragma once
// A decoder of sed.v1.Samples for the one encoding every sedmon client writes (each Sample's
// fields as protobuf serialises them: stream varint, t fixed64, values in one packed field,
// missing_mask varint; the scalars in any order and repeated), straight into flat records: no
// message objects, no per-field parse context, no copy of the values. Anything else (an unknown
// field, unpacked or split values, a malformed length) returns false and the caller parses the
// bytes with protobuf, whose result is then the reference: the fast path never accepts bytes
// protobuf refuses, and what it accepts it reads as protobuf does
// (tests/infer/samples_decoder_test.cc holds both on random and mutated messages). Used by
// sed_session (not installed). Thread-safety: a DecodedSamples is one session's scratch.

#include <cstddef>
#include <cstdint>
#include <vector>

namespace sed::v1 {
class Samples;
}

namespace sed {

struct DecodedSample {
  int32_t stream = 0;  // the enum's wire value, unchecked (proto3 enums are open)
  double t = 0;
  // value_count float32s, little-endian and unaligned: they point into the decoded bytes (or into
  // the message CopySamples read), which must outlive this. Read them with memcpy.
  const uint8_t* values = nullptr;
  uint32_t value_count = 0;
  uint64_t missing_mask = 0;
};

// What DecodeSamplesFast fills: kept by its user and reused, so that decoding allocates nothing
// once it has seen the largest message.
struct DecodedSamples {
  std::vector<DecodedSample> samples;
};

// Decodes the Samples message in [data, data + size) into *out (cleared first). False: not the
// canonical encoding, or not a valid message; *out is then unspecified. A Sample with its values in
// two fields (legal, and appended by protobuf) is left to protobuf too.
bool DecodeSamplesFast(const uint8_t* data, size_t size, DecodedSamples* out);

// The same content from a parsed message (the general path: a ClientMessage parsed by protobuf);
// *out points into `in`.
void CopySamples(const v1::Samples& in, DecodedSamples* out);

}  // namespace sed
