#include "sedmon/reconnect.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "tests/status_testing.h"

namespace sed {
namespace {

using std::chrono::milliseconds;

ReconnectPolicy Policy(int attempts, double jitter = 0.0, uint64_t seed = 7) {
  ReconnectPolicy p;
  p.max_attempts = attempts;
  p.initial_backoff_ms = 100;
  p.max_backoff_ms = 2000;
  p.multiplier = 2.0;
  p.jitter = jitter;
  p.seed = seed;
  return p;
}

std::vector<int64_t> Delays(Backoff* b) {
  std::vector<int64_t> out;
  while (auto d = b->Next()) out.push_back(d->count());
  return out;
}

TEST(ReconnectPolicyTest, DefaultIsOffAndValid) {
  ReconnectPolicy p;
  EXPECT_FALSE(p.enabled());
  EXPECT_OK(ValidateReconnectPolicy(p));
  Backoff b(p);
  EXPECT_EQ(b.Next(), std::nullopt);  // off: no attempt at all
  EXPECT_EQ(b.attempts(), 0);
}

TEST(ReconnectPolicyTest, EachBoundIsCrossedAndNamed) {
  struct Case {
    void (*set)(ReconnectPolicy*);
    const char* field;
  };
  const Case bad[] = {
      {[](ReconnectPolicy* p) { p->max_attempts = -1; }, "max_attempts"},
      {[](ReconnectPolicy* p) { p->initial_backoff_ms = 0; }, "initial_backoff_ms"},
      {[](ReconnectPolicy* p) { p->initial_backoff_ms = -5; }, "initial_backoff_ms"},
      {[](ReconnectPolicy* p) { p->max_backoff_ms = 99; }, "max_backoff_ms"},
      {[](ReconnectPolicy* p) { p->multiplier = 0.99; }, "multiplier"},
      {[](ReconnectPolicy* p) { p->multiplier = std::nan(""); }, "multiplier"},
      {[](ReconnectPolicy* p) { p->multiplier = std::numeric_limits<double>::infinity(); },
       "multiplier"},
      {[](ReconnectPolicy* p) { p->jitter = -0.01; }, "jitter"},
      {[](ReconnectPolicy* p) { p->jitter = 1.01; }, "jitter"},
      {[](ReconnectPolicy* p) { p->jitter = std::nan(""); }, "jitter"},
  };
  for (const Case& c : bad) {
    ReconnectPolicy p = Policy(3);
    c.set(&p);
    const Status s = ValidateReconnectPolicy(p);
    EXPECT_EQ(s.code(), StatusCode::kInvalidArgument) << c.field;
    EXPECT_NE(s.message().find(c.field), std::string::npos) << s.message();
  }
  // The edges themselves are valid.
  ReconnectPolicy edge = Policy(0);
  edge.initial_backoff_ms = edge.max_backoff_ms = 1;
  edge.multiplier = 1.0;
  edge.jitter = 1.0;
  EXPECT_OK(ValidateReconnectPolicy(edge));
  edge.jitter = 0.0;
  EXPECT_OK(ValidateReconnectPolicy(edge));
}

TEST(BackoffTest, GrowsByTheMultiplierUpToTheCap) {
  Backoff b(Policy(8));
  EXPECT_EQ(Delays(&b), (std::vector<int64_t>{100, 200, 400, 800, 1600, 2000, 2000, 2000}));
  ReconnectPolicy slow = Policy(4);
  slow.multiplier = 1.5;
  Backoff s(slow);
  EXPECT_EQ(Delays(&s), (std::vector<int64_t>{100, 150, 225, 338}));  // 337.5 rounded
  EXPECT_DOUBLE_EQ(BackoffCeilingMs(Policy(1), 1), 100);
  EXPECT_DOUBLE_EQ(BackoffCeilingMs(Policy(1), 5), 1600);
  EXPECT_DOUBLE_EQ(BackoffCeilingMs(Policy(1), 1000000), 2000);  // no overflow far past the cap
}

TEST(BackoffTest, NulloptAfterMaxAttemptsAndResetStartsAgain) {
  Backoff b(Policy(3));
  EXPECT_EQ(b.Next(), milliseconds(100));
  EXPECT_EQ(b.attempts(), 1);
  EXPECT_EQ(b.Next(), milliseconds(200));
  EXPECT_EQ(b.Next(), milliseconds(400));
  EXPECT_EQ(b.attempts(), 3);
  EXPECT_EQ(b.Next(), std::nullopt);
  EXPECT_EQ(b.Next(), std::nullopt);  // and stays so
  EXPECT_EQ(b.attempts(), 3);
  b.Reset();
  EXPECT_EQ(b.attempts(), 0);
  EXPECT_EQ(b.Next(), milliseconds(100));  // the next outage starts at the initial delay
  EXPECT_EQ(b.attempts(), 1);
}

TEST(BackoffTest, JitterStaysInItsRange) {
  for (double jitter : {0.1, 0.5, 1.0}) {
    Backoff b(Policy(20, jitter, /*seed=*/0));  // random_device: any draw must be in range
    for (int attempt = 1; attempt <= 20; ++attempt) {
      const auto d = b.Next();
      ASSERT_TRUE(d.has_value());
      const double ceiling = BackoffCeilingMs(Policy(20), attempt);
      EXPECT_GE(d->count(), std::floor(ceiling * (1 - jitter))) << jitter << " " << attempt;
      EXPECT_LE(d->count(), ceiling) << jitter << " " << attempt;
    }
  }
  // Over many draws the delays spread over the range rather than sitting at one end.
  Backoff b(Policy(1, 0.5, /*seed=*/11));
  int64_t low = 1000, high = 0;
  for (int i = 0; i < 200; ++i) {
    b.Reset();
    const int64_t d = b.Next()->count();
    low = std::min(low, d);
    high = std::max(high, d);
  }
  EXPECT_LE(low, 55);
  EXPECT_GE(high, 95);
}

TEST(BackoffTest, AFixedSeedGivesTheSameDelays) {
  Backoff a(Policy(10, 0.5, /*seed=*/42)), b(Policy(10, 0.5, /*seed=*/42)),
      c(Policy(10, 0.5, /*seed=*/43));
  const std::vector<int64_t> da = Delays(&a), db = Delays(&b), dc = Delays(&c);
  EXPECT_EQ(da, db);
  EXPECT_NE(da, dc);
  EXPECT_EQ(da.size(), 10u);
}

}  // namespace
}  // namespace sed
