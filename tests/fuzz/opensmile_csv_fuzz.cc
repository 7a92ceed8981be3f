// libFuzzer target: train/corpus/include/sedmon/stream_csv.h ParseOpenSmileCsv on arbitrary text
// (opensmile.csv), with both column mappings (the default one of the synthetic corpus, and
// ComParE_2016's, which takes a log). A parse that succeeds must satisfy the parser's contract and
// the pipeline's (stream_csv_fuzz_check.h).

#include <cstdint>
#include <string>
#include <string_view>

#include "sedmon/stream_csv.h"
#include "tests/fuzz/stream_csv_fuzz_check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const sed::OpenSmileMapping kDefault = sed::OpenSmileMapping::Default();
  static const sed::OpenSmileMapping kCompare = *sed::OpenSmileMapping::Preset("compare");
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  for (const sed::OpenSmileMapping* mapping : {&kDefault, &kCompare}) {
    sed::StreamFileStats stats;
    sed::fuzz::CheckSamples("opensmile_csv_fuzz", sed::StreamId::kOpenSmile,
                            sed::ParseOpenSmileCsv(text, "fuzz.csv", *mapping, &stats), stats);
  }
  return 0;
}
