#pragma once
// One stream's part of an InputMapping (infer/features/include/sedmon/features.h), laid out to be
// applied to a whole sample at once: the daemon's session keeps one per stream for the model it
// serves, because InputMapping::ToModel(Sample*) (a switch per value over the 48-entry table) was
// the largest cost the raw-values contract added to the daemon at saturation (docs/performance.md,
// issue 11). Every divided value of a sample goes through one loop the compiler vectorises, with
// the arithmetic of InputMapping::ToModel(feature, raw) (DivideToModel); a logged value goes
// through ToModel itself; so the two agree bit for bit (tests/infer/stream_transform_test.cc).
// Thread-safety: a value; Apply is const.

#include <array>
#include <cstdint>

#include "sedmon/features.h"
#include "sedmon/status.h"

namespace sed {

// kDivide's arithmetic, in double as the training side always computed it: the one definition,
// used by InputMapping::ToModel and StreamTransform::Apply.
inline float DivideToModel(float raw, double divisor) {
  return static_cast<float>(static_cast<double>(raw) / divisor);
}

class StreamTransform {
 public:
  StreamTransform() = default;  // no transform: Apply changes nothing
  // The transforms `mapping` applies to `stream`'s values. It points at mapping (its columns name
  // a failed value): REQUIRES mapping outlives it, unchanged.
  StreamTransform(const InputMapping& mapping, StreamId stream);

  // False when no value of the stream is transformed (Apply would change nothing).
  bool any() const { return transformed_ != 0; }
  // The sample's values in place, as InputMapping::ToModel(Sample*) does. InvalidArgument naming
  // the value and its column when a result is not finite; then *sample is unchanged.
  // REQUIRES: sample->stream is this transform's stream; its values are finite (ValidateSample),
  // so that an untransformed value, rewritten as x / 1, stays the same bits.
  Status Apply(Sample* sample) const;

 private:
  const InputMapping* mapping_ = nullptr;
  int first_feature_ = 0, width_ = 0;
  uint64_t transformed_ = 0;                       // bit i: value i has a transform
  uint64_t log_ = 0;                               // bit i: value i's transform is kLog
  std::array<double, kMaxStreamWidth> divisor_{};  // kDivide's divisor; 1 for every other value
};

}  // namespace sed
