// libFuzzer target: train/corpus/include/sedmon/pyfeat_csv.h ParsePyFeatCsv on arbitrary text (a
// Py-Feat Detector CSV), with the frame rate derived from approx_time and given. A parse that
// succeeds must satisfy the parser's contract and the pipeline's (stream_csv_fuzz_check.h), and its
// counters must add up: every row is a sample, a dropped face or a kept face with no value, one
// kept face per frame.

#include <cstdint>
#include <string>
#include <string_view>

#include "sedmon/pyfeat_csv.h"
#include "tests/fuzz/stream_csv_fuzz_check.h"

namespace {

void Check(std::string_view text, double fps) {
  sed::StreamFileStats stats;
  sed::PyFeatFileInfo info;
  sed::PyFeatOptions options;
  options.fps = fps;
  const auto parsed = sed::ParsePyFeatCsv(text, "fuzz.csv", options, &stats, &info);
  sed::fuzz::CheckSamples("pyfeat_csv_fuzz", sed::StreamId::kOpenFace, parsed, stats);
  if (!parsed.ok()) return;
  const int64_t kept = static_cast<int64_t>(info.kept.size());
  if (kept > info.frames) sed::fuzz::Broken("pyfeat_csv_fuzz", "more kept faces than frames");
  if (stats.samples > kept) sed::fuzz::Broken("pyfeat_csv_fuzz", "a sample without a kept face");
  if (kept + stats.rows_no_face + stats.rows_other_face != stats.rows)
    sed::fuzz::Broken("pyfeat_csv_fuzz", "rows != kept + no face + other face");
  if (info.track_starts > kept) sed::fuzz::Broken("pyfeat_csv_fuzz", "track starts > kept faces");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  Check(text, /*fps=*/0);
  Check(text, /*fps=*/10);
  return 0;
}
