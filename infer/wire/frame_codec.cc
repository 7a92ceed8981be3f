#include "sedmon/frame_codec.h"

#include <google/protobuf/message_lite.h>

#include <algorithm>
#include <cstring>

namespace sed {

DecodeResult DecodeFrame(const uint8_t* begin, const uint8_t* end, Frame* frame, std::string* error,
                         uint32_t max_frame_bytes) {
  uint64_t length = 0;
  size_t header = 0;
  for (;;) {
    if (begin + header == end) return DecodeResult::kNeedMore;
    const uint8_t byte = begin[header];
    if (header == kMaxFrameHeaderBytes - 1 && (byte & 0xF0) != 0) {
      // The fifth byte may carry only the top 4 bits of a 32-bit length and no continuation.
      *error =
          "byte " + std::to_string(header) + ": frame length is not a varint32 (more than 32 bits)";
      return DecodeResult::kBad;
    }
    length |= static_cast<uint64_t>(byte & 0x7F) << (7 * header);
    ++header;
    if ((byte & 0x80) == 0) break;
  }
  if (length > max_frame_bytes) {
    *error = "byte 0: frame length " + std::to_string(length) + " exceeds the maximum of " +
             std::to_string(max_frame_bytes) + " bytes";
    return DecodeResult::kBad;
  }
  if (static_cast<size_t>(end - begin) - header < length) return DecodeResult::kNeedMore;
  frame->payload = begin + header;
  frame->size = static_cast<size_t>(length);
  frame->consumed = header + static_cast<size_t>(length);
  return DecodeResult::kGood;
}

void AppendVarint32(uint32_t value, std::string* out) {
  while (value >= 0x80) {
    out->push_back(static_cast<char>((value & 0x7F) | 0x80));
    value >>= 7;
  }
  out->push_back(static_cast<char>(value));
}

bool AppendFrame(const google::protobuf::MessageLite& message, std::string* out,
                 uint32_t max_frame_bytes) {
  const size_t size = message.ByteSizeLong();
  if (size > max_frame_bytes) return false;
  AppendVarint32(static_cast<uint32_t>(size), out);
  const size_t at = out->size();
  out->resize(at + size);
  message.SerializeWithCachedSizesToArray(reinterpret_cast<uint8_t*>(&(*out)[at]));
  return true;
}

FrameReader::FrameReader(uint32_t max_frame_bytes, size_t release_above_bytes)
    : max_frame_bytes_(max_frame_bytes), release_above_bytes_(release_above_bytes) {}

uint8_t* FrameReader::Prepare(size_t n) {
  if (buffer_.size() - end_ < n && begin_ > 0) Compact();
  if (buffer_.size() - end_ < n) buffer_.resize(end_ + n);
  return buffer_.data() + end_;
}

void FrameReader::Commit(size_t n) { end_ = std::min(end_ + n, buffer_.size()); }

void FrameReader::Append(const uint8_t* data, size_t n) {
  if (n == 0) return;
  std::memcpy(Prepare(n), data, n);
  Commit(n);
}

DecodeResult FrameReader::Next(Frame* frame, std::string* error) {
  std::string why;
  const DecodeResult r =
      DecodeFrame(buffer_.data() + begin_, buffer_.data() + end_, frame, &why, max_frame_bytes_);
  if (r == DecodeResult::kGood) {
    begin_ += frame->consumed;
    offset_ += frame->consumed;
  } else if (r == DecodeResult::kBad) {
    // The decoder's "byte K" is relative to the frame; the stream offset says where the frame is.
    *error = "frame at stream byte " + std::to_string(offset_) + ": " + why;
  }
  return r;
}

void FrameReader::Compact() {
  if (begin_ > 0) {
    std::memmove(buffer_.data(), buffer_.data() + begin_, end_ - begin_);
    end_ -= begin_;
    begin_ = 0;
  }
  if (end_ == 0 && buffer_.size() > release_above_bytes_) std::vector<uint8_t>().swap(buffer_);
}

}  // namespace sed
