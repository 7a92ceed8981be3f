#pragma once
// One client connection of the daemon (Boost.Asio, after the Asio HTTP server and Beast's advanced
// server): it owns its socket, a Session (infer/session/include/sedmon/session.h), a FrameReader
// and a bounded outgoing queue, and keeps itself alive through shared_from_this for as long as an
// operation is pending. Every handler runs on the connection's strand (the socket's executor), so
// the Session needs no lock. Thread-safety: Start, Stop and Reject may be called from any thread;
// the rest (state() included) runs on the strand.
//
// Reading: bytes -> FrameReader -> Session::OnFrame -> replies queued. One write in flight, the
// rest queued: the replies of every frame decoded from one read, and whatever queues while a write
// is in flight, go out in the next single write (one send() for many decisions under load).
//
// Lifecycle (ConnectionState; every transition goes through Connection::SetState, which does the
// entry and exit actions noted here):
//
//   kHandshake --handshake done (at once for TCP)--> kReading     arms the idle timer
//   kReading   --max_queued_messages queued--------> kPaused      event=backpressure, stall timer
//   kPaused    --queue written down to half--------> kReading     frames already buffered first
//   kReading | kPaused | kHandshake (Reject only)
//              --end of input: EndSession/Goodbye, fatal error, EOF inside a frame, idle timeout,
//                Stop()-------------------------------> kDraining   no more reads, stall timer
//   kDraining  --queue written----------------------> kClosed
//   any        --TLS handshake failed or timed out, I/O error, EOF between frames, stall timeout,
//                Stop() during the handshake----------> kClosed     socket closed, timers cancelled
//
// Queue policy (docs/daemon.md): the bound is soft by the replies of one frame; a connection paused
// (or draining) for slow_reader_timeout_ms belongs to a client that does not read: it gets a fatal
// RESOURCE_EXHAUSTED (logged; it cannot be delivered behind a full socket) and is closed at once.
// A client silent for idle_timeout_ms while kReading gets a fatal RESOURCE_EXHAUSTED and is
// drained; so does one whose frame, once its first byte has arrived, is not whole within
// frame_timeout_ms of reading (a trickle of bytes restarts the idle timeout, not this one). Over
// TLS (options.tls) the handshake must end within tls_handshake_timeout_ms; a failed one is logged
// (event=tls_handshake_failed) and closed; nothing else differs
// (infer/server/include/sedmon/transport.h). Every timeout is decided on options.now_us (tests
// inject a fake clock, see timer_poll_ms).
//
// Observers (Session::observer(), after Observe): the connection holds an ObserverHub
// subscription and appends its events' frames (encoded once by the hub for every observer) to the
// outgoing queue while the queue has room. It takes when the hub wakes it (or a pause ends): at
// once for an event after a quiet spell, else at the hub's next batching tick, so that a busy
// fleet's events go out in one write per window (sedmon/observer_hub.h).
// With the queue full it is kPaused like a robot (and dropped as a slow reader after the same
// timeout), while the events wait in the subscription, which drops it at once when that fills. An
// observer has no idle timeout: it may stay silent.

#include <array>
#include <atomic>
#include <boost/asio.hpp>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "sedmon/frame_codec.h"
#include "sedmon/observer_hub.h"
#include "sedmon/session.h"
#include "sedmon/transport.h"

