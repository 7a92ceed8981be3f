#pragma once
// When and how often a client tries to get a lost connection back: ReconnectPolicy (opt-in, off by
// default) and Backoff, the delays between attempts (exponential, capped, with jitter, a bound on
// the attempts of one outage). Pure: no socket, no sleep; the caller waits the delays. Used by
// sed::ReconnectingClient (infer/client/include/sedmon/reconnecting_client.h) and by sed_bench's
// fleet robots; the Python client's sedmon.ReconnectPolicy has the same fields (in seconds) and the
// same formula. Thread-safety: ReconnectPolicy is a value; a Backoff is used by one thread (one per
// connection).

#include <chrono>
#include <cstdint>
#include <optional>
#include <random>

#include "sedmon/status.h"

namespace sed {

struct ReconnectPolicy {
  // Attempts per outage; 0 = off (the default): a lost connection is an error.
  int max_attempts = 0;
  int initial_backoff_ms = 100;  // delay before the first attempt
  int max_backoff_ms = 2000;     // the delay doubles (multiplier) up to this
  double multiplier = 2.0;
  double jitter = 0.5;  // each delay is drawn uniformly from [d * (1 - jitter), d]
  uint64_t seed = 0;    // 0: seeded from std::random_device; tests pass a fixed seed
  bool enabled() const { return max_attempts > 0; }
};

// Validates a policy (InvalidArgument naming the field): attempts >= 0, 0 < initial <= max,
// multiplier >= 1, 0 <= jitter <= 1.
Status ValidateReconnectPolicy(const ReconnectPolicy& policy);

// The undrawn delay d before attempt `attempt` (1-based): min(max_backoff_ms, initial_backoff_ms *
// multiplier^(attempt - 1)), in ms. The drawn delay lies in [d * (1 - jitter), d].
double BackoffCeilingMs(const ReconnectPolicy& policy, int attempt);

class Backoff {  // not thread-safe; one per connection
 public:
  // REQUIRES: ValidateReconnectPolicy(policy).ok().
  explicit Backoff(const ReconnectPolicy& policy);

  // The delay before the next attempt, drawn in [d * (1 - jitter), d] (BackoffCeilingMs) and
  // rounded to the millisecond; nullopt once max_attempts are used (at once when the policy is
  // off).
  std::optional<std::chrono::milliseconds> Next();
  // After a successful reconnect: the next outage starts again at initial_backoff_ms with
  // max_attempts attempts. The random stream goes on (a fixed seed still gives a fixed sequence).
  void Reset();
  // Attempts made (delays Next returned) since the last Reset.
  int attempts() const { return attempts_; }

 private:
  ReconnectPolicy policy_;
  int attempts_ = 0;
  std::mt19937_64 random_;
};

}  // namespace sed
