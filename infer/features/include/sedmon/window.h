#pragma once
// Observation windows over integrated blocks (paper, section 5.4). For an observation window tau
// and a buffer eta (seconds, multiples of kBlockSeconds, tau >= eta), the window of block t holds
// blocks t - tau ... t, that is tau / 0.5 + 1 blocks, and its decision is about block t - eta.
// WindowAssembler is the streaming side (the daemon): it keeps the last blocks of a session and
// says when a full window exists; train/eval/include/sedmon/windows.h builds the same windows from
// a whole interaction. Thread-safety: values; one assembler per session.

#include <algorithm>
#include <array>
#include <cstdint>
#include <deque>
#include <vector>

#include "sedmon/block_integrator.h"
#include "sedmon/status.h"

namespace sed {

struct WindowSpec {
  double tau = 5.0;
  double eta = 2.0;
  int blocks() const;       // tau / 0.5 + 1
  int eta_blocks() const;   // eta / 0.5
  Status Validate() const;  // multiples of 0.5, 0 <= eta <= tau
};
StatusOr<WindowSpec> MakeWindowSpec(double tau, double eta);

// The one window layout, used by the daemon's WindowAssembler, train/eval/include/sedmon/windows.h
// and the tests: `blocks` consecutive blocks from `first`, row-major [blocks x 96], into out;
// returns the end.
template <typename BlockIterator>
float* CopyWindow(BlockIterator first, int blocks, float* out) {
  for (int k = 0; k < blocks; ++k, ++first) {
    out = std::copy(first->features.begin(), first->features.end(), out);
  }
  return out;
}

// What a window was made from, for the decision's reader: per stream (kAllStreams order) the share
// of its blocks with at least one sample of that stream, whether one of them is partial (began
// before the sender's samples), and the samples dropped as late in its blocks. One definition for
// the daemon's decisions and the offline ones (train_sed predict).
struct WindowProvenance {
  std::array<float, kNumStreams> coverage{};
  bool partial = false;
  uint32_t late = 0;
};
template <typename BlockIterator>
WindowProvenance ProvenanceOf(BlockIterator first, int blocks) {
  WindowProvenance p;
  std::array<int, kNumStreams> with{};
  for (int k = 0; k < blocks; ++k, ++first) {
    for (int s = 0; s < kNumStreams; ++s) with[s] += first->samples[s] > 0 ? 1 : 0;
    p.partial = p.partial || first->partial;
    p.late += first->late;
  }
  for (int s = 0; s < kNumStreams; ++s) {
    p.coverage[s] = blocks > 0 ? static_cast<float>(with[s]) / static_cast<float>(blocks) : 0.0f;
  }
  return p;
}

// The last spec.blocks() closed blocks of a session, oldest first. Blocks arrive contiguously from
// the BlockIntegrator, so a window is full once blocks() of them have arrived.
class WindowAssembler {
 public:
  explicit WindowAssembler(const WindowSpec& spec) : spec_(spec) {}
  // Adds the next closed block; returns true when a full window ends at it.
  bool Push(const Block& block);
  // REQUIRES: the last Push returned true. Copies the window, [blocks() x 96] row-major, into out.
  void CopyWindow(float* out) const;
  // Share of missing values in the current window.
  double MissingFraction() const;
  // The current window's provenance (ProvenanceOf).
  WindowProvenance Provenance() const;
  // A sample of block `index` was dropped as late: counted in that block if the assembler still
  // holds it (later windows that hold it say so).
  void CountLate(int64_t index);
  const Block& last() const { return blocks_.back(); }
  const WindowSpec& spec() const { return spec_; }

 private:
  WindowSpec spec_;
  std::deque<Block> blocks_;
  std::deque<double> missing_;  // blocks_[k].MissingFraction(), computed once at Push
};

}  // namespace sed
