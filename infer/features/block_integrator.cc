#include "sedmon/block_integrator.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

namespace sed {
namespace {

// The shifted-sum update of a sample whose `width` values are all present, into the features
// from `first` on (see Add). Built twice, for any x86-64 and for AVX2 (GCC's target_clones, chosen
// when the library loads): four doubles at a time instead of two, the same additions,
// subtractions and multiplications in the same order per value. This file is compiled with
// -ffp-contract=off, so neither build fuses a multiply-add and both give the same bits
// (BlockIntegratorTest.SumsAreThePlainScalarArithmeticBitForBit).
// The update of one present value x of feature i of the arrays (see Add), shared by both loops so
// that a value's arithmetic is the same whether its sample was masked or not.
inline __attribute__((always_inline)) void AddValue(double x, int i, uint32_t* n, double* shift,
                                                    double* sum, double* sum_sq) {
  const uint32_t count = n[i];
  const double k = count == 0 ? x : shift[i];
  const double d = x - k;
  shift[i] = k;
  sum[i] += d;
  sum_sq[i] += d * d;
  n[i] = count + 1;
}

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
__attribute__((target_clones("avx2", "default")))
#endif
void AddAllPresent(const float* values, int width, uint32_t* n, double* shift, double* sum,
                   double* sum_sq) {
  for (int i = 0; i < width; ++i) AddValue(values[i], i, n, shift, sum, sum_sq);
}

}  // namespace

double Block::MissingFraction() const {
  int missing = 0;
  for (float v : features) missing += std::isnan(v) ? 1 : 0;
  return static_cast<double>(missing) / kNumBlockFeatures;
}

BlockIntegrator::BlockIntegrator(Options options) : options_(options) {}

BlockIntegrator::Accumulator& BlockIntegrator::AccumulatorFor(int64_t index) {
  // REQUIRES: index >= next_block_ (checked by Add).
  const auto k = static_cast<size_t>(index - next_block_);
  while (open_.size() <= k) open_.emplace_back();
  return open_[k];
}

Block BlockIntegrator::Emit(int64_t index, const Accumulator* acc) const {
  Block block;
  block.index = index;
  constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
  for (int f = 0; f < kNumRawFeatures; ++f) {
    if (acc == nullptr || acc->n[f] == 0) {
      block.features[f] = kNaN;
      block.features[kNumRawFeatures + f] = kNaN;
    } else {
      // mean = K + S1 / n; population variance = (S2 - S1^2 / n) / n, which rounding can take a
      // hair below 0 for a constant-ish feature: clamped.
      const double n = acc->n[f];
      const double s1 = acc->sum[f];
      block.features[f] = static_cast<float>(acc->shift[f] + s1 / n);
      block.features[kNumRawFeatures + f] =
          static_cast<float>(std::max(0.0, (acc->sum_sq[f] - s1 * s1 / n) / n));
    }
  }
  if (acc != nullptr) block.samples = acc->samples;
  const double complete_from =
      std::isnan(options_.complete_from_t) ? earliest_t_ : options_.complete_from_t;
  block.partial = block.start() < complete_from;
  return block;
}

bool BlockIntegrator::CanOpenBefore(int64_t index) const {
  // REQUIRES: index < next_block_ (both callers test it first).
  const double closes_at =
      static_cast<double>(index + 1) * kBlockSeconds + options_.lateness_seconds;
  return started_ && !emitted_ && closes_at > clock_;
}

void BlockIntegrator::CloseUpTo(double watermark, std::vector<Block>* closed) {
  // Block b closes when watermark >= (b + 1) * kBlockSeconds.
  while (static_cast<double>(next_block_ + 1) * kBlockSeconds <= watermark) {
    emitted_ = true;
    if (open_.empty()) {
      closed->push_back(Emit(next_block_, nullptr));
    } else {
      closed->push_back(Emit(next_block_, &open_.front()));
      open_.pop_front();
    }
    ++next_block_;
  }
}

Status BlockIntegrator::Add(const Sample& sample, std::vector<Block>* closed, bool* late) {
  const int s = StreamIndex(sample.stream);
  if (s < 0 || s >= kNumStreams) {
    return Status::InvalidArgument("unknown stream " +
                                   std::to_string(static_cast<int>(sample.stream)));
  }
  if (!std::isfinite(sample.t)) return Status::InvalidArgument("timestamp is not finite");
  if (std::fabs(sample.t) > kMaxTimestampSeconds) {  // its block index would not fit in int64
    return Status::InvalidArgument("timestamp " + std::to_string(sample.t) + " is beyond +-1e12 s");
  }
  const StreamInfo& info = GetStreamInfo(sample.stream);
  const int64_t index = BlockIndexOf(sample.t);
  if (started_) {
    if (seen_[s] && sample.t < last_t_[s]) {
      return Status::OutOfRange(std::string("stream ") + info.name +
                                " went back in time: t=" + std::to_string(sample.t) +
                                " after t=" + std::to_string(last_t_[s]));
    }
    if (index < next_block_ && CanOpenBefore(index)) {
      // Nothing emitted yet and this block would still be open: a lagging stream's first samples
      // may start before the first sample seen, as they do in the merged offline order.
      open_.insert(open_.begin(), static_cast<size_t>(next_block_ - index), Accumulator());
      next_block_ = index;
    }
    if (index < next_block_ && late != nullptr) {
      *late = true;
      return Status(StatusCode::kOutOfRange, std::string());
    }
    if (index < next_block_) {
      return Status::OutOfRange(
          std::string("stream ") + info.name + " sample at t=" + std::to_string(sample.t) +
          " arrived after its block closed (blocks before t=" +
          std::to_string(static_cast<double>(next_block_) * kBlockSeconds) +
          " are closed; allowed lateness " + std::to_string(options_.lateness_seconds) + " s)");
    }
    if (sample.t - clock_ > kMaxGapSeconds) {
      return Status::OutOfRange("timestamp jumped " + std::to_string(sample.t - clock_) +
                                " s ahead (t=" + std::to_string(sample.t) +
                                "); the largest gap allowed is " + std::to_string(kMaxGapSeconds) +
                                " s");
    }
  } else {
    started_ = true;
    next_block_ = index;
    clock_ = sample.t;
    earliest_t_ = sample.t;
  }
  if (!emitted_ && sample.t < earliest_t_) earliest_t_ = sample.t;
  seen_[s] = true;
  last_t_[s] = sample.t;

  const uint64_t width_bits = (uint64_t{1} << info.width) - 1;
  const uint64_t missing = sample.missing_mask & width_bits;
  Accumulator& acc = AccumulatorFor(index);  // the block exists even if this sample is empty
  // Shifted sums of each present value: the block's first value of a feature is its shift K, and
  // the block keeps sum(x - K) and sum((x - K)^2) in double. Welford's update costs a division per
  // value (a sixth of the daemon's CPU at saturation); these are three multiply-adds, and with K a
  // value of the block the variance keeps Welford's accuracy for float data (docs/corpus.md). A
  // sample with every value present (almost all of them) takes a loop without the mask test, which
  // the compiler vectorises; each value's arithmetic is the same in both loops, so the blocks are
  // the same bit for bit however the samples are masked or grouped.
  const int width = info.width;  // a local: the counts' stores could alias info.width
  if (missing != width_bits) {
    acc.samples[s] = static_cast<uint16_t>(std::min<int>(acc.samples[s] + 1, 65535));
    const int f = info.first_feature;
    if (missing == 0) {
      AddAllPresent(sample.values.data(), width, &acc.n[f], &acc.shift[f], &acc.sum[f],
                    &acc.sum_sq[f]);
    } else {
      for (int i = 0; i < width; ++i) {
        if ((missing >> i) & 1) continue;
        AddValue(sample.values[i], i, &acc.n[f], &acc.shift[f], &acc.sum[f], &acc.sum_sq[f]);
      }
    }
  }
  if (sample.t > clock_) clock_ = sample.t;
  CloseUpTo(clock_ - options_.lateness_seconds, closed);
  return Status::Ok();
}

void BlockIntegrator::Finish(std::vector<Block>* closed) {
  while (!open_.empty()) {
    emitted_ = true;
    closed->push_back(Emit(next_block_, &open_.front()));
    open_.pop_front();
    ++next_block_;
  }
}

StatusOr<std::vector<Block>> IntegrateAll(std::vector<Sample> samples,
                                          BlockIntegrator::Options options) {
  std::stable_sort(samples.begin(), samples.end(), [](const Sample& a, const Sample& b) {
    if (a.t != b.t) return a.t < b.t;
    return static_cast<int>(a.stream) < static_cast<int>(b.stream);
  });
  BlockIntegrator integrator(options);
  std::vector<Block> blocks;
  for (const Sample& s : samples) SED_RETURN_IF_ERROR(integrator.Add(s, &blocks));
  integrator.Finish(&blocks);
  return blocks;
}

}  // namespace sed
