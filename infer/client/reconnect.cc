#include "sedmon/reconnect.h"

#include <algorithm>
#include <cmath>
#include <string>

namespace sed {

Status ValidateReconnectPolicy(const ReconnectPolicy& policy) {
  if (policy.max_attempts < 0) {
    return Status::InvalidArgument("reconnect policy: max_attempts " +
                                   std::to_string(policy.max_attempts) +
                                   " is negative (0 turns reconnecting off)");
  }
  if (policy.initial_backoff_ms <= 0) {
    return Status::InvalidArgument("reconnect policy: initial_backoff_ms " +
                                   std::to_string(policy.initial_backoff_ms) + " must be above 0");
  }
  if (policy.max_backoff_ms < policy.initial_backoff_ms) {
    return Status::InvalidArgument(
        "reconnect policy: max_backoff_ms " + std::to_string(policy.max_backoff_ms) +
        " is below initial_backoff_ms " + std::to_string(policy.initial_backoff_ms));
  }
  // Written as !(x >= 1) so that NaN is refused too.
  if (!(policy.multiplier >= 1.0) || std::isinf(policy.multiplier)) {
    return Status::InvalidArgument("reconnect policy: multiplier " +
                                   std::to_string(policy.multiplier) +
                                   " must be a finite number of at least 1");
  }
  if (!(policy.jitter >= 0.0 && policy.jitter <= 1.0)) {
    return Status::InvalidArgument("reconnect policy: jitter " + std::to_string(policy.jitter) +
                                   " must be in [0, 1]");
  }
  return Status::Ok();
}

double BackoffCeilingMs(const ReconnectPolicy& policy, int attempt) {
  // Multiplied step by step and capped at each step, so that a large attempt cannot overflow.
  double d = policy.initial_backoff_ms;
  for (int k = 1; k < attempt && d < policy.max_backoff_ms; ++k) d *= policy.multiplier;
  return std::min(d, static_cast<double>(policy.max_backoff_ms));
}

Backoff::Backoff(const ReconnectPolicy& policy)
    : policy_(policy), random_(policy.seed != 0 ? policy.seed : std::random_device{}()) {}

std::optional<std::chrono::milliseconds> Backoff::Next() {
  if (attempts_ >= policy_.max_attempts) return std::nullopt;
  ++attempts_;
  const double d = BackoffCeilingMs(policy_, attempts_);
  std::uniform_real_distribution<double> draw(d * (1.0 - policy_.jitter), d);
  const double ms = policy_.jitter > 0 ? draw(random_) : d;
  return std::chrono::milliseconds(std::llround(ms));
}

void Backoff::Reset() { attempts_ = 0; }

}  // namespace sed
