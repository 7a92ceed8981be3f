#pragma once
// Observation windows over integrated blocks (paper, section 5.4). For an observation window tau
// and a buffer eta (seconds, multiples of kBlockSeconds, tau >= eta), the window of block t holds
// blocks t - tau ... t, that is tau / 0.5 + 1 blocks, and its decision is about block t - eta.
// WindowAssembler is the streaming side (the daemon): it keeps the last blocks of a session and
// says when a full window exists; train/eval/include/sedmon/windows.h builds the same windows from
// a whole interaction. Thread-safety: values; one assembler per session.

#include <algorithm>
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
  const Block& last() const { return blocks_.back(); }
  const WindowSpec& spec() const { return spec_; }

 private:
  WindowSpec spec_;
  std::deque<Block> blocks_;
};

}  // namespace sed
