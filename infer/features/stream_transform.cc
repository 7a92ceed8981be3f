#include "sedmon/stream_transform.h"

#include <cmath>
#include <cstring>
#include <string>

namespace sed {

StreamTransform::StreamTransform(const InputMapping& mapping, StreamId stream)
    : mapping_(&mapping) {
  const StreamInfo& info = GetStreamInfo(stream);
  first_feature_ = info.first_feature;
  width_ = info.width;
  divisor_.fill(1.0);
  for (int i = 0; i < info.width; ++i) {
    const FeatureInput& in = mapping[info.first_feature + i];
    if (in.transform == Transform::kNone) continue;
    transformed_ |= uint64_t{1} << i;
    if (in.transform == Transform::kDivide) divisor_[i] = in.divisor;
    if (in.transform == Transform::kLog) log_ |= uint64_t{1} << i;
  }
}

Status StreamTransform::Apply(Sample* sample) const {
  if (transformed_ == 0) return Status::Ok();
  const float* v = sample->values.data();
  std::array<float, kMaxStreamWidth> y;
  // Every value through its divisor, 1 where there is none (a finite x / 1 is x, bit for bit), in
  // one branch-free loop; then the logs, if any.
  for (int i = 0; i < kMaxStreamWidth; ++i) y[i] = DivideToModel(v[i], divisor_[i]);
  for (uint64_t m = log_; m != 0; m &= m - 1) {
    const int i = __builtin_ctzll(m);
    y[i] = mapping_->ToModel(first_feature_ + i, v[i]);
  }
  // Any result infinite or NaN (all exponent bits set)? One OR over the values, without a branch;
  // the untransformed ones are finite (ValidateSample), so only a transform can set it.
  uint32_t nonfinite = 0;
  for (int i = 0; i < width_; ++i) {
    uint32_t bits;
    std::memcpy(&bits, &y[i], sizeof bits);
    nonfinite |= static_cast<uint32_t>((bits & 0x7f800000u) == 0x7f800000u);
  }
  if (nonfinite != 0) {
    for (int i = 0; i < width_; ++i) {
      if (((transformed_ >> i) & 1) == 0 || std::isfinite(y[i])) continue;
      const int f = first_feature_ + i;
      return Status::InvalidArgument(
          std::string("stream ") + GetStreamInfo(sample->stream).name + " value " +
          std::to_string(i) + " (" + RawFeatureNames()[f] + ", column " + (*mapping_)[f].column +
          ") = " + std::to_string(v[i]) + " gives a non-finite model input");
    }
  }
  std::memcpy(sample->values.data(), y.data(), static_cast<size_t>(width_) * sizeof(float));
  return Status::Ok();
}

}  // namespace sed
