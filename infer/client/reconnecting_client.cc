#include "sedmon/reconnecting_client.h"

#include <thread>
#include <utility>

namespace sed {

ReconnectingClient::ReconnectingClient(ClientOptions options, ReconnectPolicy policy, Replay replay)
    : client_(std::move(options)), policy_(policy), backoff_(policy), replay_mode_(replay) {}

namespace {
// Samples per message when the replay buffer is sent again (far below kMaxFrameBytes).
constexpr int kResendSamplesPerMessage = 1000;
}  // namespace

Status ReconnectingClient::Connect(const std::string& host, uint16_t port, int timeout_ms) {
  SED_RETURN_IF_ERROR(ValidateReconnectPolicy(policy_));
  client_.Close();
  state_ = State::kIdle;
  failed_ = Status::Ok();
  host_ = host;
  port_ = port;
  connect_timeout_ms_ = timeout_ms;
  hello_.reset();
  pending_goodbye_.reset();
  last_decision_t_.reset();
  gap_.reset();
  reconnects_ = reconnects_reported_ = 0;
  replay_.Clear();
  samples_resent_ = decisions_repeated_ = 0;
  return client_.Connect(host, port, timeout_ms);
}

Status ReconnectingClient::Hello(const v1::Hello& hello, int timeout_ms) {
  SED_RETURN_IF_ERROR(client_.Hello(hello, timeout_ms));
  hello_ = hello;
  hello_timeout_ms_ = timeout_ms;
  replay_.Clear();  // a new session: nothing of an earlier one is sent again
  replay_.Configure(client_.welcome());
  if (state_ == State::kIdle) state_ = State::kConnected;
  return Status::Ok();
}

bool ReconnectingClient::MayReconnect() const {
  return policy_.enabled() && (state_ == State::kConnected || state_ == State::kShuttingDown);
}

Status ReconnectingClient::Send(const v1::ClientMessage& message) {
  std::string frame;
  SED_RETURN_IF_ERROR(FrameClientMessage(message, &frame));
  if (state_ == State::kGivenUp) return failed_;
  if (state_ == State::kReconnecting && message.has_end()) {  // no session to end: stop trying
    state_ = State::kEnded;
    reconnects_reported_ = reconnects_;
    return Status::Ok();
  }
  // An attempt that is due is made here too, so that a loop that mostly sends reconnects on time.
  if (state_ == State::kReconnecting && Clock::now() >= next_attempt_) {
    SED_RETURN_IF_ERROR(Attempt());
  }
  const bool replaying = replay_mode_ == Replay::kWindow && policy_.enabled();
  if (state_ == State::kReconnecting) {
    if (!message.has_samples()) {
      return Status::FailedPrecondition("not connected: reconnecting to " + host_ + ":" +
                                        std::to_string(port_) + " (" + gap_->reason + ")");
    }
    if (replaying) {
      for (const v1::Sample& sample : message.samples().samples()) replay_.Add(sample);
      gap_->samples_dropped = replay_.dropped() - dropped_at_loss_;
    } else {
      CountDropped(message);
    }
    return Status::Ok();
  }
  // Kept before sending: what the daemon may not have taken is sent again after a loss.
  if (replaying && message.has_samples()) {
    for (const v1::Sample& sample : message.samples().samples()) replay_.Add(sample);
  }
  Status sent = client_.SendBytes(frame);
  if (sent.ok()) {
    if (message.has_end()) state_ = State::kEnded;
    return sent;
  }
  if (!MayReconnect()) return sent;
  Lost(sent.message());
  if (!replaying) CountDropped(message);
  return Status::Ok();
}

Status ReconnectingClient::SendSamples(const v1::Samples& samples) {
  v1::ClientMessage m;
  *m.mutable_samples() = samples;
  return Send(m);
}

Status ReconnectingClient::SendEnd() {
  v1::ClientMessage m;
  m.mutable_end();
  return Send(m);
}

void ReconnectingClient::CountDropped(const v1::ClientMessage& message) {
  if (gap_ && message.has_samples()) gap_->samples_dropped += message.samples().samples_size();
}

void ReconnectingClient::Lost(const std::string& reason) {
  client_.Close();
  state_ = State::kReconnecting;
  reconnects_reported_ = reconnects_;  // a reconnect not yet reported is superseded by this loss
  Gap gap;
  gap.lost_at = Clock::now();
  gap.reason = reason;
  gap.goodbye = std::exchange(pending_goodbye_, std::nullopt);
  gap.last_decision_t = last_decision_t_;
  gap_ = std::move(gap);
  backoff_.Reset();
  dropped_at_loss_ = replay_.dropped();
  // enabled(): at least one attempt.
  next_attempt_ = gap_->lost_at + *backoff_.Next();
}

Status ReconnectingClient::Attempt() {
  Status s = client_.Connect(host_, port_, connect_timeout_ms_);
  v1::Error::Code refusal = v1::Error::CODE_UNSPECIFIED;
  if (s.ok()) {
    // The replay resends whole blocks: only windows holding an earlier block are partial.
    v1::Hello hello = *hello_;
    if (replay_mode_ == Replay::kWindow) {
      if (std::optional<double> from = replay_.complete_from_t()) hello.set_complete_from_t(*from);
    }
    s = client_.Hello(hello, hello_timeout_ms_, &refusal);
  }
  gap_->attempts = backoff_.attempts();
  const std::string where = host_ + ":" + std::to_string(port_);
  if (s.ok()) {
    state_ = State::kConnected;
    gap_->restored = true;
    gap_->restored_at = Clock::now();
    ++reconnects_;
    last_decision_t_.reset();
    if (replay_mode_ == Replay::kWindow) {
      replay_.Configure(client_.welcome());
      Resend();
    }
    return Status::Ok();
  }
  client_.Close();
  gap_->last_error = s.message();
  // A daemon stopping or full may take us a moment later; any other refusal (the token, the
  // version, the model name) will not change by retrying.
  if (refusal != v1::Error::CODE_UNSPECIFIED && refusal != v1::Error::SHUTTING_DOWN &&
      refusal != v1::Error::RESOURCE_EXHAUSTED) {
    state_ = State::kGivenUp;
    failed_ = Status::FailedPrecondition("lost the connection to " + where + " (" + gap_->reason +
                                         "); reconnect attempt " + std::to_string(gap_->attempts) +
                                         " refused: " + s.message());
    return failed_;
  }
  const std::optional<std::chrono::milliseconds> delay = backoff_.Next();
  if (!delay) {
    state_ = State::kGivenUp;
    const auto away =
        std::chrono::duration_cast<std::chrono::milliseconds>(Clock::now() - gap_->lost_at);
    failed_ =
        Status::IoError("lost the connection to " + where + " (" + gap_->reason + "); " +
                        std::to_string(gap_->attempts) + " reconnect attempts in " +
                        std::to_string(away.count()) + " ms failed, the last: " + s.message());
    return failed_;
  }
  next_attempt_ = Clock::now() + *delay;
  return Status::Ok();
}

bool ReconnectingClient::Resend() {
  const std::deque<v1::Sample>& again = replay_.samples();
  for (size_t i = 0; i < again.size();) {
    v1::ClientMessage m;
    for (int n = 0; i < again.size() && n < kResendSamplesPerMessage; ++i, ++n) {
      *m.mutable_samples()->add_samples() = again[i];
    }
    std::string frame;
    Status s = FrameClientMessage(m, &frame);
    if (s.ok()) s = client_.SendBytes(frame);
    if (!s.ok()) {
      // The new session is lost too: an outage of its own, reported as one (the buffer is kept).
      Lost("sending the replay to the new session: " + s.message());
      return false;
    }
    samples_resent_ += static_cast<uint64_t>(m.samples().samples_size());
  }
  return true;
}

StatusOr<ReconnectingClient::ReadResult> ReconnectingClient::Read(v1::ServerMessage* message,
                                                                  int timeout_ms) {
  const auto deadline = Clock::now() + std::chrono::milliseconds(timeout_ms);
  for (;;) {
    if (state_ == State::kGivenUp) return failed_;
    if (reconnects_reported_ < reconnects_) {
      reconnects_reported_ = reconnects_;
      return ReadResult::kReconnected;
    }
    if (state_ == State::kReconnecting) {
      if (next_attempt_ > deadline) {
        std::this_thread::sleep_until(deadline);
        return ReadResult::kTimeout;
      }
      std::this_thread::sleep_until(next_attempt_);
      SED_RETURN_IF_ERROR(Attempt());
      continue;
    }
    StatusOr<Client::ReadResult> once = client_.ReadUntil(message, deadline);
    if (!once.ok()) {
      // A bad frame is the daemon's bug or another protocol on the port: not a lost connection.
      if (!MayReconnect() || once.status().code() != StatusCode::kIoError) return once.status();
      Lost(once.status().message());
      continue;
    }
    if (*once == Client::ReadResult::kTimeout) return ReadResult::kTimeout;
    if (*once == Client::ReadResult::kClosed) {
      if (!MayReconnect()) return ReadResult::kClosed;
      Lost(state_ == State::kShuttingDown ? shutdown_reason_
                                          : "the daemon closed the connection without a Goodbye");
      continue;
    }
    if (!policy_.enabled()) return ReadResult::kMessage;
    if (message->has_decision()) {
      // kWindow: a decision a new session made again from the replay was read before.
      if (replay_mode_ == Replay::kWindow && !replay_.Decided(message->decision().t())) {
        ++decisions_repeated_;
        continue;
      }
      last_decision_t_ = message->decision().t();
    }
    // A stopping daemon (SIGTERM, a rolling restart): its Error and Goodbye end a session the
    // caller did not end; they go into the Gap instead of the caller's loop.
    if (MayReconnect() && message->has_error() && message->error().fatal() &&
        message->error().code() == v1::Error::SHUTTING_DOWN) {
      state_ = State::kShuttingDown;
      shutdown_reason_ = "the daemon is shutting down: " + message->error().message();
      continue;
    }
    if (state_ == State::kShuttingDown && message->has_goodbye()) {
      pending_goodbye_ = message->goodbye();
      Lost(shutdown_reason_);
      continue;
    }
    if (message->has_goodbye()) state_ = State::kEnded;
    return ReadResult::kMessage;
  }
}

void ReconnectingClient::ShutdownSend() {
  if (state_ != State::kGivenUp) state_ = State::kEnded;
  client_.ShutdownSend();
}

void ReconnectingClient::Close() {
  if (state_ != State::kGivenUp) state_ = State::kEnded;
  reconnects_reported_ = reconnects_;
  client_.Close();
}

}  // namespace sed
