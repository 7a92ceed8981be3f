#include "sedmon/observer_hub.h"

#include <gtest/gtest.h>

#include "sedmon/frame_codec.h"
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
  std::vector<ObserverEventPtr> taken;
  const bool o = s->Take(&taken, 1 << 20);
  if (open) *open = o;
  std::vector<v1::SessionEvent> out;
  for (const ObserverEventPtr& e : taken) out.push_back(e->event());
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
  EXPECT_EQ(wakes, 1);  // woken once while waiting, not per event
  const auto b_events = TakeAll(only_b->get());
  ASSERT_EQ(b_events.size(), 2u);
  EXPECT_EQ(b_events[1].decision().t(), 2);
}

// Every subscription gets the same event, built and framed once: the frame is ServerMessage{event}.
TEST(ObserverHubTest, EachEventIsEncodedOnceForEverySubscription) {
  auto hub = std::make_shared<ObserverHub>();
  auto first = hub->Subscribe("", nullptr);
  auto second = hub->Subscribe("", nullptr);
  ASSERT_OK(first.status());
  ASSERT_OK(second.status());
  auto a = hub->Started(1, "a", "s1", v1::Welcome());
  hub->Decided(a.get(), DecisionAt(4.5));
  std::vector<ObserverEventPtr> x, y;
  (*first)->Take(&x, 10);
  (*second)->Take(&y, 10);
  ASSERT_EQ(x.size(), 2u);
  ASSERT_EQ(y.size(), 2u);
  EXPECT_EQ(x[0], y[0]);
  EXPECT_EQ(x[1], y[1]);
  Frame frame;
  std::string error;
  const auto* bytes = reinterpret_cast<const uint8_t*>(x[1]->frame.data());
  ASSERT_EQ(DecodeFrame(bytes, bytes + x[1]->frame.size(), &frame, &error), DecodeResult::kGood);
  EXPECT_EQ(frame.consumed, x[1]->frame.size());
  v1::ServerMessage m;
  ASSERT_TRUE(m.ParseFromArray(frame.payload, static_cast<int>(frame.size)));
  EXPECT_EQ(m.event().kind(), v1::SessionEvent::DECISION);
  EXPECT_EQ(m.event().robot_id(), "a");
  EXPECT_EQ(m.event().decision().t(), 4.5);
  EXPECT_EQ(m.SerializeAsString(), x[1]->message.SerializeAsString());
}

// A subscriber that took something is not woken per event: it comes back by itself (a batching
// window), and only a Take that finds the queue empty makes the next event wake it.
TEST(ObserverHubTest, WokenOnlyAfterATakeThatFoundNothing) {
  auto hub = std::make_shared<ObserverHub>();
  int wakes = 0;
  auto s = hub->Subscribe("", [&] { ++wakes; });
  ASSERT_OK(s.status());
  auto a = hub->Started(1, "a", "s1", v1::Welcome());
  EXPECT_EQ(wakes, 1);
  EXPECT_EQ(TakeAll(s->get()).size(), 1u);
  for (int i = 0; i < 5; ++i) hub->Decided(a.get(), DecisionAt(i));
  EXPECT_EQ(wakes, 1);  // it took something last time: it comes back without a wake-up
  std::vector<ObserverEventPtr> some;
  (*s)->Take(&some, /*max=*/0);  // a paused subscriber: nothing moved, the queue not empty
  hub->Decided(a.get(), DecisionAt(5));
  EXPECT_EQ(wakes, 1);
  const auto events = TakeAll(s->get());
  ASSERT_EQ(events.size(), 6u);
  for (int i = 0; i < 6; ++i) EXPECT_EQ(events[static_cast<size_t>(i)].decision().t(), i);
  EXPECT_TRUE(TakeAll(s->get()).empty());  // found nothing: waiting
  hub->Decided(a.get(), DecisionAt(6));
  EXPECT_EQ(wakes, 2);
  hub->Decided(a.get(), DecisionAt(7));
  EXPECT_EQ(wakes, 2);
  hub->Close();  // the end always wakes
  EXPECT_EQ(wakes, 3);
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

// Catch-up larger than the queue keeps its newest part, in publishing order.
TEST(ObserverHubTest, CatchUpLargerThanTheQueueKeepsItsNewestPart) {
  auto hub = std::make_shared<ObserverHub>();
  auto a = hub->Started(1, "a", "s1", v1::Welcome());
  auto b = hub->Started(2, "b", "s2", v1::Welcome());
  for (int i = 0; i < 10; ++i) hub->Decided(a.get(), DecisionAt(i));
  for (int i = 0; i < 10; ++i) hub->Decided(b.get(), DecisionAt(100 + i));
  auto s = hub->Subscribe("", nullptr, /*capacity=*/13);
  ASSERT_OK(s.status());
  const auto events = TakeAll(s->get());
  ASSERT_EQ(events.size(), 13u);
  EXPECT_EQ(events[0].robot_id(), "a");  // a's last two decisions, then b's start and ten
  EXPECT_EQ(events[0].decision().t(), 8);
  EXPECT_EQ(events[1].decision().t(), 9);
  EXPECT_EQ(events[2].kind(), v1::SessionEvent::STARTED);
  EXPECT_EQ(events[2].robot_id(), "b");
  EXPECT_EQ(events[3].decision().t(), 100);
  EXPECT_EQ(events[12].decision().t(), 109);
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
