#pragma once
// What the three stream CSV fuzz targets check on a parse that succeeded: the contract of
// train/corpus/include/sedmon/stream_csv.h and what the feature pipeline REQUIRES of its input
// (ValidateSample: the stream's width, finite values where not masked), finite timestamps that do
// not decrease, and the counters. Aborts (a libFuzzer crash) with the reason.

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <vector>

#include "sedmon/features.h"
#include "sedmon/status.h"
#include "sedmon/stream_csv.h"

namespace sed::fuzz {

[[noreturn]] inline void Broken(const char* target, const char* what) {
  std::fprintf(stderr, "%s: contract broken: %s\n", target, what);
  std::abort();
}

inline void CheckSamples(const char* target, StreamId stream,
                         const StatusOr<std::vector<Sample>>& parsed,
                         const StreamFileStats& stats) {
  if (!parsed.ok()) {
    if (parsed.status().message().empty()) Broken(target, "an error without a message");
    return;
  }
  const int width = GetStreamInfo(stream).width;
  if (stats.samples != static_cast<int64_t>(parsed->size())) Broken(target, "stats.samples");
  if (stats.rows < stats.samples) Broken(target, "more samples than rows");
  double last_t = -INFINITY;
  for (const Sample& s : *parsed) {
    if (s.stream != stream) Broken(target, "a sample of another stream");
    if (!std::isfinite(s.t)) Broken(target, "a timestamp that is not finite");
    if (s.t < last_t) Broken(target, "timestamps decrease");
    last_t = s.t;
    if (width < 64 && (s.missing_mask >> width) != 0) Broken(target, "missing_mask beyond width");
    float values[kMaxStreamWidth];
    for (int i = 0; i < width; ++i) {
      // A masked value may hold anything; the pipeline reads only the others.
      values[i] = (s.missing_mask >> i) & 1 ? 0.0f : s.values[i];
    }
    // The time's range is BlockIntegrator::Add's to check (kMaxTimestampSeconds); the values are
    // the parser's promise.
    if (!ValidateSample(stream, width, values, /*t=*/0.0).ok())
      Broken(target, "values the pipeline refuses (ValidateSample)");
  }
}

}  // namespace sed::fuzz
