#include "sedmon/observer_hub.h"

#include <algorithm>
#include <chrono>

#include "sedmon/frame_codec.h"

namespace sed {
namespace {

double UnixNow() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

// The event and its frame, made once for every subscription. An event too large to frame (it
// cannot be: its ids come from a frame under kMaxFrameBytes) has an empty frame and is not sent.
ObserverEventPtr Encode(v1::ServerMessage message) {
  auto e = std::make_shared<ObserverEvent>();
  e->message = std::move(message);
  if (!AppendFrame(e->message, &e->frame)) e->frame.clear();
  return e;
}

// A ServerMessage holding an event of `kind` with the ids of the session that `started` opened.
v1::ServerMessage EventOf(const v1::SessionEvent& started, v1::SessionEvent::Kind kind) {
  v1::ServerMessage m;
  v1::SessionEvent* e = m.mutable_event();
  e->set_kind(kind);
  e->set_connection(started.connection());
  e->set_robot_id(started.robot_id());
  e->set_session_id(started.session_id());
  return m;
}

}  // namespace

ObserverHub::ObserverHub(int max_observers, int keep_ended)
    : max_observers_(max_observers),
      keep_ended_(static_cast<size_t>(std::clamp(keep_ended, 0, kMaxKeepEndedSessions))) {}

std::shared_ptr<ObserverHub::PublishedSession> ObserverHub::Started(uint64_t connection,
                                                                    const std::string& robot_id,
                                                                    const std::string& session_id,
                                                                    const v1::Welcome& welcome,
                                                                    const std::string& peer) {
  v1::ServerMessage m;
  v1::SessionEvent* e = m.mutable_event();
  e->set_kind(v1::SessionEvent::STARTED);
  e->set_connection(connection);
  e->set_robot_id(robot_id);
  e->set_session_id(session_id);
  e->set_peer(peer);
  *e->mutable_welcome() = welcome;
  e->mutable_welcome()->clear_schema();  // 48 names an observer does not need per session
  e->set_unix_time(UnixNow());
  e->mutable_totals()->set_started_unix_time(e->unix_time());
  // The session keeps the event, not its frame: a frame per open session would cost every
  // session its size again (about 10 KiB at 1000 sessions, measured) for the rare catch-up, which
  // encodes its own.
  std::shared_ptr<PublishedSession> s(new PublishedSession(shared_from_this(), m.event()));
  const ObserverEventPtr started = Encode(std::move(m));
  std::lock_guard<std::mutex> lock(mu_);
  sessions_[connection] = s.get();
  Publish(started);
  return s;
}

ObserverHub::PublishedSession::RecentDecision ObserverHub::PublishedSession::RecentDecision::Of(
    const v1::Decision& d) {
  RecentDecision r;
  r.t = d.t();
  r.t_label = d.t_label();
  r.p_sed = d.p_sed();
  r.label = d.label();
  r.missing_fraction = d.missing_fraction();
  r.server_us = d.server_us();
  r.coverage_size = static_cast<uint8_t>(std::min<int>(d.coverage_size(), 4));
  for (int i = 0; i < r.coverage_size; ++i) r.coverage[i] = d.coverage(i);
  r.partial = d.partial();
  r.late_samples = d.late_samples();
  return r;
}

void ObserverHub::PublishedSession::RecentDecision::To(v1::Decision* d) const {
  d->set_t(t);
  d->set_t_label(t_label);
  d->set_p_sed(p_sed);
  d->set_label(label);
  d->set_missing_fraction(missing_fraction);
  d->set_server_us(server_us);
  for (int i = 0; i < coverage_size; ++i) d->add_coverage(coverage[i]);
  d->set_partial(partial);
  d->set_late_samples(late_samples);
}

void ObserverHub::PublishedSession::Remember(const v1::Decision& d) {
  if (recent_.size() < kObserverCatchUpDecisions) {
    recent_.push_back(RecentDecision::Of(d));
  } else {
    recent_[recent_next_] = RecentDecision::Of(d);
    recent_next_ = (recent_next_ + 1) % recent_.size();
  }
  ++decisions_;
  if (d.label() != 0) ++sed_decisions_;
}

v1::SessionTotals ObserverHub::PublishedSession::Totals() const {
  v1::SessionTotals t;
  t.set_decisions(decisions_);
  t.set_sed_decisions(sed_decisions_);
  t.set_started_unix_time(started_.unix_time());
  ForEachRecentNewestFirst([&t](const RecentDecision& d) {
    d.To(t.mutable_last_decision());
    return false;
  });
  return t;
}

void ObserverHub::Decided(PublishedSession* session, const v1::Decision& decision) {
  if (subscribers_.load(std::memory_order_relaxed) == 0) {
    std::lock_guard<std::mutex> lock(session->mu_);
    if (session->ended_) return;
    session->Remember(decision);
    return;
  }
  // The numbers this decision will have: only this session's (serialised) calls change them.
  uint64_t number = 0, sed_number = 0;
  {
    std::lock_guard<std::mutex> lock(session->mu_);
    if (session->ended_) return;
    number = session->decisions_ + 1;
    sed_number = session->sed_decisions_ + (decision.label() != 0 ? 1 : 0);
  }
  v1::ServerMessage m = EventOf(session->started(), v1::SessionEvent::DECISION);
  *m.mutable_event()->mutable_decision() = decision;
  m.mutable_event()->set_unix_time(UnixNow());
  m.mutable_event()->mutable_totals()->set_decisions(number);
  m.mutable_event()->mutable_totals()->set_sed_decisions(sed_number);
  const ObserverEventPtr e = Encode(std::move(m));  // before the hub's lock
  // The ring and the queues under the hub's lock together: a subscription taken meanwhile gets
  // this decision once, in its catch-up or published, not both.
  std::lock_guard<std::mutex> lock(mu_);
  {
    std::lock_guard<std::mutex> recent_lock(session->mu_);
    if (session->ended_) return;
    session->Remember(decision);
  }
  Publish(e);
}

void ObserverHub::Ended(PublishedSession* session, const v1::Goodbye& goodbye) {
  v1::ServerMessage m = EventOf(session->started(), v1::SessionEvent::ENDED);
  {
    std::lock_guard<std::mutex> lock(session->mu_);
    if (session->ended_) return;
    session->ended_ = true;
    *m.mutable_event()->mutable_totals() = session->Totals();
  }
  *m.mutable_event()->mutable_goodbye() = goodbye;
  m.mutable_event()->set_unix_time(UnixNow());
  EndedSession kept;
  if (keep_ended_ > 0) kept = {session->started(), m.event()};  // copied before the hub's lock
  const ObserverEventPtr e = Encode(std::move(m));
  std::lock_guard<std::mutex> lock(mu_);
  sessions_.erase(session->started().connection());
  if (keep_ended_ > 0) {
    ended_.push_back(std::move(kept));
    if (ended_.size() > keep_ended_) ended_.pop_front();
  }
  Publish(e);
}

ObserverHub::PublishedSession::~PublishedSession() {
  v1::Goodbye goodbye;
  goodbye.set_reason("closed");
  hub_->Ended(this, goodbye);
}

void ObserverHub::Publish(const ObserverEventPtr& event) {
  for (Subscription* s : subs_) {
    if (s->Matches(event->event())) s->Push(event);
  }
}

void ObserverHub::SetTicker(std::function<void()> arm_tick) {
  std::lock_guard<std::mutex> lock(mu_);
  arm_tick_ = std::move(arm_tick);
  tick_armed_ = false;
  for (Subscription* s : subs_) {
    if (s->batching_) ArmTick();
  }
}

void ObserverHub::ArmTick() {
  if (!arm_tick_ || tick_armed_) return;
  tick_armed_ = true;
  arm_tick_();
}

void ObserverHub::Tick() {
  std::lock_guard<std::mutex> lock(mu_);
  tick_armed_ = false;
  for (Subscription* s : subs_) {
    if (!s->batching_) continue;
    s->batching_ = false;
    if (s->queue_.empty()) {
      s->waiting_ = true;  // a quiet window: its next event goes out at once
    } else if (s->wake_) {
      s->wake_();  // its Take batches it again, and arms the next tick
    }
  }
}

StatusOr<std::shared_ptr<ObserverHub::Subscription>> ObserverHub::Subscribe(
    const std::string& robot_id, std::function<void()> wake, size_t capacity, bool ended_sessions) {
  std::shared_ptr<Subscription> s(
      new Subscription(shared_from_this(), robot_id, std::move(wake), capacity));
  std::lock_guard<std::mutex> lock(mu_);
  if (closed_) return Status::FailedPrecondition("the daemon is stopping");
  if (static_cast<int>(subs_.size()) >= max_observers_) {
    return Status::ResourceExhausted("the daemon takes at most " + std::to_string(max_observers_) +
                                     " observers (--max-observers); try again later");
  }
  // Catch-up, under mu_ so that no event published meanwhile is missed or doubled. Larger than
  // the queue (many open sessions), its newest part is kept: it is gathered newest first (the
  // open sessions, then the ended ones), and only that part is encoded.
  std::vector<ObserverEventPtr> newest_first;
  auto replay = [&newest_first](v1::SessionEvent e) {
    e.set_catch_up(true);
    v1::ServerMessage m;
    *m.mutable_event() = std::move(e);
    newest_first.push_back(Encode(std::move(m)));
  };
  for (auto it = sessions_.rbegin(); it != sessions_.rend() && newest_first.size() < capacity;
       ++it) {
    PublishedSession* session = it->second;
    if (!s->Matches(session->started())) continue;
    std::lock_guard<std::mutex> recent_lock(session->mu_);
    // Each replayed decision with its own numbers, counted back from the session's totals.
    uint64_t number = session->decisions_, sed_number = session->sed_decisions_;
    session->ForEachRecentNewestFirst([&](const PublishedSession::RecentDecision& d) {
      if (newest_first.size() >= capacity) return false;
      v1::ServerMessage m = EventOf(session->started(), v1::SessionEvent::DECISION);
      v1::SessionEvent* e = m.mutable_event();
      d.To(e->mutable_decision());
      e->mutable_totals()->set_decisions(number--);
      e->mutable_totals()->set_sed_decisions(sed_number);
      if (d.label != 0) --sed_number;
      e->set_catch_up(true);
      newest_first.push_back(Encode(std::move(m)));
      return true;
    });
    if (newest_first.size() < capacity) {
      v1::SessionEvent started = session->started();
      *started.mutable_totals() = session->Totals();
      replay(std::move(started));
    }
  }
  // An ended session's two events go together or not at all.
  for (auto it = ended_.rbegin(); ended_sessions && it != ended_.rend(); ++it) {
    if (newest_first.size() + 2 > capacity) break;
    if (!s->Matches(it->started)) continue;
    replay(it->ended);
    v1::SessionEvent started = it->started;
    *started.mutable_totals() = it->ended.totals();  // the STARTED of an ended session: its end's
    replay(std::move(started));
  }
  s->queue_.assign(newest_first.rbegin(), newest_first.rend());
  subs_.push_back(s.get());
  subscribers_.store(static_cast<int>(subs_.size()), std::memory_order_relaxed);
  if (!s->queue_.empty()) {
    s->waiting_ = false;
    if (s->wake_) s->wake_();
  }
  return s;
}

void ObserverHub::Unsubscribe(Subscription* s) {
  std::lock_guard<std::mutex> lock(mu_);
  if (!s->registered_) return;
  s->registered_ = false;
  subs_.erase(std::remove(subs_.begin(), subs_.end(), s), subs_.end());
  subscribers_.store(static_cast<int>(subs_.size()), std::memory_order_relaxed);
}

void ObserverHub::Close() {
  std::lock_guard<std::mutex> lock(mu_);
  closed_ = true;
  for (Subscription* s : subs_) {
    s->registered_ = false;
    s->End("daemon stopping");
  }
  subs_.clear();
  subscribers_.store(0, std::memory_order_relaxed);
}

size_t ObserverHub::observers() const {
  std::lock_guard<std::mutex> lock(mu_);
  return subs_.size();
}

size_t ObserverHub::ended_sessions() const {
  std::lock_guard<std::mutex> lock(mu_);
  return ended_.size();
}

size_t ObserverHub::ended_sessions_bytes() const {
  std::lock_guard<std::mutex> lock(mu_);
  size_t bytes = 0;
  for (const EndedSession& e : ended_) bytes += e.started.SpaceUsedLong() + e.ended.SpaceUsedLong();
  return bytes;
}

ObserverHub::Subscription::~Subscription() { Cancel(); }

void ObserverHub::Subscription::Cancel() {
  hub_->Unsubscribe(this);
  std::lock_guard<std::mutex> lock(hub_->mu_);
  wake_ = nullptr;
}

void ObserverHub::Subscription::Push(const ObserverEventPtr& e) {
  if (over_) return;
  if (queue_.size() >= capacity_) {
    hub_->dropped_.fetch_add(1, std::memory_order_relaxed);
    // It stays registered (the caller is iterating over subs_) but over, and what it holds goes:
    // the subscriber is dropped at once rather than after a backlog it could not read. Its
    // Cancel() unregisters it.
    const size_t queued = queue_.size();
    queue_.clear();
    fell_behind_ = true;
    End("the observer fell behind: " + std::to_string(queued) +
        " events queued, the most a subscription holds");
    return;
  }
  queue_.push_back(e);
  if (waiting_) {
    waiting_ = false;
    if (wake_) wake_();
  }
}

void ObserverHub::Subscription::End(const std::string& reason) {
  if (over_) return;
  over_ = true;
  reason_ = reason;
  if (wake_) wake_();
}

bool ObserverHub::Subscription::Take(std::vector<ObserverEventPtr>* out, size_t max) {
  std::lock_guard<std::mutex> lock(hub_->mu_);
  if (queue_.empty()) {
    waiting_ = true;
    batching_ = false;
  } else if (max > 0 && !batching_ && registered_) {
    batching_ = true;
    hub_->ArmTick();
  }  // else a paused subscriber (max 0): it comes back by itself, not at every tick
  while (!queue_.empty() && max > 0) {
    out->push_back(std::move(queue_.front()));
    queue_.pop_front();
    --max;
  }
  return !(over_ && queue_.empty());
}

bool ObserverHub::Subscription::fell_behind() const {
  std::lock_guard<std::mutex> lock(hub_->mu_);
  return fell_behind_;
}

std::string ObserverHub::Subscription::reason() const {
  std::lock_guard<std::mutex> lock(hub_->mu_);
  return reason_;
}

}  // namespace sed