namespace sed {

enum class ConnectionState { kHandshake, kReading, kPaused, kDraining, kClosed };
const char* ConnectionStateName(ConnectionState state);

// Totals over every connection that shares them (the server's, Server::Stats). Each connection
// adds to them on its strand; relaxed atomics: each total is exact, a set read together is not a
// snapshot taken at one instant.
struct ConnectionCounters {
  std::atomic<uint64_t> frames{0}, samples_received{0}, samples_rejected{0}, samples_late{0},
      decisions{0}, errors{0};  // the session's counts (connection_close's fields)
  std::atomic<uint64_t> bytes_in{0}, bytes_out{0};
  std::atomic<uint64_t> unsent{0};        // messages still queued when a connection closed
  std::atomic<uint64_t> backpressure{0};  // times a connection was paused (queue full)
  std::atomic<uint64_t> idle_timeouts{0}, slow_readers{0}, tls_handshake_failures{0};
  std::atomic<uint64_t> frame_timeouts{0};  // a frame begun and not whole within frame_timeout_ms
  // Observer connections' writes, and the events they carried: events per write is the batching.
  std::atomic<uint64_t> observer_writes{0}, observer_events{0};
  // Error messages sent, by v1::Error code (a code past the table counts in its last entry).
  static constexpr int kErrorCodes = 10;
  std::array<std::atomic<uint64_t>, kErrorCodes> errors_by_code{};
  // Decisions by their server_us (the daemon's time from the block's closing sample to the
  // decision): counts at or under each bound of kServerUsBuckets, then above the last.
  static constexpr std::array<uint32_t, 12> kServerUsBuckets = {
      50, 100, 200, 500, 1000, 2000, 5000, 10000, 20000, 50000, 100000, 1000000};
  std::array<std::atomic<uint64_t>, kServerUsBuckets.size() + 1> server_us_buckets{};
  std::atomic<uint64_t> server_us_sum{0};
  // StreamNotice ABSENT sent, by StreamIndex (sedmon/features.h).
  std::array<std::atomic<uint64_t>, kNumStreams> streams_absent{};
};

struct ConnectionOptions {
  SessionOptions session;  // also holds the frame size, idle timeout and queue depth in force
  int slow_reader_timeout_ms = kSlowReaderTimeoutMs;
  int frame_timeout_ms = kDefaultFrameTimeoutMs;  // a begun frame must be whole within this
  int socket_send_buffer_bytes = 0;  // SO_SNDBUF; 0 keeps the system's (tests make it small)
  std::shared_ptr<boost::asio::ssl::context>
      tls;  // null: plain TCP (infer/server/include/sedmon/tls_context.h)
  int tls_handshake_timeout_ms = kTlsHandshakeTimeoutMs;

  // The clock of the idle, slow-reader and handshake timeouts and of the frames' received times
  // (monotonic microseconds); null: steady_clock. The session's clock (server_us) must be the
  // same one: session.now_us is set to it when null.
  std::function<int64_t()> now_us;
  // > 0: a timer wakes at least this often (real time) to look at now_us, so that a fake clock
  // moved ahead is noticed (as Asio's timers/time_t_timer example does with wait_traits). 0: the
  // timers sleep until their deadline, right for a clock that runs at real speed.
  int timer_poll_ms = 0;
  // Null: not counted.
  std::shared_ptr<ConnectionCounters> counters;
  // Null: no observers; nothing is published. Else a robot's session publishes its events there
  // and an Observe is taken (infer/server/include/sedmon/observer_hub.h).
  std::shared_ptr<ObserverHub> observers;
  // Called on the strand at every state change, with the queue length then (tests).
  std::function<void(ConnectionState to, size_t queued)> on_state;
};

// Who a connection is from (infer/server/include/sedmon/proxy_protocol.h): the socket's peer,
// unless a listed balancer's PROXY header named the robot behind it.
struct ConnectionPeer {
  std::string address;  // "ip:port"; empty: the socket's remote endpoint
  std::string via;      // the balancer's "ip:port" when a PROXY header named `address`
  // First bytes that are a PROXY header get a fatal error: the peer is not a listed balancer.
  bool refuse_proxy_header = true;
};

class Connection : public std::enable_shared_from_this<Connection> {
 public:
  using State = ConnectionState;
  using ClosedFn = std::function<void(uint64_t id)>;
  // REQUIRES: socket's executor is a strand (acceptor.async_accept(make_strand(io), ...)).
  Connection(boost::asio::ip::tcp::socket socket, uint64_t id, ModelSource models,
             ConnectionOptions options, ClosedFn on_closed, ConnectionPeer peer = {});

  void Start();
  // Graceful stop: queued decisions, then Error(SHUTTING_DOWN) and Goodbye, then close.
  void Stop();
  // Refuses the connection (too many sessions): a fatal error and Goodbye, then close.
  void Reject(const std::string& why);

  uint64_t id() const { return id_; }
  State state() const { return state_; }                                    // on the strand
  size_t queued() const { return pending_messages_ + inflight_messages_; }  // on the strand

