// libFuzzer target: train/corpus/include/sedmon/stream_csv.h ParseOpenFaceCsv on arbitrary text
// (openface.csv). A parse that succeeds must satisfy the parser's contract and the pipeline's
// (stream_csv_fuzz_check.h).

#include <cstdint>
#include <string>
#include <string_view>

#include "sedmon/stream_csv.h"
#include "tests/fuzz/stream_csv_fuzz_check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  sed::StreamFileStats stats;
  sed::fuzz::CheckSamples("openface_csv_fuzz", sed::StreamId::kOpenFace,
                          sed::ParseOpenFaceCsv(text, "fuzz.csv", &stats), stats);
  return 0;
}
