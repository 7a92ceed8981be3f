#include "sedmon/observer_hub.h"

#include <gtest/gtest.h>

#include <cstdio>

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

// With a ticker, the subscribers that took events are woken together by one clock: one armed
// tick for all of them, each woken at the tick only if it has events (else it waits, and its
// next event goes out at once); a paused one (may take nothing) is left to come back by itself.
TEST(ObserverHubTest, OneTickWakesEveryBatchingSubscriber) {
  auto hub = std::make_shared<ObserverHub>();
  int arms = 0, wakes_a = 0, wakes_b = 0;
  hub->SetTicker([&] { ++arms; });
  auto a = hub->Subscribe("", [&] { ++wakes_a; });
  auto b = hub->Subscribe("", [&] { ++wakes_b; });
  ASSERT_OK(a.status());
  ASSERT_OK(b.status());
  auto r = hub->Started(1, "r", "s1", v1::Welcome());
  EXPECT_EQ(wakes_a, 1);  // both waiting: the first event wakes them at once
  EXPECT_EQ(wakes_b, 1);
  EXPECT_EQ(arms, 0);
  EXPECT_EQ(TakeAll(a->get()).size(), 1u);
  EXPECT_EQ(arms, 1);
  EXPECT_EQ(TakeAll(b->get()).size(), 1u);
  EXPECT_EQ(arms, 1);  // one clock for both
  for (int i = 0; i < 3; ++i) hub->Decided(r.get(), DecisionAt(i));
  EXPECT_EQ(wakes_a, 1);  // batching: the events do not wake them
  EXPECT_EQ(wakes_b, 1);
  hub->Tick();
  EXPECT_EQ(wakes_a, 2);
  EXPECT_EQ(wakes_b, 2);
  EXPECT_EQ(TakeAll(a->get()).size(), 3u);
  EXPECT_EQ(arms, 2);  // the first take after a tick arms the next
  std::vector<ObserverEventPtr> none;
  (*b)->Take(&none, /*max=*/0);  // b is paused: nothing moved
  EXPECT_TRUE(none.empty());
  EXPECT_EQ(arms, 2);
  hub->Tick();
  EXPECT_EQ(wakes_a, 2);                    // a has nothing: waiting again
  EXPECT_EQ(wakes_b, 2);                    // b is paused, not woken at every tick
  EXPECT_EQ(TakeAll(b->get()).size(), 3u);  // its pause ends: it takes by itself
  EXPECT_EQ(arms, 3);
  hub->Decided(r.get(), DecisionAt(3));
  EXPECT_EQ(wakes_a, 3);  // after a quiet window: at once
  EXPECT_EQ(wakes_b, 2);  // b batches: at the tick
  hub->Tick();
  EXPECT_EQ(wakes_b, 3);
  EXPECT_EQ(TakeAll(a->get()).size(), 1u);
  EXPECT_EQ(TakeAll(b->get()).size(), 1u);
  (*a)->Cancel();
  hub->Tick();  // a cancelled subscriber is not woken
  EXPECT_EQ(wakes_a, 3);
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

// The hub keeps its recent decisions field by field, not as messages: a catch-up must give back
// each one as it was published, every field of it. A field added to sed.v1.Decision fails here
// until the hub keeps it too.
TEST(ObserverHubTest, CatchUpReplaysEveryFieldOfADecision) {
  ASSERT_EQ(v1::Decision::GetDescriptor()->field_count(), 9)
      << "a field was added to sed.v1.Decision: keep it in ObserverHub's RecentDecision";
  auto hub = std::make_shared<ObserverHub>();
  auto a = hub->Started(1, "a", "s1", v1::Welcome());
  std::vector<v1::Decision> sent;
  for (int i = 0; i < 130; ++i) {  // past the ring's size, so that it has wrapped
    v1::Decision d;
    d.set_t(1000.5 + 0.5 * i);
    d.set_t_label(998.5 + 0.5 * i);
    d.set_p_sed(0.01f * static_cast<float>(i % 100) + 1e-7f);
    d.set_label(i % 2);
    d.set_missing_fraction(0.125f * static_cast<float>(i % 8));
    d.set_server_us(17 + i);
    for (int k = 0; k < 4; ++k) d.add_coverage(0.1f * static_cast<float>((i + k) % 11));
    d.set_partial(i % 3 == 0);
    d.set_late_samples(i % 5);
    hub->Decided(a.get(), d);
    sent.push_back(d);
  }
  auto s = hub->Subscribe("", nullptr);
  ASSERT_OK(s.status());
  const auto events = TakeAll(s->get());
  ASSERT_EQ(events.size(), 1 + kObserverCatchUpDecisions);
  EXPECT_EQ(events[0].totals().last_decision().SerializeAsString(),
            sent.back().SerializeAsString());
  for (size_t i = 1; i < events.size(); ++i) {
    const v1::Decision& want = sent[sent.size() - kObserverCatchUpDecisions + i - 1];
    EXPECT_EQ(events[i].decision().SerializeAsString(), want.SerializeAsString()) << "event " << i;
  }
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

// Every event carries its session's true counts; a late subscription's catch-up starts from the
// session's totals, and each replayed decision has its own number, so a late observer counts 200,
// not the 120 it was replayed.
TEST(ObserverHubTest, CatchUpCarriesTheSessionsTrueTotals) {
  auto hub = std::make_shared<ObserverHub>();
  auto a = hub->Started(1, "a", "s1", v1::Welcome());
  uint64_t sed = 0;
  for (int i = 0; i < 200; ++i) {
    v1::Decision d = DecisionAt(0.5 * i);
    d.set_label(i % 3 == 0 ? 1 : 0);
    sed += d.label();
    hub->Decided(a.get(), d);
  }
  auto s = hub->Subscribe("", nullptr);
  ASSERT_OK(s.status());
  const auto events = TakeAll(s->get());
  ASSERT_EQ(events.size(), 1 + kObserverCatchUpDecisions);
  EXPECT_EQ(events[0].kind(), v1::SessionEvent::STARTED);
  EXPECT_TRUE(events[0].catch_up());
  EXPECT_EQ(events[0].totals().decisions(), 200u);
  EXPECT_EQ(events[0].totals().sed_decisions(), sed);
  EXPECT_EQ(events[0].totals().last_decision().t(), 0.5 * 199);
  EXPECT_EQ(events[0].totals().started_unix_time(), events[0].unix_time());
  uint64_t replayed_sed = 0;
  for (size_t i = 1; i < events.size(); ++i) {
    const uint64_t number = 200 - kObserverCatchUpDecisions + i;  // 81 .. 200
    EXPECT_TRUE(events[i].catch_up());
    EXPECT_EQ(events[i].totals().decisions(), number);
    EXPECT_EQ(events[i].decision().t(), 0.5 * static_cast<double>(number - 1));
    replayed_sed += events[i].decision().label();
    // The SED count up to this decision: all of the session's but the replayed ones after it.
    uint64_t later = 0;
    for (size_t j = i + 1; j < events.size(); ++j) later += events[j].decision().label();
    EXPECT_EQ(events[i].totals().sed_decisions(), sed - later);
  }
  EXPECT_GT(replayed_sed, 0u);
  v1::Decision next = DecisionAt(100);
  next.set_label(1);
  hub->Decided(a.get(), next);
  v1::Goodbye bye;
  bye.set_reason("end of session");
  bye.set_decisions_sent(201);
  hub->Ended(a.get(), bye);
  const auto live = TakeAll(s->get());
  ASSERT_EQ(live.size(), 2u);
  EXPECT_FALSE(live[0].catch_up());
  EXPECT_EQ(live[0].totals().decisions(), 201u);
  EXPECT_EQ(live[0].totals().sed_decisions(), sed + 1);
  EXPECT_EQ(live[1].kind(), v1::SessionEvent::ENDED);
  EXPECT_EQ(live[1].totals().decisions(), 201u);
  EXPECT_EQ(live[1].totals().last_decision().t(), 100);
  EXPECT_EQ(live[1].totals().started_unix_time(), events[0].unix_time());
  EXPECT_GE(live[1].unix_time(), live[1].totals().started_unix_time());
}

// The hub keeps the last keep_ended sessions that ended: N + 1 ends keep N, the oldest dropped. A
// subscription that asks for them gets a STARTED and an ENDED for each, oldest first and before
// the open sessions, marked catch_up, with their totals; one that does not ask (as observers did
// before Observe.ended_sessions) gets the open sessions only.
TEST(ObserverHubTest, KeepsTheLastEndedSessionsOldestDropped) {
  constexpr int kKeep = 3;
  auto hub = std::make_shared<ObserverHub>(kDefaultMaxObservers, kKeep);
  for (int i = 0; i <= kKeep; ++i) {  // kKeep + 1 sessions end
    auto session = hub->Started(10 + i, "r" + std::to_string(i), "s", v1::Welcome());
    for (int k = 0; k <= i; ++k) hub->Decided(session.get(), DecisionAt(k));
    v1::Goodbye bye;
    bye.set_reason("end of session");
    bye.set_decisions_sent(static_cast<uint64_t>(i + 1));
    hub->Ended(session.get(), bye);
  }
  EXPECT_EQ(hub->ended_sessions(), static_cast<size_t>(kKeep));
  auto open = hub->Started(99, "open", "s", v1::Welcome());
  hub->Decided(open.get(), DecisionAt(7));

  auto with = hub->Subscribe("", nullptr, kObserverQueueEvents, /*ended_sessions=*/true);
  ASSERT_OK(with.status());
  const auto events = TakeAll(with->get());
  ASSERT_EQ(events.size(), 2u * kKeep + 2);
  for (int i = 0; i < kKeep; ++i) {  // r1, r2, r3: r0, the oldest, was dropped
    const v1::SessionEvent& started = events[2 * static_cast<size_t>(i)];
    const v1::SessionEvent& ended = events[2 * static_cast<size_t>(i) + 1];
    const std::string robot = "r" + std::to_string(i + 1);
    EXPECT_EQ(started.kind(), v1::SessionEvent::STARTED);
    EXPECT_EQ(started.robot_id(), robot);
    EXPECT_EQ(ended.kind(), v1::SessionEvent::ENDED);
    EXPECT_EQ(ended.robot_id(), robot);
    EXPECT_EQ(ended.connection(), static_cast<uint64_t>(11 + i));
    EXPECT_TRUE(started.catch_up());
    EXPECT_TRUE(ended.catch_up());
    EXPECT_EQ(ended.goodbye().reason(), "end of session");
    EXPECT_EQ(ended.totals().decisions(), static_cast<uint64_t>(i + 2));
    EXPECT_EQ(started.totals().decisions(), static_cast<uint64_t>(i + 2));
    EXPECT_EQ(ended.totals().last_decision().t(), i + 1);
  }
  EXPECT_EQ(events[2 * kKeep].robot_id(), "open");
  EXPECT_EQ(events[2 * kKeep + 1].totals().decisions(), 1u);

  auto without = hub->Subscribe("", nullptr);
  ASSERT_OK(without.status());
  const auto open_only = TakeAll(without->get());
  ASSERT_EQ(open_only.size(), 2u);
  EXPECT_EQ(open_only[0].robot_id(), "open");

  // A robot's subscription gets its own ended sessions only; a queue too small for a pair gets
  // neither of its events.
  auto r2 = hub->Subscribe("r2", nullptr, kObserverQueueEvents, true);
  ASSERT_OK(r2.status());
  const auto r2_events = TakeAll(r2->get());
  ASSERT_EQ(r2_events.size(), 2u);
  EXPECT_EQ(r2_events[1].goodbye().decisions_sent(), 3u);
  auto small = hub->Subscribe("", nullptr, /*capacity=*/5, true);
  ASSERT_OK(small.status());
  const auto small_events = TakeAll(small->get());
  ASSERT_EQ(small_events.size(), 4u);  // the open session's 2, then r3's pair; not r2's half
  EXPECT_EQ(small_events[0].robot_id(), "r3");
  EXPECT_EQ(small_events[0].kind(), v1::SessionEvent::STARTED);
}

TEST(ObserverHubTest, KeepingNoEndedSessions) {
  auto hub = std::make_shared<ObserverHub>(kDefaultMaxObservers, /*keep_ended=*/0);
  hub->Started(1, "a", "s1", v1::Welcome()).reset();
  EXPECT_EQ(hub->ended_sessions(), 0u);
  auto s = hub->Subscribe("", nullptr, kObserverQueueEvents, true);
  ASSERT_OK(s.status());
  EXPECT_TRUE(TakeAll(s->get()).empty());
}

// What a kept ended session costs: its STARTED event (the Welcome without its schema) and its
// ENDED event (Goodbye, totals and the last decision), with ids of a typical length. The bound is
// docs/daemon.md's.
TEST(ObserverHubTest, AnEndedSessionKeptIsSmall) {
  auto hub = std::make_shared<ObserverHub>(kDefaultMaxObservers, kMaxKeepEndedSessions);
  v1::Welcome welcome;
  welcome.set_protocol_version(1);
  welcome.set_model_id("lstm-tau5-eta2-3f9a1c0b2d4e6f70");
  welcome.set_tau(5);
  welcome.set_eta(2);
  welcome.set_block_seconds(0.5);
  welcome.set_threshold(0.125);
  welcome.set_daemon_version("0.9.0-g66dc520");
  welcome.set_lateness_s(0.5);
  welcome.set_dialog_features("turn-elapsed");
  welcome.mutable_limits()->set_max_frame_bytes(1 << 20);
  welcome.mutable_limits()->set_idle_timeout_ms(30000);
  welcome.set_stream_grace_s(5);
  for (int stream = 1; stream <= 4; ++stream) welcome.add_reads_streams(v1::Stream(stream));
  welcome.add_schema()->add_values("not kept");
  for (int i = 0; i < 100; ++i) {
    auto s = hub->Started(static_cast<uint64_t>(i), "pepper-lobby-0" + std::to_string(i % 10),
                          "2026-12-20T14:02:11Z-u0035", welcome, "192.168.10.23:51544");
    hub->Decided(s.get(), DecisionAt(1));
    v1::Goodbye bye;
    bye.set_reason("end of session");
    hub->Ended(s.get(), bye);
  }
  ASSERT_EQ(hub->ended_sessions(), 100u);
  const size_t per_session = hub->ended_sessions_bytes() / 100;
  std::printf("an ended session kept: %zu bytes\n", per_session);
  EXPECT_LT(per_session, 1536u);  // 1,054 bytes measured (protobuf 3.21, x86-64)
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