 private:
  // options with on_late logging this connection's late samples (rate-limited by the session).
  SessionOptions WithLateLog(SessionOptions options);
  static bool Allowed(State from, State to);
  void SetState(State to);  // the only writer of state_
  // TLS: the handshake, then `then`; plain TCP: `then` at once.
  void Handshake(std::function<void()> then);
  void OnHandshakeTimer(const boost::system::error_code& ec);
  void DoRead();
  void OnRead(const boost::system::error_code& ec, size_t n);
  void ProcessInput();
  void Enqueue(std::vector<v1::ServerMessage>* messages);  // encodes; DoWrite sends
  void DoWrite();
  void OnWrite(const boost::system::error_code& ec, size_t n);
  void Drain();  // -> kDraining: write what is queued, then close
  // The idle timer's job: the idle deadline and, while a frame is partly received, its frame
  // deadline, whichever comes first (an observer has only the latter; INT64_MAX: none).
  int64_t InputDeadlineUs() const;
  void ArmInputTimer();  // idle_timer_ for InputDeadlineUs(), or cancelled when there is none
  // After frames were decoded (decoded_before: frames_decoded_ before): starts or ends the frame
  // timeout of what is left in the read buffer.
  void TrackPartialFrame(uint64_t decoded_before);
  void OnIdleTimer(const boost::system::error_code& ec);
  void OnStallTimer(const boost::system::error_code& ec);
  using TimerHandler = void (Connection::*)(const boost::system::error_code&);
  void ArmTimer(boost::asio::steady_timer* timer, int64_t deadline_us, TimerHandler handler);
  void MaybeFinish();  // closes once draining and the queue is written
  void CloseNow(const std::string& reason);
  // Logs the errors and the hello, counts errors by code and decisions by server_us.
  void ObserveReplies(const std::vector<v1::ServerMessage>& messages);
  void ReportCounters();  // adds the session's counts since the last report to *counters
  void StartObserving();  // after Observe: subscribes, or fails the session
  // Subscription -> outgoing queue, while it has room (on the hub's wake-up, or a pause's end).
  void PullEvents();

  Transport socket_;  // TCP, or TLS over it
  // A timer per purpose: each is armed in one state and its handler acts only in that state.
  boost::asio::steady_timer handshake_timer_, idle_timer_, stall_timer_;
  const uint64_t id_;
  std::string peer_, via_;
  bool check_proxy_header_;  // until the first bytes show they are not a PROXY header
  ConnectionOptions options_;
  Session session_;
  ClosedFn on_closed_;

  State state_ = State::kHandshake;
  FrameReader in_;
  size_t read_size_;  // bytes asked of the next read: grows while reads fill it, shrinks after
  int64_t started_us_ = 0;
  int64_t last_read_us_ = 0;    // when the last bytes arrived: the frames' received time
  int64_t idle_since_us_ = 0;   // last read, or entering kReading: the idle timeout counts from it
  int64_t stall_since_us_ = 0;  // entering kPaused or kDraining: the queue must move by then
  // When the frame now partly in the read buffer began (its first read, or entering kReading
  // again); 0: no partial frame. It must be whole by partial_since_us_ + frame_timeout_ms.
  int64_t partial_since_us_ = 0;
  int64_t idle_timer_due_us_ = 0;  // the deadline idle_timer_ is armed for
  uint64_t frames_decoded_ = 0;

  // Encoded frames: pending_ fills while inflight_ is being written, then they swap. writing_ is
  // not part of State: a write may be in flight in kReading, kPaused and kDraining alike, and
  // whether it is depends on the peer's reading, not on the lifecycle.
  std::string pending_, inflight_;
  size_t pending_messages_ = 0, inflight_messages_ = 0;
  size_t pending_events_ = 0;  // of pending_messages_, observer events (counters' observer_events)
  bool writing_ = false;
  std::vector<v1::ServerMessage> replies_;  // scratch
  std::string close_reason_;
  uint64_t reported_[6] = {};  // the session counts already added to *counters
  // A robot's session as published to observers (null before the Welcome, or without a hub).
  std::shared_ptr<ObserverHub::PublishedSession> published_;
  // An observer's subscription.
  std::shared_ptr<ObserverHub::Subscription> subscription_;
  std::vector<ObserverEventPtr> events_;  // scratch
};

}  // namespace sed
