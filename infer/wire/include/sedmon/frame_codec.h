#pragma once
// The wire framing of proto/sed.proto: protobuf's standard delimited form, a varint32 length and
// then that many bytes of one message. DecodeFrame is a pure function over [begin, end): it never
// reads outside the range, never touches a socket, and says good (a whole frame is there),
// need-more (a valid prefix of a frame) or bad (a malformed or oversized length: the stream is
// lost). FrameReader is the one reassembly buffer over it: bytes from reads of any size in,
// whole frames out. Shared by the daemon, the clients and the bench (target sed_client).
// Thread-safety: the functions are pure; a FrameReader is not thread-safe (one per stream).

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "sedmon/limits.h"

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

// Reassembles the frames of one stream from reads of arbitrary sizes (the Asio examples'
// request_parser over a byte buffer: it never touches a socket). Typical read loop:
//   uint8_t* at = reader.Prepare(n);  read up to n bytes into at;  reader.Commit(got);
//   while ((r = reader.Next(&frame, &error)) == DecodeResult::kGood) use frame;
//   if (r == DecodeResult::kBad) the stream is lost: report error;
//   reader.Compact();
// A kGood frame points into the buffer and stays valid until the next Prepare, Append or Compact.
// kBad is final: the reader keeps returning it (the stream cannot be resynchronised).
class FrameReader {
 public:
  // A buffer larger than release_above_bytes (grown for a large frame) is released by Compact
  // once it is empty, so that an idle stream holds little memory.
  explicit FrameReader(uint32_t max_frame_bytes = kMaxFrameBytes,
                       size_t release_above_bytes = 128 * 1024);

  // Room for n more bytes at the end of the buffer (it compacts or grows as needed); write into
  // it, then Commit the bytes actually written (<= n).
  uint8_t* Prepare(size_t n);
  void Commit(size_t n);
  // Prepare + copy + Commit.
  void Append(const uint8_t* data, size_t n);

  // The next whole frame: kGood fills *frame and moves past it; kNeedMore: what is buffered is a
  // valid prefix of a frame (or nothing); kBad fills *error with the stream byte offset of the
  // frame ("frame at stream byte N: byte K: ...") and the decoder's reason.
  DecodeResult Next(Frame* frame, std::string* error);

  // Drops the frames taken so far (moves the rest to the front); releases a large empty buffer.
  void Compact();
  // The release_above_bytes of the constructor, from now on (a reader whose stream changes pace).
  void set_release_above(size_t bytes) { release_above_bytes_ = bytes; }

  // Bytes received and not yet taken as frames (a partial frame at the end of a stream).
  size_t buffered() const { return end_ - begin_; }
  const uint8_t* data() const { return buffer_.data() + begin_; }  // the buffered() bytes
  // Stream offset of the first byte not yet taken (= bytes of the frames taken so far).
  uint64_t offset() const { return offset_; }
  // Bytes the buffer holds now (memory accounting and tests).
  size_t capacity() const { return buffer_.size(); }

 private:
  uint32_t max_frame_bytes_;
  size_t release_above_bytes_;
  std::vector<uint8_t> buffer_;  // [begin_, end_) received, not taken; [end_, size) free
  size_t begin_ = 0, end_ = 0;
  uint64_t offset_ = 0;  // stream offset of buffer_[begin_]
};

}  // namespace sed
