#pragma once
// The wire framing of proto/sed.proto: protobuf's standard delimited form, a varint32 length and
// then that many bytes of one message. DecodeFrame is a pure function over [begin, end): it never
// reads outside the range, never touches a socket, and says good (a whole frame is there),
// need-more (a valid prefix of a frame) or bad (a malformed or oversized length: the stream is
// lost). Shared by the daemon and the clients (target sed_client). Thread-safety: pure functions.

#include <cstddef>
#include <cstdint>
#include <string>

#include "infer/limits.h"

namespace google::protobuf {
class MessageLite;
}

namespace sed {

enum class DecodeResult { kGood, kNeedMore, kBad };

struct Frame {
  const uint8_t* payload = nullptr;  // points into the decoded buffer
  size_t size = 0;                   // payload bytes
  size_t consumed = 0;               // header + payload: where the next frame starts
};

// Decodes the frame at the start of [begin, end). kGood fills *frame; kBad fills *error (the byte
// offset from begin and what was wrong); kNeedMore leaves both alone. A length above
// max_frame_bytes is kBad as soon as the length prefix is complete, before the payload arrives.
DecodeResult DecodeFrame(const uint8_t* begin, const uint8_t* end, Frame* frame, std::string* error,
                         uint32_t max_frame_bytes = kMaxFrameBytes);

// Appends the varint32 encoding of value to *out (1 to 5 bytes).
void AppendVarint32(uint32_t value, std::string* out);

// Appends the frame of message to *out. Returns false (and appends nothing) when the message is
// larger than max_frame_bytes.
bool AppendFrame(const google::protobuf::MessageLite& message, std::string* out,
                 uint32_t max_frame_bytes = kMaxFrameBytes);

}  // namespace sed
