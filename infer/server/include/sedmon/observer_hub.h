#pragma once
// The daemon's fan-out of session events to observers (proto/sed.proto Observe, SessionEvent):
// robot connections publish their session's start, decisions and end; each observer (a TCP
// observer connection, the HTTP live page's event stream) holds a Subscription and takes what was
// published for it.
//
// An event is built and encoded once (an ObserverEvent: the ServerMessage and its frame), before
// the hub's lock, and shared by every subscription it matches: publishing queues a pointer per
// subscription, so that ten observers cost ten pointers, not ten copies and ten encodings.
// Publishing never waits for an observer: the pointer is queued under the hub's lock and the
// subscriber is woken if it is waiting (its `wake`, which must only post work to the subscriber's
// own executor). A subscriber is waiting from Subscribe until its first wake-up, and again after
// each Take that found nothing. One that took something is batching: it is not woken by the events
// but by the hub's next Tick(), one clock for every subscriber (SetTicker: the server's, once per
// batching window, kObserverBatchMs), so that each observer gets a window's events in one write
// and all observers' writes share one turn of the loop; a Tick that finds its queue empty makes it
// waiting again, so that an event after a quiet window goes out at once. Without a ticker a
// batching subscriber comes back by itself. A subscription whose queue passes its capacity is
// dropped on the spot, with the reason, and its subscriber is woken to learn it. With no
// subscriber, a decision costs one uncontended lock of its own session (the catch-up ring) and is
// not encoded. A new subscription starts with catch-up: a STARTED event and the recent decisions of
// every open session it matches, so that a page opened mid-session shows the last minute; and, when
// asked (Observe.ended_sessions, the live page), first a STARTED and an ENDED event for each of the
// last keep_ended sessions that ended. Every event carries its session's true totals
// (SessionEvent.totals: a DECISION its own number), so that a late observer counts what the robot
// got, not what it was replayed; catch-up events are marked catch_up.
// Memory: an open session holds its STARTED event and up to kObserverCatchUpDecisions decisions;
// an ended one kept holds its STARTED and ENDED events only (about 1 KiB with a typical model id,
// robot id and session id: ended_sessions_bytes(), tests/infer/observer_hub_test.cc).
// Ownership: the hub is shared (std::shared_ptr) by the server and its connections; a
// PublishedSession handle is owned by the robot connection that publishes it, a Subscription by
// its subscriber; an ObserverEvent by every queue and subscriber holding it (immutable).
// Thread-safety: every member may be called from any thread.

#include <array>
#include <atomic>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "sedmon/sed.pb.h"
#include "sedmon/status.h"

namespace sed {

// Decisions kept per open session for catch-up: 60 s of 500 ms blocks.
constexpr size_t kObserverCatchUpDecisions = 120;
// Events a subscription may hold before its subscriber takes them; past that it is dropped.
constexpr size_t kObserverQueueEvents = 4096;
constexpr int kDefaultMaxObservers = 16;
// Ended sessions kept for the catch-up (sed_daemon --keep-ended-sessions); at most
// kMaxKeepEndedSessions, whose two events each fit in an observer's queue with room to spare.
constexpr int kDefaultKeepEndedSessions = 50;
constexpr int kMaxKeepEndedSessions = 1000;
// The batching window, the server's Tick period while a subscriber batches (the default of
// sed_daemon --observer-batch-ms): a busy fleet's events reach each observer in one write per
// window, not one per event, and every observer's write in the same turn of the loop; an event
// after a quiet window goes out at once. What an observer sees is at most this late.
constexpr int kObserverBatchMs = 10;
constexpr int kMaxObserverBatchMs = 1000;
// SO_SNDBUF of an observer's connection (infer/server/connection.cc).
constexpr int kObserverSendBufferBytes = 64 * 1024;

// One published event, encoded once for every subscription that takes it. Immutable once shared.
struct ObserverEvent {
  v1::ServerMessage message;  // message.event() is the SessionEvent
  std::string frame;          // message as one frame (sedmon/frame_codec.h), as observers get it
  const v1::SessionEvent& event() const { return message.event(); }
};
using ObserverEventPtr = std::shared_ptr<const ObserverEvent>;

class ObserverHub : public std::enable_shared_from_this<ObserverHub> {
 public:
  class PublishedSession;
  class Subscription;

