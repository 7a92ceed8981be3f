#include "sedmon/observer_hub.h"

#include <algorithm>
#include <chrono>

namespace sed {
namespace {

double UnixNow() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

}  // namespace

ObserverHub::ObserverHub(int max_observers) : max_observers_(max_observers) {}

std::shared_ptr<ObserverHub::PublishedSession> ObserverHub::Started(uint64_t connection,
                                                                    const std::string& robot_id,
                                                                    const std::string& session_id,
                                                                    const v1::Welcome& welcome,
                                                                    const std::string& peer) {
  v1::SessionEvent e;
  e.set_kind(v1::SessionEvent::STARTED);
  e.set_connection(connection);
  e.set_robot_id(robot_id);
  e.set_session_id(session_id);
  e.set_peer(peer);
  *e.mutable_welcome() = welcome;
  e.mutable_welcome()->clear_schema();  // 48 names an observer does not need per session
  e.set_unix_time(UnixNow());
  std::shared_ptr<PublishedSession> s(new PublishedSession(shared_from_this(), e));
  std::lock_guard<std::mutex> lock(mu_);
  sessions_[connection] = s.get();
  Publish(e);
  return s;
}

void ObserverHub::Decided(PublishedSession* session, const v1::Decision& decision) {
  {
    std::lock_guard<std::mutex> lock(session->mu_);
    if (session->ended_) return;
    session->recent_.push_back(decision);
    if (session->recent_.size() > kObserverCatchUpDecisions) session->recent_.pop_front();
  }
  if (subscribers_.load(std::memory_order_relaxed) == 0) return;
  v1::SessionEvent e;
  e.set_kind(v1::SessionEvent::DECISION);
  e.set_connection(session->started_.connection());
  e.set_robot_id(session->started_.robot_id());
  e.set_session_id(session->started_.session_id());
  *e.mutable_decision() = decision;
  e.set_unix_time(UnixNow());
  std::lock_guard<std::mutex> lock(mu_);
  Publish(e);
}

void ObserverHub::Ended(PublishedSession* session, const v1::Goodbye& goodbye) {
  {
    std::lock_guard<std::mutex> lock(session->mu_);
    if (session->ended_) return;
    session->ended_ = true;
  }
  v1::SessionEvent e;
  e.set_kind(v1::SessionEvent::ENDED);
  e.set_connection(session->started_.connection());
  e.set_robot_id(session->started_.robot_id());
  e.set_session_id(session->started_.session_id());
  *e.mutable_goodbye() = goodbye;
  e.set_unix_time(UnixNow());
  std::lock_guard<std::mutex> lock(mu_);
  sessions_.erase(session->started_.connection());
  Publish(e);
}

ObserverHub::PublishedSession::~PublishedSession() {
  v1::Goodbye goodbye;
  goodbye.set_reason("closed");
  hub_->Ended(this, goodbye);
}

void ObserverHub::Publish(const v1::SessionEvent& event) {
  for (Subscription* s : subs_) {
    if (s->Matches(event)) s->Push(event);
  }
}

StatusOr<std::shared_ptr<ObserverHub::Subscription>> ObserverHub::Subscribe(
    const std::string& robot_id, std::function<void()> wake, size_t capacity) {
  std::shared_ptr<Subscription> s(
      new Subscription(shared_from_this(), robot_id, std::move(wake), capacity));
  std::lock_guard<std::mutex> lock(mu_);
  if (closed_) return Status::FailedPrecondition("the daemon is stopping");
  if (static_cast<int>(subs_.size()) >= max_observers_) {
    return Status::ResourceExhausted("the daemon takes at most " + std::to_string(max_observers_) +
                                     " observers (--max-observers); try again later");
  }
  // Catch-up, under mu_ so that no event published meanwhile is missed or doubled.
  for (const auto& [connection, session] : sessions_) {
    if (!s->Matches(session->started_)) continue;
    s->queue_.push_back(session->started_);
    std::lock_guard<std::mutex> recent_lock(session->mu_);
    for (const v1::Decision& d : session->recent_) {
      v1::SessionEvent& e = s->queue_.emplace_back();
      e.set_kind(v1::SessionEvent::DECISION);
      e.set_connection(connection);
      e.set_robot_id(session->started_.robot_id());
      e.set_session_id(session->started_.session_id());
      *e.mutable_decision() = d;
    }
  }
  // Catch-up larger than the queue (many open sessions): the newest part is kept.
  while (s->queue_.size() > capacity) s->queue_.pop_front();
  subs_.push_back(s.get());
  subscribers_.store(static_cast<int>(subs_.size()), std::memory_order_relaxed);
  if (!s->queue_.empty() && s->wake_) s->wake_();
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

ObserverHub::Subscription::~Subscription() { Cancel(); }

void ObserverHub::Subscription::Cancel() {
  hub_->Unsubscribe(this);
  std::lock_guard<std::mutex> lock(hub_->mu_);
  wake_ = nullptr;
}

void ObserverHub::Subscription::Push(const v1::SessionEvent& e) {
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
  const bool was_empty = queue_.empty();
  queue_.push_back(e);
  if (was_empty && wake_) wake_();
}

void ObserverHub::Subscription::End(const std::string& reason) {
  if (over_) return;
  over_ = true;
  reason_ = reason;
  if (wake_) wake_();
}

bool ObserverHub::Subscription::Take(std::vector<v1::SessionEvent>* out, size_t max) {
  std::lock_guard<std::mutex> lock(hub_->mu_);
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
