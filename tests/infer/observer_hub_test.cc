#include "sedmon/observer_hub.h"

#include <gtest/gtest.h>

#include "tests/status_testing.h"

namespace sed {
namespace {

v1::Decision DecisionAt(double t) {
  v1::Decision d;
  d.set_t(t);
  d.set_p_sed(0.25f);
  return d;
}

std::vector<v1::SessionEvent> TakeAll(ObserverHub::Subscription* s, bool* open = nullptr) {
  std::vector<v1::SessionEvent> out;
  const bool o = s->Take(&out, 1 << 20);
  if (open) *open = o;
  return out;
}

TEST(ObserverHubTest, SubscriberGetsWhatItMatchesInOrder) {
  auto hub = std::make_shared<ObserverHub>();
  int wakes = 0;
  auto all = hub->Subscribe("", [&] { ++wakes; });
  auto only_b = hub->Subscribe("b", nullptr);
  ASSERT_OK(all.status());
  ASSERT_OK(only_b.status());
  auto a = hub->Started(1, "a", "s1", v1::Welcome());
  auto b = hub->Started(2, "b", "s2", v1::Welcome());
  hub->Decided(a.get(), DecisionAt(1));
  hub->Decided(b.get(), DecisionAt(2));
  v1::Goodbye bye;
  bye.set_reason("end of session");
  hub->Ended(a.get(), bye);
  hub->Decided(a.get(), DecisionAt(3));  // after its end: nothing
  const auto events = TakeAll(all->get());
  ASSERT_EQ(events.size(), 5u);
  EXPECT_EQ(events[0].kind(), v1::SessionEvent::STARTED);
  EXPECT_EQ(events[2].connection(), 1u);
  EXPECT_EQ(events[2].decision().t(), 1);
  EXPECT_EQ(events[3].robot_id(), "b");
  EXPECT_EQ(events[4].kind(), v1::SessionEvent::ENDED);
  EXPECT_EQ(events[4].goodbye().reason(), "end of session");
  EXPECT_EQ(wakes, 1);  // woken when its queue stopped being empty, not per event
  const auto b_events = TakeAll(only_b->get());
  ASSERT_EQ(b_events.size(), 2u);
  EXPECT_EQ(b_events[1].decision().t(), 2);
}

TEST(ObserverHubTest, CatchUpHasOpenSessionsAndTheirLastMinute) {
  auto hub = std::make_shared<ObserverHub>();
  auto a = hub->Started(1, "a", "s1", v1::Welcome());
  for (int i = 0; i < 200; ++i) hub->Decided(a.get(), DecisionAt(0.5 * i));
  auto ended = hub->Started(2, "c", "s3", v1::Welcome());
  ended.reset();  // closed without Ended: ended by the handle, "closed"
  auto s = hub->Subscribe("", nullptr);
  ASSERT_OK(s.status());
  const auto events = TakeAll(s->get());
  ASSERT_EQ(events.size(), 1 + kObserverCatchUpDecisions);
  EXPECT_EQ(events[0].robot_id(), "a");
  EXPECT_EQ(events[1].decision().t(), 0.5 * (200 - kObserverCatchUpDecisions));
  EXPECT_EQ(events.back().decision().t(), 0.5 * 199);
}

TEST(ObserverHubTest, FullSubscriptionIsDroppedWithItsReason) {
  auto hub = std::make_shared<ObserverHub>();
  auto s = hub->Subscribe("", nullptr, /*capacity=*/3);
  ASSERT_OK(s.status());
  auto a = hub->Started(1, "a", "s1", v1::Welcome());
  for (int i = 0; i < 10; ++i) hub->Decided(a.get(), DecisionAt(i));
  bool open = true;
  EXPECT_TRUE(TakeAll(s->get(), &open).empty());  // what it held went with it
  EXPECT_FALSE(open);
  EXPECT_TRUE((*s)->fell_behind());
  EXPECT_NE((*s)->reason().find("fell behind"), std::string::npos);
  EXPECT_EQ(hub->dropped(), 1u);
  (*s)->Cancel();
  EXPECT_EQ(hub->observers(), 0u);
}

TEST(ObserverHubTest, LimitAndClose) {
  auto hub = std::make_shared<ObserverHub>(/*max_observers=*/1);
  auto first = hub->Subscribe("", nullptr);
  ASSERT_OK(first.status());
  auto second = hub->Subscribe("", nullptr);
  EXPECT_EQ(second.status().code(), StatusCode::kResourceExhausted);
  hub->Close();
  bool open = true;
  TakeAll(first->get(), &open);
  EXPECT_FALSE(open);
  EXPECT_FALSE((*first)->fell_behind());
  EXPECT_EQ((*first)->reason(), "daemon stopping");
  EXPECT_EQ(hub->Subscribe("", nullptr).status().code(), StatusCode::kFailedPrecondition);
}

}  // namespace
}  // namespace sed
