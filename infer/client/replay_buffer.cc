#include "sedmon/replay_buffer.h"

#include <algorithm>
#include <cmath>

namespace sed {

int64_t ReplayBuffer::BlockOf(double t) const {
  // The integrator's own formula (block_integrator.cc BlockIndexOf), with the Welcome's block.
  return static_cast<int64_t>(std::floor(t / block_seconds_));
}

std::optional<double> ReplayBuffer::complete_from_t() const {
  if (keep_from_ == INT64_MIN) return std::nullopt;
  int64_t first = keep_from_;
  if (!samples_.empty()) first = std::max(first, BlockOf(samples_.front().t()));
  return static_cast<double>(first) * block_seconds_;
}

void ReplayBuffer::Configure(const v1::Welcome& welcome) {
  if (welcome.block_seconds() > 0) block_seconds_ = welcome.block_seconds();
  window_blocks_ = static_cast<int>(std::lround(welcome.tau() / block_seconds_)) + 1;
  if (last_decision_t_) TrimAfter(*last_decision_t_);
}

void ReplayBuffer::TrimAfter(double t) {
  // The next decision is about block BlockOf(t) + 1; its window starts window_blocks_ - 1 blocks
  // before that.
  const int64_t from = BlockOf(t) + 2 - window_blocks_;
  if (from > keep_from_) {
    keep_from_ = from;
    Trim();
  }
}

bool ReplayBuffer::Add(const v1::Sample& sample) {
  if (BlockOf(sample.t()) < keep_from_) return false;  // no decision to come reads it
  samples_.push_back(sample);
  while (samples_.size() > max_samples_) {
    // Whole blocks go, the oldest first: a block kept is a whole block, so a rebuilt window is
    // either right or not rebuilt (too few blocks), never made of a part of a block.
    keep_from_ = std::max(keep_from_, BlockOf(samples_.front().t()) + 1);
    const size_t before = samples_.size();
    Trim();
    dropped_ += before - samples_.size();
  }
  return true;
}

bool ReplayBuffer::Decided(double t) {
  if (last_decision_t_ && !(t > *last_decision_t_)) return false;
  last_decision_t_ = t;
  if (window_blocks_ > 0) TrimAfter(t);
  return true;
}

void ReplayBuffer::Trim() {
  samples_.erase(
      std::remove_if(samples_.begin(), samples_.end(),
                     [this](const v1::Sample& s) { return BlockOf(s.t()) < keep_from_; }),
      samples_.end());
}

void ReplayBuffer::Clear() {
  samples_.clear();
  last_decision_t_.reset();
  keep_from_ = INT64_MIN;
  dropped_ = 0;
}

}  // namespace sed
