#pragma once
// One client connection of the daemon (Boost.Asio, after the Asio HTTP server and Beast's advanced
// server): it owns its socket, a Session (infer/session.h) and a bounded outgoing queue, and keeps
// itself alive through shared_from_this for as long as an operation is pending. Every handler runs
// on the connection's strand (the socket's executor), so the Session needs no lock.
//
// Reading: bytes -> DecodeFrame -> Session::OnFrame -> replies queued. One write in flight, the
// rest queued: the replies of every frame decoded from one read, and whatever queues while a write
// is in flight, go out in the next single write (one send() for many decisions under load). Queue
// policy (docs/daemon.md): when max_queued_messages replies wait, the connection stops reading
// (backpressure: TCP then slows the client) and resumes at half; if it stays paused for
// slow_reader_timeout_ms the client is not reading, and it gets a fatal RESOURCE_EXHAUSTED (best
// effort) and is closed. The bound is soft by the replies of one frame. A client silent for
// idle_timeout_ms is closed the same way. After a fatal error, Goodbye or Stop() the connection
// writes what is queued and closes. Over TLS (options.tls) the handshake comes first, within
// tls_handshake_timeout_ms; a failed one is logged (event=tls_handshake_failed) and closed, and
// nothing else differs (infer/transport.h).
// Thread-safety: Start and Stop may be called from any thread; the rest runs on the strand.

#include <boost/asio.hpp>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "infer/session.h"
#include "infer/transport.h"

namespace sed {

struct ConnectionOptions {
  SessionOptions session;  // also holds the frame size, idle timeout and queue depth in force
  int slow_reader_timeout_ms = kSlowReaderTimeoutMs;
  int socket_send_buffer_bytes = 0;  // SO_SNDBUF; 0 keeps the system's (tests make it small)
  std::shared_ptr<boost::asio::ssl::context> tls;  // null: plain TCP (infer/tls_context.h)
  int tls_handshake_timeout_ms = kTlsHandshakeTimeoutMs;
};

class Connection : public std::enable_shared_from_this<Connection> {
 public:
  using ClosedFn = std::function<void(uint64_t id)>;
  // REQUIRES: socket's executor is a strand (acceptor.async_accept(make_strand(io), ...)).
  Connection(boost::asio::ip::tcp::socket socket, uint64_t id, ModelSource models,
             ConnectionOptions options, ClosedFn on_closed);

  void Start();
  // Graceful stop: queued decisions, then Error(SHUTTING_DOWN) and Goodbye, then close.
  void Stop();
  // Refuses the connection (too many sessions): a fatal error and Goodbye, then close.
  void Reject(const std::string& why);

  uint64_t id() const { return id_; }

 private:
  // options with on_late logging this connection's late samples (rate-limited by the session).
  SessionOptions WithLateLog(SessionOptions options);
  // TLS: the handshake, then `then`; plain TCP: `then` at once.
  void Handshake(std::function<void()> then);
  void DoRead();
  void OnRead(const boost::system::error_code& ec, size_t n);
  void ProcessInput();
  void Send(std::vector<v1::ServerMessage>* messages);
  size_t queued() const { return pending_messages_ + inflight_messages_; }
  void DoWrite();
  void OnWrite(const boost::system::error_code& ec, size_t n);
  void ArmIdleTimer();
  void OnIdleTimer(const boost::system::error_code& ec);
  void OnStallTimer(const boost::system::error_code& ec);
  void MaybeFinish();  // closes once the session is over and the queue is written
  void CloseNow(const std::string& reason);
  void LogErrors(const std::vector<v1::ServerMessage>& messages);

  Transport socket_;  // TCP, or TLS over it
  boost::asio::steady_timer idle_timer_, stall_timer_;
  const uint64_t id_;
  std::string peer_;
  ConnectionOptions options_;
  Session session_;
  ClosedFn on_closed_;

  std::vector<uint8_t> in_;  // received bytes [0, in_size_) not yet decoded
  size_t in_size_ = 0;
  size_t read_size_;  // bytes asked of the next read: grows while reads fill it, shrinks after
  uint64_t stream_offset_ = 0;  // bytes of the stream before in_[0], for error messages
  int64_t last_read_us_ = 0;
  bool reading_ = false;     // a read is in flight
  bool paused_ = false;      // queue full: not reading
  bool input_done_ = false;  // EOF or session closed: no more reads
  bool closed_ = false;
  bool ready_ = false;  // handshake done (at once for TCP): the session may read and write
  bool handshake_timed_out_ = false;

  // Encoded frames: pending_ fills while inflight_ is being written (writing_), then they swap.
  std::string pending_, inflight_;
  size_t pending_messages_ = 0, inflight_messages_ = 0;
  bool writing_ = false;
  bool batching_ = false;  // ProcessInput is decoding a read: write once it is done
  std::vector<v1::ServerMessage> replies_;  // scratch
  int64_t started_us_ = 0;
  std::string close_reason_;
};

}  // namespace sed
