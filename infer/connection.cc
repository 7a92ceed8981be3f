#include "infer/connection.h"

#include <algorithm>
#include <chrono>
#include <cstring>

#include "infer/frame_codec.h"
#include "infer/log.h"

namespace sed {
namespace {

// Per-connection read buffer: small, because thousands of sessions each hold one (issue 6 budgets
// 64 KiB per session in all). It grows for a large frame and is released once that frame is done.
// A client that keeps filling it (a fast stream) gets larger reads, up to kMaxReadChunk, so that a
// read takes many frames at once; a quiet one goes back to kReadChunk.
constexpr size_t kReadChunk = 8 * 1024;
constexpr size_t kMaxReadChunk = 64 * 1024;
// An outgoing buffer that grew past this (a burst of replies) is released once written.
constexpr size_t kKeepWriteBuffer = 16 * 1024;

int64_t NowUs() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

}  // namespace

Connection::Connection(boost::asio::ip::tcp::socket socket, uint64_t id, ModelSource models,
                       ConnectionOptions options, ClosedFn on_closed)
    : socket_(std::move(socket), options.tls),
      idle_timer_(socket_.get_executor()),
      stall_timer_(socket_.get_executor()),
      id_(id),
      options_(std::move(options)),
      session_(std::move(models), WithLateLog(options_.session)),
      on_closed_(std::move(on_closed)) {
  read_size_ = kReadChunk;
  boost::system::error_code ec;
  const auto ep = socket_.remote_endpoint(ec);
  peer_ = ec ? "?" : ep.address().to_string() + ":" + std::to_string(ep.port());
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

void Connection::Start() {
  boost::asio::dispatch(socket_.get_executor(), [self = shared_from_this()] {
    self->started_us_ = NowUs();
    LogEvent(LogLevel::kInfo, "connection_open",
             {{"conn", std::to_string(self->id_)},
              {"peer", self->peer_},
              {"transport", self->socket_.tls() ? "tls" : "tcp"}});
    self->Handshake([self] {
      self->ArmIdleTimer();
      self->DoRead();
    });
  });
}

void Connection::Handshake(std::function<void()> then) {
  if (!socket_.tls()) {
    ready_ = true;
    then();
    return;
  }
  idle_timer_.expires_after(std::chrono::milliseconds(options_.tls_handshake_timeout_ms));
  idle_timer_.async_wait([self = shared_from_this()](const boost::system::error_code& ec) {
    if (ec || self->ready_ || self->closed_) return;
    self->handshake_timed_out_ = true;
    boost::system::error_code ignored;
    self->socket_.close(ignored);  // the handshake then completes with an error
  });
  socket_.async_handshake([self = shared_from_this(),
                           then = std::move(then)](const boost::system::error_code& ec) {
    if (self->closed_) return;
    if (ec) {
      LogEvent(LogLevel::kWarn, "tls_handshake_failed",
               {{"conn", std::to_string(self->id_)},
                {"peer", self->peer_},
                {"error", self->handshake_timed_out_
                              ? "no handshake within " +
                                    std::to_string(self->options_.tls_handshake_timeout_ms) + " ms"
                              : ec.message()}});
      self->CloseNow("tls handshake failed");
      return;
    }
    self->idle_timer_.cancel();
    self->ready_ = true;
    LogEvent(LogLevel::kDebug, "tls_established",
             {{"conn", std::to_string(self->id_)}, {"tls", self->socket_.Describe()}});
    then();
  });
}

void Connection::Stop() {
  boost::asio::dispatch(socket_.get_executor(), [self = shared_from_this()] {
    if (self->closed_ || self->session_.closed()) return;
    if (!self->ready_) {  // still in the TLS handshake: there is no session to say goodbye to
      self->CloseNow("daemon stopping");
      return;
    }
    self->replies_.clear();
    self->session_.Shutdown(&self->replies_);
    self->Send(&self->replies_);
    self->input_done_ = true;
    boost::system::error_code ignored;
    self->socket_.shutdown(boost::asio::ip::tcp::socket::shutdown_receive, ignored);
    self->MaybeFinish();
  });
}

void Connection::Reject(const std::string& why) {
  boost::asio::dispatch(socket_.get_executor(), [self = shared_from_this(), why] {
    self->started_us_ = NowUs();
    LogEvent(LogLevel::kWarn, "connection_rejected",
             {{"conn", std::to_string(self->id_)}, {"peer", self->peer_}, {"why", why}});
    // Over TLS the refusal is sent after the handshake, so that the client can read why.
    self->Handshake([self, why] {
      self->replies_.clear();
      self->session_.Fail(v1::Error::RESOURCE_EXHAUSTED, why, &self->replies_);
      self->Send(&self->replies_);
      self->input_done_ = true;
      self->MaybeFinish();
    });
  });
}

void Connection::DoRead() {
  if (reading_ || paused_ || input_done_ || closed_) return;
  if (in_.size() < in_size_ + read_size_) in_.resize(in_size_ + read_size_);
  reading_ = true;
  socket_.async_read_some(boost::asio::buffer(in_.data() + in_size_, read_size_),
                          [self = shared_from_this()](const boost::system::error_code& ec,
                                                      size_t n) { self->OnRead(ec, n); });
}

void Connection::OnRead(const boost::system::error_code& ec, size_t n) {
  reading_ = false;
  if (closed_) return;
  if (ec) {
    input_done_ = true;
    if (session_.closed()) {  // we stopped reading on purpose (Stop, fatal error)
      MaybeFinish();
      return;
    }
    // A TLS peer's end without close_notify is its end of stream (infer/transport.h).
    if (ec == boost::asio::error::eof || ec == boost::asio::ssl::error::stream_truncated) {
      if (in_size_ > 0) {
        replies_.clear();
        session_.Fail(v1::Error::BAD_FRAME,
                      "byte " + std::to_string(stream_offset_) +
                          ": the connection ended inside a frame (" + std::to_string(in_size_) +
                          " bytes of it received)",
                      &replies_);
        Send(&replies_);
        MaybeFinish();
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
  in_size_ += n;
  last_read_us_ = NowUs();
  ProcessInput();
  DoRead();
}

void Connection::ProcessInput() {
  size_t pos = 0;
  batching_ = true;  // the replies of all these frames go out in one write, below
  while (!session_.closed() && queued() < options_.session.max_queued_messages) {
    Frame frame;
    std::string error;
    const DecodeResult r = DecodeFrame(in_.data() + pos, in_.data() + in_size_, &frame, &error,
                                       options_.session.max_frame_bytes);
    if (r == DecodeResult::kNeedMore) break;
    replies_.clear();
    if (r == DecodeResult::kBad) {
      // "byte N" in the decoder's message is relative to the frame; make it absolute.
      session_.Fail(v1::Error::BAD_FRAME,
                    "frame at stream byte " + std::to_string(stream_offset_ + pos) + ": " + error,
                    &replies_);
      Send(&replies_);
      break;
    }
    session_.OnFrame(frame.payload, frame.size, last_read_us_, &replies_);
    Send(&replies_);
    pos += frame.consumed;
  }
  batching_ = false;
  DoWrite();
  if (pos > 0) {
    std::memmove(in_.data(), in_.data() + pos, in_size_ - pos);
    in_size_ -= pos;
    stream_offset_ += pos;
    if (in_size_ == 0 && in_.capacity() > 2 * kMaxReadChunk) std::vector<uint8_t>().swap(in_);
  }
  if (session_.closed()) {
    input_done_ = true;
    MaybeFinish();
    return;
  }
  if (queued() >= options_.session.max_queued_messages && !paused_) {
    paused_ = true;
    LogEvent(LogLevel::kWarn, "backpressure",
             {{"conn", std::to_string(id_)}, {"queued", std::to_string(queued())}});
    stall_timer_.expires_after(std::chrono::milliseconds(options_.slow_reader_timeout_ms));
    stall_timer_.async_wait(
        [self = shared_from_this()](const boost::system::error_code& e) { self->OnStallTimer(e); });
  }
}

void Connection::Send(std::vector<v1::ServerMessage>* messages) {
  LogErrors(*messages);
  for (const v1::ServerMessage& m : *messages) {
    if (!AppendFrame(m, &pending_, options_.session.max_frame_bytes))
      continue;  // cannot happen: ours are small
    ++pending_messages_;
  }
  messages->clear();
  if (!batching_) DoWrite();
}

void Connection::DoWrite() {
  if (writing_ || pending_messages_ == 0 || closed_) return;
  writing_ = true;
  inflight_.swap(pending_);  // pending_ now holds the last write's (cleared) buffer
  inflight_messages_ = pending_messages_;
  pending_messages_ = 0;
  boost::asio::async_write(socket_, boost::asio::buffer(inflight_),
                           [self = shared_from_this()](const boost::system::error_code& ec,
                                                       size_t n) { self->OnWrite(ec, n); });
}

void Connection::OnWrite(const boost::system::error_code& ec, size_t) {
  writing_ = false;
  if (closed_) return;
  if (ec) {
    CloseNow("write error: " + ec.message());
    return;
  }
  inflight_messages_ = 0;
  if (inflight_.capacity() > kKeepWriteBuffer) {
    std::string().swap(inflight_);
  } else {
    inflight_.clear();
  }
  if (paused_ && queued() <= options_.session.max_queued_messages / 2) {
    paused_ = false;
    stall_timer_.cancel();
    ProcessInput();  // frames already buffered first; writes what they produce
    DoRead();
  }
  DoWrite();
  MaybeFinish();
}

void Connection::ArmIdleTimer() {
  idle_timer_.expires_after(std::chrono::milliseconds(options_.session.idle_timeout_ms));
  idle_timer_.async_wait(
      [self = shared_from_this()](const boost::system::error_code& ec) { self->OnIdleTimer(ec); });
}

void Connection::OnIdleTimer(const boost::system::error_code& ec) {
  if (ec || closed_ || input_done_) return;
  const int64_t idle_us = NowUs() - (last_read_us_ > 0 ? last_read_us_ : started_us_);
  const int64_t limit_us = static_cast<int64_t>(options_.session.idle_timeout_ms) * 1000;
  if (idle_us < limit_us || paused_) {  // data came meanwhile, or the stall timer is in charge
    idle_timer_.expires_after(std::chrono::microseconds(paused_ ? limit_us : limit_us - idle_us));
    idle_timer_.async_wait(
        [self = shared_from_this()](const boost::system::error_code& e) { self->OnIdleTimer(e); });
    return;
  }
  replies_.clear();
  session_.Fail(v1::Error::RESOURCE_EXHAUSTED,
                "nothing received for " + std::to_string(options_.session.idle_timeout_ms) +
                    " ms (idle timeout)",
                &replies_);
  Send(&replies_);
  input_done_ = true;
  boost::system::error_code ignored;
  socket_.shutdown(boost::asio::ip::tcp::socket::shutdown_receive, ignored);
  MaybeFinish();
}

void Connection::OnStallTimer(const boost::system::error_code& ec) {
  if (ec || closed_ || !paused_) return;
  replies_.clear();
  session_.Fail(v1::Error::RESOURCE_EXHAUSTED,
                "the client has not read its decisions for " +
                    std::to_string(options_.slow_reader_timeout_ms) + " ms (" +
                    std::to_string(queued()) + " messages queued)",
                &replies_);
  LogErrors(replies_);
  // The client is not reading: the error cannot be delivered behind a full socket; close now.
  CloseNow("slow reader");
}

void Connection::MaybeFinish() {
  if (closed_ || !session_.closed() || writing_ || queued() > 0) return;
  CloseNow(close_reason_.empty() ? "session over" : close_reason_);
}

void Connection::CloseNow(const std::string& reason) {
  if (closed_) return;
  closed_ = true;
  boost::system::error_code ignored;
  socket_.shutdown(boost::asio::ip::tcp::socket::shutdown_both, ignored);
  socket_.close(ignored);
  idle_timer_.cancel();
  stall_timer_.cancel();
  LogEvent(LogLevel::kInfo, "connection_close",
           {{"conn", std::to_string(id_)},
            {"peer", peer_},
            {"reason", reason},
            {"robot", session_.robot_id()},
            {"session", session_.session_id()},
            {"frames", std::to_string(session_.frames())},
            {"samples", std::to_string(session_.samples_received())},
            {"rejected", std::to_string(session_.samples_rejected())},
            {"late", std::to_string(session_.samples_late())},
            {"decisions", std::to_string(session_.decisions_sent())},
            {"errors", std::to_string(session_.errors_sent())},
            {"unsent", std::to_string(queued())},
            {"duration_ms", std::to_string((NowUs() - started_us_) / 1000)}});
  if (on_closed_) on_closed_(id_);
}

void Connection::LogErrors(const std::vector<v1::ServerMessage>& messages) {
  for (const v1::ServerMessage& m : messages) {
    if (m.has_welcome()) {
      LogEvent(LogLevel::kInfo, "hello",
               {{"conn", std::to_string(id_)},
                {"robot", session_.robot_id()},
                {"session", session_.session_id()},
                {"model", m.welcome().model_id()}});
    } else if (m.has_error()) {
      LogEvent(m.error().fatal() ? LogLevel::kWarn : LogLevel::kInfo, "client_error",
               {{"conn", std::to_string(id_)},
                {"code", v1::Error::Code_Name(m.error().code())},
                {"fatal", m.error().fatal() ? "true" : "false"},
                {"message", m.error().message()}});
    } else if (m.has_goodbye()) {
      close_reason_ = m.goodbye().reason();
    }
  }
}

}  // namespace sed
