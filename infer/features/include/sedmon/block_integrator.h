#pragma once
// Temporal integration (paper, section 5.3): samples of any stream, at any rate, go into 500 ms
// blocks aligned to multiples of kBlockSeconds on the interaction clock; a closed block holds the
// mean and the population variance of each of the 48 raw features over the samples it received
// (96 values, NaN where the block holds no valid sample of that feature).
//
// This is the one implementation used by training (whole files), offline prediction and the daemon
// (one sample at a time): feeding the same samples in the same order gives the same blocks, bit for
// bit, however they are grouped into calls.
//
// Watermark: the integrator's clock is the largest timestamp seen on any stream. Block b, covering
// [b*0.5, (b+1)*0.5), closes as soon as that clock reaches (b+1)*0.5 + lateness; Finish() closes
// the rest. A sample older than the last closed block's end is late and rejected (kOutOfRange;
// Add's `late` flag tells it from the other errors), as is a sample older than its own stream's
// previous one: offline
// callers feed samples sorted by time, online ones must send each stream in order and may delay a
// stream by at most `lateness_seconds`. Until the first block is emitted, a sample that is not late
// may open blocks before the first one seen (a lagging stream's first samples), so that any
// interleaving within the lateness gives the blocks of the merged order, bit for bit. Blocks are
// emitted contiguously (an index with no sample at all gives an all-missing block). Thread-safety:
// none; one integrator per interaction or session.

#include <array>
#include <cstdint>
#include <deque>
#include <limits>
#include <vector>

#include "sedmon/features.h"
#include "sedmon/status.h"

namespace sed {

// A gap of more than this many seconds between consecutive samples of a session is an error: it
// would otherwise emit an unbounded number of empty blocks (a client sending t = 1e12).
constexpr double kMaxGapSeconds = 600.0;

struct Block {
  int64_t index = 0;                              // block start is index * kBlockSeconds
  std::array<float, kNumBlockFeatures> features;  // <f>_mean x48 then <f>_var x48; NaN = missing
  std::array<uint16_t, kNumStreams> samples{};    // samples received per stream (kAllStreams order)
  // Samples of this block dropped as late (counted by the daemon after the block closed; 0
  // offline), and whether the block began before the sender's samples did (the session's or the
  // interaction's start, or a reconnect the sender could not fill): it covers less than 500 ms.
  uint16_t late = 0;
  bool partial = false;

  double start() const { return static_cast<double>(index) * kBlockSeconds; }
  // Share of the 96 features that are missing.
  double MissingFraction() const;
};

// Index of the block that holds time t: floor(t / kBlockSeconds). REQUIRES: |t| <=
// kMaxTimestampSeconds. Inline and without libm's floor, which is a call on x86-64 before SSE4.1
// and was made twice per sample by the daemon: the truncation, one less for a negative
// non-integer, which is floor exactly for every |x| < 2^63.
inline int64_t BlockIndexOf(double t) {
  const double x = t / kBlockSeconds;
  const auto i = static_cast<int64_t>(x);
  return i - (static_cast<double>(i) > x ? 1 : 0);
}

class BlockIntegrator {
 public:
  struct Options {
    double lateness_seconds = 0.0;  // how long a block stays open after the clock passes its end
                                    // (offline: 0; the daemon: the session's lateness)
    // The sender has every sample from this time on; a block that begins before it is partial.
    // NaN (the default): from the earliest sample seen before the first block was emitted.
    double complete_from_t = std::numeric_limits<double>::quiet_NaN();
  };
  BlockIntegrator() : BlockIntegrator(Options{}) {}
  explicit BlockIntegrator(Options options);

  // Adds one sample. REQUIRES: the sample passed ValidateSample (its values are finite where not
  // masked). Appends the blocks this sample closes, in order, to *closed. On error nothing changes.
  // With `late` given, a sample rejected for arriving after its block closed sets *late and returns
  // kOutOfRange without a message (the daemon's hot path counts those; it formats nothing). This is
  // the one place that decides lateness: a sample with a bad timestamp, or older than its own
  // stream's previous one, is an error of its own, not late.
  Status Add(const Sample& sample, std::vector<Block>* closed, bool* late = nullptr);

  // Closes every open block (end of session or file) and appends them to *closed.
  void Finish(std::vector<Block>* closed);

  // Index of the next block to be emitted (the first still open); meaningful once started().
  int64_t next_block() const { return next_block_; }
  bool started() const { return started_; }
  double clock() const { return clock_; }

 private:
  struct Accumulator {  // per raw feature: count, shift K (its first value), sums of x-K, (x-K)^2
    std::array<uint32_t, kNumRawFeatures> n{};
    std::array<double, kNumRawFeatures> shift{};
    std::array<double, kNumRawFeatures> sum{};
    std::array<double, kNumRawFeatures> sum_sq{};
    std::array<uint16_t, kNumStreams> samples{};
  };
  Accumulator& AccumulatorFor(int64_t index);
  bool CanOpenBefore(int64_t index) const;
  void CloseUpTo(double watermark, std::vector<Block>* closed);
  Block Emit(int64_t index, const Accumulator* acc) const;

  Options options_;
  bool started_ = false;
  bool emitted_ = false;                      // a block has been emitted: the first block is fixed
  double clock_ = 0;                          // largest timestamp seen
  double earliest_t_ = 0;                     // smallest timestamp seen (fixed at the first emit)
  std::array<double, kNumStreams> last_t_{};  // per stream, for the in-order check
  std::array<bool, kNumStreams> seen_{};
  int64_t next_block_ = 0;        // all blocks below this are emitted
  std::deque<Accumulator> open_;  // open_[k] is block next_block_ + k
};

// Integrates a whole sequence (offline): samples are sorted by (t, stream), fed one by one, then
// Finish(). REQUIRES: samples validated. The samples must be in order per stream.
StatusOr<std::vector<Block>> IntegrateAll(std::vector<Sample> samples,
                                          BlockIntegrator::Options options = {});

}  // namespace sed
