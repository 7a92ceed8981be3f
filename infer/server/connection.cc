#include "sedmon/connection.h"

#include <algorithm>
#include <chrono>
#include <cstring>
#include <limits>

#include "sedmon/frame_codec.h"
#include "sedmon/log.h"
#include "sedmon/proxy_protocol.h"

namespace sed {
namespace {

// Per-connection read buffer: small, because thousands of sessions each hold one (issue 6 budgets
// 64 KiB per session in all). It grows for a large frame and is released once that frame is done
// (kReleaseReadBuffer).
// A client that keeps filling it (a fast stream: a replay, a saturating bench) gets larger reads,
// up to kMaxReadChunk, so that a read takes many frames at once: a fourth of the reads, writes and
// wake-ups of 64 KiB reads. Its buffer may then stay up to kReleaseFastReadBuffer; once its reads
// are back to kReadChunk (a quiet stream) the buffer is released above kReleaseReadBuffer again.
constexpr size_t kReadChunk = 8 * 1024;
constexpr size_t kMaxReadChunk = 256 * 1024;
constexpr size_t kReleaseReadBuffer = 128 * 1024;
constexpr size_t kReleaseFastReadBuffer = 2 * kMaxReadChunk;
// An outgoing buffer that grew past this (a burst of replies) is released once written.
constexpr size_t kKeepWriteBuffer = 16 * 1024;

int64_t SteadyNowUs() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

// The connection's clock is the session's too: a frame's received time and server_us are taken on
// one clock.
ConnectionOptions WithClock(ConnectionOptions options) {
  if (!options.now_us) options.now_us = SteadyNowUs;
  if (!options.session.now_us) options.session.now_us = options.now_us;
  options.session.observers = options.observers != nullptr;
  return options;
}

}  // namespace

const char* ConnectionStateName(ConnectionState state) {
  switch (state) {
    case ConnectionState::kHandshake:
      return "handshake";
    case ConnectionState::kReading:
      return "reading";
    case ConnectionState::kPaused:
      return "paused";
    case ConnectionState::kDraining:
      return "draining";
    case ConnectionState::kClosed:
      return "closed";
  }
  return "?";
}

Connection::Connection(boost::asio::ip::tcp::socket socket, uint64_t id, ModelSource models,
                       ConnectionOptions options, ClosedFn on_closed, ConnectionPeer peer)
    : socket_(std::move(socket), options.tls),
      handshake_timer_(socket_.get_executor()),
      idle_timer_(socket_.get_executor()),
      stall_timer_(socket_.get_executor()),
      id_(id),
      peer_(std::move(peer.address)),
      via_(std::move(peer.via)),
      check_proxy_header_(peer.refuse_proxy_header && !options.tls),
      options_(WithClock(std::move(options))),
      session_(std::move(models), WithLateLog(options_.session)),
      on_closed_(std::move(on_closed)),
      in_(options_.session.max_frame_bytes, kReleaseReadBuffer) {
  read_size_ = kReadChunk;
  boost::system::error_code ec;
  if (peer_.empty()) {
    const auto ep = socket_.remote_endpoint(ec);
    peer_ = ec ? "?" : ep.address().to_string() + ":" + std::to_string(ep.port());
  }
  socket_.set_option(boost::asio::ip::tcp::no_delay(true), ec);  // decisions are small and urgent
  if (options_.socket_send_buffer_bytes > 0) {
    socket_.set_option(
        boost::asio::socket_base::send_buffer_size(options_.socket_send_buffer_bytes), ec);
  }
}

SessionOptions Connection::WithLateLog(SessionOptions options) {
  // Called by session_ only, on this connection's strand, while the connection exists.
  options.on_late = [this](uint64_t samples_late, const std::string& last) {
    LogEvent(LogLevel::kWarn, "late_samples",
             {{"conn", std::to_string(id_)},
              {"robot", session_.robot_id()},
              {"session", session_.session_id()},
              {"samples_late", std::to_string(samples_late)},
              {"lateness_s", std::to_string(session_.lateness_seconds())},
              {"last", last}});
  };
  return options;
}

bool Connection::Allowed(State from, State to) {
  switch (from) {
    case State::kHandshake:
      return to == State::kReading || to == State::kDraining || to == State::kClosed;
    case State::kReading:
      return to == State::kPaused || to == State::kDraining || to == State::kClosed;
    case State::kPaused:
      return to == State::kReading || to == State::kDraining || to == State::kClosed;
    case State::kDraining:
      return to == State::kClosed;
    case State::kClosed:
      return false;
  }
  return false;
}

void Connection::SetState(State to) {
  if (!Allowed(state_, to)) {
    // A bug in this file; closing is the one safe way on.
    LogEvent(LogLevel::kError, "connection_state_bug",
             {{"conn", std::to_string(id_)},
              {"from", ConnectionStateName(state_)},
              {"to", ConnectionStateName(to)}});
    if (state_ == State::kClosed) return;
    to = State::kClosed;
  }
  const State from = state_;
  state_ = to;
  boost::system::error_code ignored;
  const int64_t now = options_.now_us();
  if (from == State::kPaused) stall_timer_.cancel();
  switch (to) {
    case State::kHandshake:
      break;
    case State::kReading:
      // After the handshake, or after a pause: the client's silence is measured from now (while
      // paused it was not being read).
      idle_since_us_ = now;
      if (partial_since_us_ != 0) partial_since_us_ = now;  // nor was that frame's rest
      ArmInputTimer();
      break;
    case State::kPaused:
      stall_since_us_ = now;
      if (options_.counters) ++options_.counters->backpressure;
      LogEvent(LogLevel::kWarn, "backpressure",
               {{"conn", std::to_string(id_)}, {"queued", std::to_string(queued())}});
      ArmTimer(&stall_timer_,
               stall_since_us_ + static_cast<int64_t>(options_.slow_reader_timeout_ms) * 1000,
               &Connection::OnStallTimer);
      break;
    case State::kDraining:
      // No more input; a read in flight completes at once. The queue must be written within the
      // stall timeout too (counted from the pause, if paused), or a client that ends its session
      // and never reads would hold its session slot for ever.
      idle_timer_.cancel();
      socket_.shutdown(boost::asio::ip::tcp::socket::shutdown_receive, ignored);
      if (from != State::kPaused) stall_since_us_ = now;
      ArmTimer(&stall_timer_,
               stall_since_us_ + static_cast<int64_t>(options_.slow_reader_timeout_ms) * 1000,
               &Connection::OnStallTimer);
      break;
    case State::kClosed:
      socket_.shutdown(boost::asio::ip::tcp::socket::shutdown_both, ignored);
      socket_.close(ignored);
      handshake_timer_.cancel();
      idle_timer_.cancel();
      stall_timer_.cancel();
      break;
  }
  if (options_.on_state) options_.on_state(to, queued());
}

void Connection::Start() {
  boost::asio::dispatch(socket_.get_executor(), [self = shared_from_this()] {
    self->started_us_ = self->options_.now_us();
    if (self->via_.empty()) {
      LogEvent(LogLevel::kInfo, "connection_open",
               {{"conn", std::to_string(self->id_)},
                {"peer", self->peer_},
                {"transport", self->socket_.tls() ? "tls" : "tcp"}});
    } else {
      LogEvent(LogLevel::kInfo, "connection_open",
               {{"conn", std::to_string(self->id_)},
                {"peer", self->peer_},
                {"via", self->via_},
                {"transport", self->socket_.tls() ? "tls" : "tcp"}});
    }
    self->Handshake([self] {
      self->SetState(State::kReading);
      self->DoRead();
    });
  });
}

void Connection::Handshake(std::function<void()> then) {
  if (!socket_.tls()) {
    then();
    return;
  }
  ArmTimer(&handshake_timer_,
           started_us_ + static_cast<int64_t>(options_.tls_handshake_timeout_ms) * 1000,
           &Connection::OnHandshakeTimer);
  socket_.async_handshake([self = shared_from_this(),
                           then = std::move(then)](const boost::system::error_code& ec) {
    if (self->state_ != State::kHandshake) return;  // timed out or stopped meanwhile
    self->handshake_timer_.cancel();
    if (ec) {
      if (self->options_.counters) ++self->options_.counters->tls_handshake_failures;
      LogEvent(
          LogLevel::kWarn, "tls_handshake_failed",
          {{"conn", std::to_string(self->id_)}, {"peer", self->peer_}, {"error", ec.message()}});
      self->CloseNow("tls handshake failed");
      return;
    }
    LogEvent(LogLevel::kDebug, "tls_established",
             {{"conn", std::to_string(self->id_)}, {"tls", self->socket_.Describe()}});
    then();
  });
}

void Connection::OnHandshakeTimer(const boost::system::error_code& ec) {
  if (ec || state_ != State::kHandshake) return;
  const int64_t deadline =
      started_us_ + static_cast<int64_t>(options_.tls_handshake_timeout_ms) * 1000;
  if (options_.now_us() < deadline) {
    ArmTimer(&handshake_timer_, deadline, &Connection::OnHandshakeTimer);
    return;
  }
  if (options_.counters) ++options_.counters->tls_handshake_failures;
  LogEvent(LogLevel::kWarn, "tls_handshake_failed",
           {{"conn", std::to_string(id_)},
            {"peer", peer_},
            {"error",
             "no handshake within " + std::to_string(options_.tls_handshake_timeout_ms) + " ms"}});
  CloseNow("tls handshake failed");  // the handshake then completes with an error, ignored
}

void Connection::Stop() {
  boost::asio::dispatch(socket_.get_executor(), [self = shared_from_this()] {
    switch (self->state_) {
      case State::kHandshake:  // no session yet to say goodbye to
        self->CloseNow("daemon stopping");
        return;
      case State::kReading:
      case State::kPaused:
        self->replies_.clear();
        self->session_.Shutdown(&self->replies_);
        self->Enqueue(&self->replies_);
        self->Drain();
        return;
      case State::kDraining:  // already saying goodbye
      case State::kClosed:
        return;
    }
  });
}

void Connection::Reject(const std::string& why) {
  boost::asio::dispatch(socket_.get_executor(), [self = shared_from_this(), why] {
    self->started_us_ = self->options_.now_us();
    LogEvent(LogLevel::kWarn, "connection_rejected",
             {{"conn", std::to_string(self->id_)}, {"peer", self->peer_}, {"why", why}});
    // Over TLS the refusal is sent after the handshake, so that the client can read why.
    self->Handshake([self, why] {
      self->replies_.clear();
      self->session_.Fail(v1::Error::RESOURCE_EXHAUSTED, why, &self->replies_);
      self->Enqueue(&self->replies_);
      self->Drain();
    });
  });
}

// Called on entering kReading and after each read while kReading: exactly one read is in flight
// whenever the connection is kReading and no handler of it is running.
void Connection::DoRead() {
  if (state_ != State::kReading) return;
  socket_.async_read_some(boost::asio::buffer(in_.Prepare(read_size_), read_size_),
                          [self = shared_from_this()](const boost::system::error_code& ec,
                                                      size_t n) { self->OnRead(ec, n); });
}

void Connection::OnRead(const boost::system::error_code& ec, size_t n) {
  if (state_ == State::kClosed) return;
  if (state_ == State::kDraining) {  // we stopped reading on purpose; late bytes are not read
    MaybeFinish();
    return;
  }
  if (ec) {
    // A TLS peer's end without close_notify is its end of stream
    // (infer/server/include/sedmon/transport.h).
    if (ec == boost::asio::error::eof || ec == boost::asio::ssl::error::stream_truncated) {
      if (in_.buffered() > 0) {
        replies_.clear();
        session_.Fail(v1::Error::BAD_FRAME,
                      "byte " + std::to_string(in_.offset()) +
                          ": the connection ended inside a frame (" +
                          std::to_string(in_.buffered()) + " bytes of it received)",
                      &replies_);
        Enqueue(&replies_);
        Drain();
        return;
      }
      CloseNow(session_.welcomed() ? "client closed without end" : "client closed");
      return;
    }
    CloseNow("read error: " + ec.message());
    return;
  }
  if (n == read_size_) {
    read_size_ = std::min(2 * read_size_, kMaxReadChunk);
  } else if (n < read_size_ / 4) {
    read_size_ = std::max(read_size_ / 2, kReadChunk);
  }
  in_.set_release_above(read_size_ > kReadChunk ? kReleaseFastReadBuffer : kReleaseReadBuffer);
  in_.Commit(n);
  if (options_.counters) options_.counters->bytes_in += n;
  last_read_us_ = idle_since_us_ = options_.now_us();
  const uint64_t decoded = frames_decoded_;
  ProcessInput();
  TrackPartialFrame(decoded);
  DoRead();
}

// Decodes and handles the buffered frames while the queue has room (kReading only).
void Connection::ProcessInput() {
  if (check_proxy_header_ && in_.buffered() > 0) {
    const ProxyPrefix p = ClassifyProxyPrefix(in_.data(), in_.buffered());
    if (p == ProxyPrefix::kNeedMore) return;  // the next read decides
    check_proxy_header_ = false;
    if (p == ProxyPrefix::kProxy) {
      replies_.clear();
      session_.Fail(v1::Error::BAD_FRAME,
                    "byte 0: a PROXY protocol header from " + peer_ +
                        ", which is not a --proxy-protocol-from address of the daemon",
                    &replies_);
      Enqueue(&replies_);
      Drain();
      return;
    }
  }
  while (!session_.closed() && queued() < options_.session.max_queued_messages) {
    Frame frame;
    std::string error;
    const DecodeResult r = in_.Next(&frame, &error);
    if (r == DecodeResult::kNeedMore) break;
    replies_.clear();
    if (r == DecodeResult::kBad) {
      session_.Fail(v1::Error::BAD_FRAME, error, &replies_);
      Enqueue(&replies_);
      break;
    }
    ++frames_decoded_;
    session_.OnFrame(frame.payload, frame.size, last_read_us_, &replies_);
    Enqueue(&replies_);
    if (session_.observer() && !subscription_ && !session_.closed()) StartObserving();
  }
  in_.Compact();
  ReportCounters();
  DoWrite();  // the replies of all these frames in one write
  if (session_.closed()) {
    Drain();
  } else if (queued() >= options_.session.max_queued_messages) {
    SetState(State::kPaused);
  }
}

void Connection::Enqueue(std::vector<v1::ServerMessage>* messages) {
  ObserveReplies(*messages);
  for (const v1::ServerMessage& m : *messages) {
    if (!AppendFrame(m, &pending_, options_.session.max_frame_bytes))
      continue;  // cannot happen: ours are small
    ++pending_messages_;
  }
  messages->clear();
}

void Connection::DoWrite() {
  if (writing_ || pending_messages_ == 0 || state_ == State::kClosed) return;
  writing_ = true;
  inflight_.swap(pending_);  // pending_ now holds the last write's (cleared) buffer
  inflight_messages_ = pending_messages_;
  pending_messages_ = 0;
  if (session_.observer() && options_.counters) {
    ++options_.counters->observer_writes;
    options_.counters->observer_events += pending_events_;
  }
  pending_events_ = 0;
  boost::asio::async_write(socket_, boost::asio::buffer(inflight_),
                           [self = shared_from_this()](const boost::system::error_code& ec,
                                                       size_t n) { self->OnWrite(ec, n); });
}

void Connection::OnWrite(const boost::system::error_code& ec, size_t n) {
  writing_ = false;
  if (state_ == State::kClosed) return;
  if (ec) {
    CloseNow("write error: " + ec.message());
    return;
  }
  if (options_.counters) options_.counters->bytes_out += n;
  inflight_messages_ = 0;
  if (inflight_.capacity() > kKeepWriteBuffer) {
    std::string().swap(inflight_);
  } else {
    inflight_.clear();
  }
  if (state_ == State::kPaused && queued() <= options_.session.max_queued_messages / 2) {
    SetState(State::kReading);
    const uint64_t decoded = frames_decoded_;
    ProcessInput();  // frames already buffered first; writes what they produce
    TrackPartialFrame(decoded);
    if (subscription_) PullEvents();
    DoRead();
  }
  DoWrite();
  MaybeFinish();
}

void Connection::Drain() {
  SetState(State::kDraining);
  DoWrite();
  MaybeFinish();
}

void Connection::ArmTimer(boost::asio::steady_timer* timer, int64_t deadline_us,
                          TimerHandler handler) {
  int64_t wait_us = std::max<int64_t>(0, deadline_us - options_.now_us());
  if (options_.timer_poll_ms > 0) {
    wait_us = std::min<int64_t>(wait_us, static_cast<int64_t>(options_.timer_poll_ms) * 1000);
  }
  timer->expires_after(std::chrono::microseconds(wait_us));
  timer->async_wait([self = shared_from_this(), handler](const boost::system::error_code& ec) {
    ((*self).*handler)(ec);
  });
}

int64_t Connection::InputDeadlineUs() const {
  // An observer may be silent for as long as it likes, but not hold a frame half-sent.
  int64_t deadline =
      session_.observer()
          ? std::numeric_limits<int64_t>::max()
          : idle_since_us_ + static_cast<int64_t>(options_.session.idle_timeout_ms) * 1000;
  if (partial_since_us_ != 0) {
    deadline = std::min(deadline,
                        partial_since_us_ + static_cast<int64_t>(options_.frame_timeout_ms) * 1000);
  }
  return deadline;
}

void Connection::ArmInputTimer() {
  idle_timer_due_us_ = InputDeadlineUs();
  if (idle_timer_due_us_ == std::numeric_limits<int64_t>::max()) {
    idle_timer_.cancel();
    return;
  }
  ArmTimer(&idle_timer_, idle_timer_due_us_, &Connection::OnIdleTimer);
}

void Connection::TrackPartialFrame(uint64_t decoded_before) {
  if (in_.buffered() == 0) {
    partial_since_us_ = 0;
    return;
  }
  if (partial_since_us_ != 0 && frames_decoded_ == decoded_before) return;  // the same frame
  // A new frame began with the last read (or with the return to kReading).
  partial_since_us_ = idle_since_us_;
  // The timer is re-armed only when this frame's deadline comes before the one it waits for, so a
  // fast stream whose frames straddle reads does not re-arm it on every read.
  if (state_ == State::kReading &&
      partial_since_us_ + static_cast<int64_t>(options_.frame_timeout_ms) * 1000 <
          idle_timer_due_us_) {
    ArmInputTimer();
  }
}

void Connection::OnIdleTimer(const boost::system::error_code& ec) {
  // While kPaused the stall timer is in charge; entering kReading again re-arms this one.
  if (ec || state_ != State::kReading) return;
  const int64_t now = options_.now_us();
  if (now < InputDeadlineUs()) {  // data came meanwhile, or the frame was finished
    ArmInputTimer();
    return;
  }
  replies_.clear();
  if (partial_since_us_ != 0 &&
      now >= partial_since_us_ + static_cast<int64_t>(options_.frame_timeout_ms) * 1000) {
    if (options_.counters) ++options_.counters->frame_timeouts;
    session_.Fail(v1::Error::RESOURCE_EXHAUSTED,
                  "byte " + std::to_string(in_.offset()) + ": a frame begun " +
                      std::to_string((now - partial_since_us_) / 1000) + " ms ago is not whole (" +
                      std::to_string(in_.buffered()) + " bytes of it received; frame timeout " +
                      std::to_string(options_.frame_timeout_ms) + " ms)",
                  &replies_);
  } else {
    if (options_.counters) ++options_.counters->idle_timeouts;
    session_.Fail(v1::Error::RESOURCE_EXHAUSTED,
                  "nothing received for " + std::to_string(options_.session.idle_timeout_ms) +
                      " ms (idle timeout)",
                  &replies_);
  }
  Enqueue(&replies_);
  Drain();
}

void Connection::OnStallTimer(const boost::system::error_code& ec) {
  if (ec || (state_ != State::kPaused && state_ != State::kDraining)) return;
  const int64_t deadline =
      stall_since_us_ + static_cast<int64_t>(options_.slow_reader_timeout_ms) * 1000;
  if (options_.now_us() < deadline) {
    ArmTimer(&stall_timer_, deadline, &Connection::OnStallTimer);
    return;
  }
  if (options_.counters) ++options_.counters->slow_readers;
  const std::string message = "the client has not read its decisions for " +
                              std::to_string(options_.slow_reader_timeout_ms) + " ms (" +
                              std::to_string(queued()) + " messages queued)";
  replies_.clear();
  session_.Fail(v1::Error::RESOURCE_EXHAUSTED, message, &replies_);  // nothing if already over
  if (replies_.empty()) {
    LogEvent(LogLevel::kWarn, "client_error",
             {{"conn", std::to_string(id_)},
              {"code", "RESOURCE_EXHAUSTED"},
              {"fatal", "true"},
              {"message", message}});
  } else {
    ObserveReplies(replies_);
  }
  // The client is not reading: the error cannot be delivered behind a full socket; close now.
  CloseNow("slow reader");
}

void Connection::MaybeFinish() {
  if (state_ != State::kDraining || writing_ || queued() > 0) return;
  CloseNow(close_reason_.empty() ? "session over" : close_reason_);
}

void Connection::CloseNow(const std::string& reason) {
  if (state_ == State::kClosed) return;
  SetState(State::kClosed);
  ReportCounters();
  if (published_) {  // ended here when the session had no Goodbye (the client just closed)
    v1::Goodbye goodbye;
    goodbye.set_reason(close_reason_.empty() ? reason : close_reason_);
    goodbye.set_decisions_sent(session_.decisions_sent());
    goodbye.set_samples_received(session_.samples_received());
    goodbye.set_samples_rejected(session_.samples_rejected());
    goodbye.set_samples_late(session_.samples_late());
    options_.observers->Ended(published_.get(), goodbye);
    published_.reset();
  }
  if (subscription_) {
    subscription_->Cancel();
    subscription_.reset();
  }
  if (options_.counters) options_.counters->unsent += queued();
  LogEvent(LogLevel::kInfo, "connection_close",
           {{"conn", std::to_string(id_)},
            {"peer", peer_},
            {"reason", reason},
            {"role", session_.observer() ? "observer" : "robot"},
            {"robot", session_.observer() ? session_.observed_robot() : session_.robot_id()},
            {"session", session_.session_id()},
            {"frames", std::to_string(session_.frames())},
            {"samples", std::to_string(session_.samples_received())},
            {"rejected", std::to_string(session_.samples_rejected())},
            {"late", std::to_string(session_.samples_late())},
            {"decisions", std::to_string(session_.decisions_sent())},
            {"errors", std::to_string(session_.errors_sent())},
            {"unsent", std::to_string(queued())},
            {"duration_ms", std::to_string((options_.now_us() - started_us_) / 1000)}});
  if (on_closed_) on_closed_(id_);
}

void Connection::ReportCounters() {
  ConnectionCounters* c = options_.counters.get();
  if (!c) return;
  const uint64_t now[6] = {session_.frames(),           session_.samples_received(),
                           session_.samples_rejected(), session_.samples_late(),
                           session_.decisions_sent(),   session_.errors_sent()};
  std::atomic<uint64_t>* totals[6] = {&c->frames,       &c->samples_received, &c->samples_rejected,
                                      &c->samples_late, &c->decisions,        &c->errors};
  static_assert(sizeof now / sizeof now[0] == sizeof reported_ / sizeof reported_[0]);
  for (int i = 0; i < 6; ++i) {
    if (now[i] != reported_[i])
      totals[i]->fetch_add(now[i] - reported_[i], std::memory_order_relaxed);
    reported_[i] = now[i];
  }
}

void Connection::StartObserving() {
  std::weak_ptr<Connection> weak = weak_from_this();
  auto executor = socket_.get_executor();
  // The hub wakes a waiting subscriber once, not per event (sedmon/observer_hub.h).
  auto wake = [weak, executor] {
    boost::asio::post(executor, [weak] {
      if (auto self = weak.lock()) self->PullEvents();
    });
  };
  StatusOr<std::shared_ptr<ObserverHub::Subscription>> s = options_.observers->Subscribe(
      session_.observed_robot(), std::move(wake), kObserverQueueEvents, session_.observes_ended());
  if (!s.ok()) {
    replies_.clear();
    session_.Fail(s.status().code() == StatusCode::kResourceExhausted
                      ? v1::Error::RESOURCE_EXHAUSTED
                      : v1::Error::SHUTTING_DOWN,
                  s.status().message(), &replies_);
    Enqueue(&replies_);
    return;  // ProcessInput sees the session closed and drains
  }
  subscription_ = std::move(s).value();
  // An observer's backlog waits in the subscription, which is bounded; the kernel's send buffer
  // would otherwise hold megabytes of it for a client that stopped reading.
  boost::system::error_code ignored;
  socket_.set_option(boost::asio::socket_base::send_buffer_size(kObserverSendBufferBytes), ignored);
}

void Connection::PullEvents() {
  if (!subscription_ || state_ == State::kClosed || state_ == State::kDraining) return;
  const size_t max = options_.session.max_queued_messages;
  events_.clear();
  const bool open = subscription_->Take(&events_, queued() < max ? max - queued() : 0);
  for (const ObserverEventPtr& e : events_) {
    if (e->frame.empty()) continue;  // too large to frame (sedmon/observer_hub.h): not sent
    pending_ += e->frame;
    ++pending_messages_;
    ++pending_events_;
  }
  events_.clear();  // the events are shared: the hub's other subscribers may still hold them
  if (!open) {
    replies_.clear();
    session_.Fail(
        subscription_->fell_behind() ? v1::Error::RESOURCE_EXHAUSTED : v1::Error::SHUTTING_DOWN,
        subscription_->reason(), &replies_);
    Enqueue(&replies_);
    Drain();
    return;
  }
  DoWrite();
  if (state_ == State::kReading && queued() >= max) SetState(State::kPaused);
}

void Connection::ObserveReplies(const std::vector<v1::ServerMessage>& messages) {
  ConnectionCounters* c = options_.counters.get();
  for (const v1::ServerMessage& m : messages) {
    if (m.has_decision()) {
      if (published_) options_.observers->Decided(published_.get(), m.decision());
      if (!c) continue;
      const uint32_t us = m.decision().server_us();
      const auto& bounds = ConnectionCounters::kServerUsBuckets;
      const size_t bucket =
          static_cast<size_t>(std::lower_bound(bounds.begin(), bounds.end(), us) - bounds.begin());
      c->server_us_buckets[bucket].fetch_add(1, std::memory_order_relaxed);
      c->server_us_sum.fetch_add(us, std::memory_order_relaxed);
    } else if (m.has_welcome()) {
      if (session_.observer()) {
        LogEvent(LogLevel::kInfo, "observe",
                 {{"conn", std::to_string(id_)},
                  {"observer", session_.observer_id()},
                  {"robot", session_.observed_robot().empty() ? "*" : session_.observed_robot()}});
        continue;
      }
      if (options_.observers) {
        published_ = options_.observers->Started(id_, session_.robot_id(), session_.session_id(),
                                                 m.welcome(), peer_);
      }
      LogEvent(LogLevel::kInfo, "hello",
               {{"conn", std::to_string(id_)},
                {"robot", session_.robot_id()},
                {"session", session_.session_id()},
                {"model", m.welcome().model_id()}});
    } else if (m.has_error()) {
      if (c) {
        const int code =
            std::clamp(static_cast<int>(m.error().code()), 0, ConnectionCounters::kErrorCodes - 1);
        c->errors_by_code[static_cast<size_t>(code)].fetch_add(1, std::memory_order_relaxed);
      }
      LogEvent(m.error().fatal() ? LogLevel::kWarn : LogLevel::kInfo, "client_error",
               {{"conn", std::to_string(id_)},
                {"code", v1::Error::Code_Name(m.error().code())},
                {"fatal", m.error().fatal() ? "true" : "false"},
                {"message", m.error().message()}});
    } else if (m.has_notice()) {
      const v1::StreamNotice& n = m.notice();
      const bool absent = n.kind() == v1::StreamNotice::ABSENT;
      auto id = StreamFromNumber(static_cast<int>(n.stream()));
      if (c && absent && id.ok()) {
        c->streams_absent[static_cast<size_t>(StreamIndex(*id))].fetch_add(
            1, std::memory_order_relaxed);
      }
      // Once per session and stream: its first absence and the end of that one. A stream that
      // comes and goes is in the client's notices and the counter, not a log line each time.
      if (n.count() == 1) {
        LogEvent(absent ? LogLevel::kWarn : LogLevel::kInfo,
                 absent ? "stream_absent" : "stream_resumed",
                 {{"conn", std::to_string(id_)},
                  {"robot", session_.robot_id()},
                  {"session", session_.session_id()},
                  {"stream", id.ok() ? GetStreamInfo(*id).name : "?"},
                  {"message", n.message()}});
      }
    } else if (m.has_goodbye()) {
      close_reason_ = m.goodbye().reason();
      if (published_) {
        options_.observers->Ended(published_.get(), m.goodbye());
        published_.reset();
      }
    }
  }
}

}  // namespace sed
