// libFuzzer target: infer/wire/include/sedmon/frame_codec.h DecodeFrame over arbitrary bytes, as
// the daemon's read loop calls it (frame after frame until need-more or bad), at the real limit and
// at a small one so that the length check is crossed by short inputs. Checks the decoder's
// contract: a good frame lies inside [begin, end) and within the limit, every shorter prefix of it
// is need-more (read from an exactly sized copy, so ASan sees any read past the end), a bad result
// says why, and re-encoding the length gives the same frame.

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>

#include "sedmon/frame_codec.h"

namespace {

void Check(bool ok, const char* what) {
  if (!ok) {
    std::fprintf(stderr, "frame_codec_fuzz: contract broken: %s\n", what);
    std::abort();
  }
}

sed::DecodeResult DecodeCopy(const uint8_t* data, size_t size, uint32_t max_frame_bytes) {
  std::unique_ptr<uint8_t[]> copy(new uint8_t[size == 0 ? 1 : size]);
  if (size > 0) std::memcpy(copy.get(), data, size);
  sed::Frame frame;
  std::string error;
  return sed::DecodeFrame(copy.get(), copy.get() + size, &frame, &error, max_frame_bytes);
}

void DecodeStream(const uint8_t* data, size_t size, uint32_t max_frame_bytes) {
  const uint8_t* at = data;
  const uint8_t* const end = data + size;
  for (;;) {
    sed::Frame frame;
    std::string error;
    const sed::DecodeResult r = sed::DecodeFrame(at, end, &frame, &error, max_frame_bytes);
    if (r == sed::DecodeResult::kNeedMore) return;
    if (r == sed::DecodeResult::kBad) {
      Check(!error.empty(), "kBad without a message");
      return;
    }
    Check(frame.size <= max_frame_bytes, "frame over the limit");
    Check(frame.consumed > frame.size, "no header");
    Check(frame.consumed - frame.size <= sed::kMaxFrameHeaderBytes, "header over 5 bytes");
    Check(frame.payload == at + (frame.consumed - frame.size), "payload not after the header");
    Check(frame.consumed <= static_cast<size_t>(end - at), "frame past the end");
    // Shorter prefixes of a whole frame are valid prefixes: need-more, never bad.
    const size_t header = frame.consumed - frame.size;
    for (size_t n = 0; n < header; ++n)
      Check(DecodeCopy(at, n, max_frame_bytes) == sed::DecodeResult::kNeedMore,
            "a prefix of the header is not need-more");
    if (frame.consumed > header)
      Check(DecodeCopy(at, frame.consumed - 1, max_frame_bytes) == sed::DecodeResult::kNeedMore,
            "the frame minus its last byte is not need-more");
    // The canonical encoding of the same length decodes to the same payload.
    std::string canonical;
    sed::AppendVarint32(static_cast<uint32_t>(frame.size), &canonical);
    canonical.append(reinterpret_cast<const char*>(frame.payload), frame.size);
    sed::Frame again;
    std::string again_error;
    Check(sed::DecodeFrame(reinterpret_cast<const uint8_t*>(canonical.data()),
                           reinterpret_cast<const uint8_t*>(canonical.data()) + canonical.size(),
                           &again, &again_error, max_frame_bytes) == sed::DecodeResult::kGood,
          "canonical re-encoding is not good");
    Check(again.size == frame.size && again.consumed == canonical.size(),
          "canonical re-encoding decodes differently");
    at += frame.consumed;
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  DecodeStream(data, size, sed::kMaxFrameBytes);
  DecodeStream(data, size, /*max_frame_bytes=*/64);
  DecodeStream(data, size, /*max_frame_bytes=*/0);
  return 0;
}