  // Made with std::make_shared (handles keep the hub alive). keep_ended: the ended sessions kept
  // for catch-ups (0: none), clamped to [0, kMaxKeepEndedSessions].
  explicit ObserverHub(int max_observers = kDefaultMaxObservers,
                       int keep_ended = kDefaultKeepEndedSessions);

  // A robot session was welcomed (connection: the daemon's connection id). The returned handle
  // publishes its decisions and its end; its destruction without Ended() ends it with reason
  // "closed". REQUIRES: one session's Decided and Ended calls are serialised (its connection's
  // strand), so that its decisions are numbered in order.
  std::shared_ptr<PublishedSession> Started(uint64_t connection, const std::string& robot_id,
                                            const std::string& session_id,
                                            const v1::Welcome& welcome,
                                            const std::string& peer = "");
  void Decided(PublishedSession* session, const v1::Decision& decision);
  void Ended(PublishedSession* session, const v1::Goodbye& goodbye);

  // robot_id empty: every session. wake: called, from the publishing thread under the hub's lock,
  // when an event is queued while the subscriber is waiting (see above), and when the subscription
  // ends; it must not call back into the hub.
  // ended_sessions: the catch-up starts with the kept ended sessions (Observe.ended_sessions).
  // RESOURCE_EXHAUSTED when max_observers subscriptions are open; FAILED_PRECONDITION after
  // Close().
  StatusOr<std::shared_ptr<Subscription>> Subscribe(const std::string& robot_id,
                                                    std::function<void()> wake,
                                                    size_t capacity = kObserverQueueEvents,
                                                    bool ended_sessions = false);
  // Every subscription ends (reason "daemon stopping") and no new one is taken.
  void Close();

  // The batching clock (see above). arm_tick is called, under the hub's lock (so it must only
  // post), when a subscriber starts batching and no tick is armed; it must make Tick() run once,
  // the batching window later. Empty: no clock (batching subscribers come back by themselves).
  void SetTicker(std::function<void()> arm_tick);
  // Wakes every batching subscriber that has events; the others wait for their next event.
  void Tick();

  size_t observers() const;
  size_t ended_sessions() const;        // kept now, at most keep_ended
  size_t ended_sessions_bytes() const;  // their memory (the events' SpaceUsedLong and the list's)
  uint64_t dropped() const { return dropped_.load(std::memory_order_relaxed); }

 private:
  friend class Subscription;
  void Publish(const ObserverEventPtr& event);  // REQUIRES: mu_ held
  void ArmTick();                               // REQUIRES: mu_ held
  void Unsubscribe(Subscription* s);

  // A session that ended, as the catch-up replays it (the events as published, catch_up unset).
  struct EndedSession {
    v1::SessionEvent started, ended;
  };

  const int max_observers_;
  const size_t keep_ended_;
  // Guards sessions_, ended_, subs_, closed_ and every subscription's queue.
  mutable std::mutex mu_;
  std::map<uint64_t, PublishedSession*> sessions_;  // open sessions, by connection
  std::deque<EndedSession> ended_;                  // the last keep_ended_, oldest first
  std::vector<Subscription*> subs_;
  bool closed_ = false;
  std::function<void()> arm_tick_;   // SetTicker's
  bool tick_armed_ = false;          // arm_tick_ called, Tick not yet run
  std::atomic<int> subscribers_{0};  // subs_.size(), read without mu_ on the decision path
  std::atomic<uint64_t> dropped_{0};
};

class ObserverHub::PublishedSession {
 public:
  ~PublishedSession();

