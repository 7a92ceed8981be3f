#pragma once
// What a client sends again after a reconnect, so that the new session rebuilds the observation
// window and no decision is lost (docs/daemon.md, "Reconnecting"). The buffer keeps, in the order
// they were given, the samples of every block that a decision not yet received may still read:
// blocks from (last decision's block - window blocks + 2) on, where a window is tau / block + 1
// blocks (Welcome.tau, Welcome.block_seconds). Sent again in that order, they give the new
// session's integrator the same blocks bit for bit (block_integrator.h), so its first full window
// is the one after the last decision received, and its decision equals the lost daemon's. The
// bound: those blocks plus the open ones (tau + lateness + a block of samples) while decisions
// come; at most max_samples while they do not (a daemon away for long), the oldest whole blocks
// dropped first and counted (the decisions whose windows held them are then not rebuilt).
// Decisions: Decided(t) says whether a decision is new (above every t seen), so a decision the
// new session makes again is not reported twice. A block with no sample of any stream at the
// start of the kept span (every tool silent) is not rebuilt: the new session's window starts at
// its first sample. Pure: no socket, no clock. Thread-safety: none; one per session timeline.

#include <cstddef>
#include <cstdint>
#include <deque>
#include <optional>

#include "sedmon/sed.pb.h"

namespace sed {

// Samples a ReplayBuffer keeps at most (about 6 minutes of the four streams at their usual rates,
// some 10 MB): the bound while no decision trims it.
constexpr size_t kMaxReplaySamples = 50000;

class ReplayBuffer {
 public:
  explicit ReplayBuffer(size_t max_samples = kMaxReplaySamples) : max_samples_(max_samples) {}

  // The session's window, from its Welcome (tau, block_seconds); again after each reconnect (a
  // new model's longer window cannot bring back samples already trimmed). Until called, nothing
  // is trimmed but by max_samples; a decision given before is applied now.
  void Configure(const v1::Welcome& welcome);
  // A sample given to the session (sent, or to be sent once connected), in sending order. False
  // (not kept) when its block is before every block a decision to come reads: the daemon has
  // closed that block (a sample for it would be late), or it was decided before a --resume.
  bool Add(const v1::Sample& sample);
  // A decision read. True when it is new: its t is above every t given before; false for one the
  // caller has already had (a new session's first decisions after a replay), to be skipped. A new
  // decision trims the samples no later decision reads.
  bool Decided(double t);
  // Forgets samples and decisions: a new timeline (the tools restarted, a new session id).
  void Clear();

  // The samples to send again to a new session, oldest first.
  const std::deque<v1::Sample>& samples() const { return samples_; }
  // The t of the newest decision given to Decided; nullopt before the first.
  const std::optional<double>& last_decision_t() const { return last_decision_t_; }
  // Samples dropped over max_samples since construction or Clear.
  uint64_t dropped() const { return dropped_; }
  // The first block a decision not yet received may read (INT64_MIN: every block is kept).
  int64_t keep_from_block() const { return keep_from_; }
  // For a new session's Hello.complete_from_t: the start of the first block kept whole (every
  // sample of a block at or after keep_from_block was kept, so a session fed samples() has all of
  // that block's); nullopt while every block is kept (the session's own start decides).
  std::optional<double> complete_from_t() const;
  int window_blocks() const { return window_blocks_; }

 private:
  int64_t BlockOf(double t) const;
  // Drops the samples of blocks before keep_from_.
  void Trim();
  // keep_from_ for a decision at t (REQUIRES: configured).
  void TrimAfter(double t);

  size_t max_samples_;
  double block_seconds_ = 0.5;
  int window_blocks_ = 0;  // 0: not configured
  std::deque<v1::Sample> samples_;
  std::optional<double> last_decision_t_;
  int64_t keep_from_ = INT64_MIN;
  uint64_t dropped_ = 0;
};

}  // namespace sed