 private:
  friend class ObserverHub;
  PublishedSession(std::shared_ptr<ObserverHub> hub, v1::SessionEvent started)
      : hub_(std::move(hub)), started_(std::move(started)) {}
  const v1::SessionEvent& started() const { return started_; }
  // REQUIRES: mu_ held. Counts d and keeps it for catch-ups.
  void Remember(const v1::Decision& d);
  // REQUIRES: mu_ held. The counts so far, the start's time and the newest decision.
  v1::SessionTotals Totals() const;
  std::shared_ptr<ObserverHub> hub_;
  // Kind STARTED, also each catch-up's (encoded then); its ids head every event.
  const v1::SessionEvent started_;
  // Guards recent_, decisions_, sed_decisions_, ended_. Lock order: the hub's mu_ first when both
  // are held.
  std::mutex mu_;
  // A Decision's fields by value: keeping v1::Decision objects cost an allocation per decision
  // and a cache miss freeing the one 120 decisions old, ~3 % of the daemon at saturation. The
  // fields are all of sed.v1.Decision's (observer_hub_test holds the count), coverage up to the
  // four streams a daemon sends.
  struct RecentDecision {
    double t = 0, t_label = 0;
    float p_sed = 0, missing_fraction = 0;
    uint32_t label = 0, server_us = 0, late_samples = 0;
    std::array<float, 4> coverage{};
    uint8_t coverage_size = 0;
    bool partial = false;
    static RecentDecision Of(const v1::Decision& d);
    void To(v1::Decision* d) const;
  };
  // The newest kObserverCatchUpDecisions, a ring once full: recent_[recent_next_] is the oldest.
  std::vector<RecentDecision> recent_;
  size_t recent_next_ = 0;
  // Visits the kept decisions newest first while f returns true.
  template <typename F>
  void ForEachRecentNewestFirst(F f) const {
    const size_t n = recent_.size();
    for (size_t i = 0; i < n; ++i) {
      if (!f(recent_[(recent_next_ + n - 1 - i) % n])) return;
    }
  }
  uint64_t decisions_ = 0, sed_decisions_ = 0;  // every decision published, not just recent_
  bool ended_ = false;
};

class ObserverHub::Subscription {
 public:
  ~Subscription();
  // Moves up to max queued events, oldest first, into *out (appending). Returns false once the
  // subscription is over (dropped, or the hub closed) and everything before that was taken; then
  // reason() says why. A Take that finds the queue empty makes the subscriber waiting: the next
  // event wakes it; one that takes events makes it batching: the next Tick wakes it. One that
  // finds events but may take none (max 0: its subscriber is paused) leaves it to come back by
  // itself.
  bool Take(std::vector<ObserverEventPtr>* out, size_t max);
  std::string reason() const;
  bool fell_behind() const;  // over because the queue filled (else: the hub closed)
  // The subscriber leaves; nothing more is queued or woken.
  void Cancel();

 private:
  friend class ObserverHub;
  Subscription(std::shared_ptr<ObserverHub> hub, std::string robot_id, std::function<void()> wake,
               size_t capacity)
      : hub_(std::move(hub)),
        robot_id_(std::move(robot_id)),
        wake_(std::move(wake)),
        capacity_(capacity) {}
  bool Matches(const v1::SessionEvent& e) const {
    return robot_id_.empty() || e.robot_id() == robot_id_;
  }
  // REQUIRES: hub mu_ held. Queues e, or drops the subscription when full.
  void Push(const ObserverEventPtr& e);
  void End(const std::string& reason);  // REQUIRES: hub mu_ held

  std::shared_ptr<ObserverHub> hub_;
  const std::string robot_id_;
  std::function<void()> wake_;
  const size_t capacity_;
  // Guarded by hub_->mu_.
  std::deque<ObserverEventPtr> queue_;
  bool over_ = false, registered_ = true, fell_behind_ = false;
  bool waiting_ = true;    // the next queued event wakes the subscriber
  bool batching_ = false;  // it took events: the next Tick wakes it
  std::string reason_;
};

}  // namespace sed
