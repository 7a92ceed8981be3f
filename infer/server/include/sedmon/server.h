#pragma once
// The daemon's network layer (after the Asio HTTP server example): an acceptor, a connection per
// client (infer/server/include/sedmon/connection.h), the current model, and the signals. Many
// sessions share one io_context run by `threads` threads; each connection's handlers run on its own
// strand.
//   SIGTERM / SIGINT: stop accepting, send every session its queued decisions, Error(SHUTTING_DOWN)
//   and Goodbye, close; Run() returns once all are closed or after kShutdownGraceMs.
// Readiness (infer/server/include/sedmon/readiness.h): once listening, Run() writes
// options.ready_fd's block and notifies systemd; a reload is RELOADING=1 then READY=1; a stop
// STOPPING=1.
//   SIGHUP: reload the model file; new sessions get the new model, running sessions keep theirs
//   (their Welcome stated its window and threshold); a file that fails to load changes nothing.
//   The auth token file (auth_token_file) and the TLS files (tls_files) are read again too, with
//   the same rule: new connections get the new ones, a file that fails changes nothing.
// Admission: at most max_sessions connections in all and max_sessions_per_peer from one IP
// address; the next one gets a fatal RESOURCE_EXHAUSTED and is closed (docs/security.md).
// Counters (Stats) are readable while serving, without the log.
// Thread-safety: Stop, Reload*, model(), sessions() and Stats() may be called from any thread.

#include <array>
#include <atomic>
#include <boost/asio.hpp>
#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "sedmon/connection.h"
#include "sedmon/http_endpoint.h"
#include "sedmon/observer_hub.h"
#include "sedmon/proxy_protocol.h"
#include "sedmon/scorer.h"
#include "sedmon/status.h"
#include "sedmon/tls_context.h"

namespace sed {

using ModelLoader = std::function<StatusOr<std::shared_ptr<const ServedModel>>(const std::string&)>;

struct ServerOptions {
  std::string host = "127.0.0.1";
  uint16_t port = 7450;  // 0: any free port (see Server::port())
  int threads = 1;
  int max_sessions = kDefaultMaxSessions;
  int max_sessions_per_peer = kDefaultMaxSessionsPerPeer;
  // Non-empty: the file connection.session.auth_token was read from (ReadTokenFile); SIGHUP reads
  // it again. The token itself is never logged.
  std::string auth_token_file;
  // Non-empty: connection.tls was made from these (MakeServerTlsContext); SIGHUP makes it again.
  TlsServerFiles tls_files;
  std::string model_path;      // reloaded on SIGHUP
  ModelLoader loader;          // default LoadServedModel(path) (ScorerChoice::kAuto)
  bool handle_signals = true;  // false in in-process tests
  // The HTTP side (infer/server/include/sedmon/http_endpoint.h), off unless http is set: /healthz
  // and /readyz without the token, /metrics (PrometheusText) with it when the daemon has one.
  // http_port 0: any free port.
  bool http = false;
  std::string http_host = "127.0.0.1";
  uint16_t http_port = 7451;
  // Observers (TCP Observe, and the live page's /events) open at once; 0 takes none and
  // publishes nothing (infer/server/include/sedmon/observer_hub.h).
  int max_observers = kDefaultMaxObservers;
  // Ended sessions the hub keeps for observers' catch-ups (the live page's, an observer's with
  // Observe.ended_sessions); 0: none. Kept only with max_observers > 0.
  int keep_ended_sessions = kDefaultKeepEndedSessions;
  // The observers' and live pages' batching window (sed_daemon --observer-batch-ms): the hub's
  // one clock ticks this often while an observer batches (sedmon/observer_hub.h). 0: at the
  // loop's next turn.
  int observer_batch_ms = kObserverBatchMs;
  // >= 0: the readiness block is written there once listening
  // (infer/server/include/sedmon/readiness.h); systemd is notified too whenever NOTIFY_SOCKET is
  // set (Type=notify), whatever this is.
  int ready_fd = -1;
  // Balancers whose connections may start with a PROXY v2 header
  // (infer/server/include/sedmon/proxy_protocol.h): the address it names is the connection's for
  // admission, logs and observers. Empty: none; a header from an address not listed is refused.
  std::vector<AddressRange> proxy_protocol_from;
  // Its counters are replaced by the server's own (Stats()).
  ConnectionOptions connection;
};

// What the daemon has done since it started (the totals of the connection_close log lines, and
// more). Sessions are connections, rejected ones included. Each field is exact; fields read
// together are not one instant's snapshot (infer/server/include/sedmon/connection.h
// ConnectionCounters).
struct ServerStats {
  uint64_t sessions_open = 0, sessions_total = 0, sessions_rejected = 0;
  uint64_t frames = 0, samples_received = 0, samples_rejected = 0, decisions = 0, errors = 0;
  // Of samples_rejected, those that came after their block had closed (Goodbye.samples_late).
  uint64_t samples_late = 0;
  uint64_t bytes_in = 0, bytes_out = 0;
  uint64_t unsent = 0;  // messages still queued when their connection closed
  uint64_t backpressure = 0, idle_timeouts = 0, slow_readers = 0, tls_handshake_failures = 0;
  uint64_t frame_timeouts = 0;  // closed with a frame begun and not whole (--frame-timeout-s)
  uint64_t accept_failures = 0;
  uint64_t proxy_headers = 0, proxy_header_failures = 0;  // taken; malformed, late or cut short
  bool shutdown_grace_expired = false;                    // Stop() gave up on the last connections
  // ConnectionCounters::errors_by_code, server_us_buckets (not cumulative), server_us_sum.
  std::array<uint64_t, ConnectionCounters::kErrorCodes> errors_by_code{};
  std::array<uint64_t, ConnectionCounters::kServerUsBuckets.size() + 1> server_us_buckets{};
  uint64_t server_us_sum = 0;
  // StreamNotice ABSENT sent to sessions, by StreamIndex (ConnectionCounters::streams_absent).
  std::array<uint64_t, kNumStreams> streams_absent{};
  uint64_t observers = 0, observers_dropped = 0;  // open now; dropped for falling behind
  // Observer connections' writes and the events they carried (ConnectionCounters).
  uint64_t observer_writes = 0, observer_events = 0;
};

class Server {
 public:
  // Binds and listens. On success *server is set; the model is served as is.
  static Status Create(ServerOptions options, std::shared_ptr<const ServedModel> model,
                       std::unique_ptr<Server>* server);
  ~Server();

  uint16_t port() const { return port_; }
  uint16_t http_port() const { return http_ ? http_->port() : 0; }  // 0 without --http
  // Serves until Stop() or a stopping signal; returns when every connection is closed.
  void Run();
  // Graceful stop (see above). Returns at once; Run() returns when done.
  void Stop();
  // Loads options.model_path again; keeps the current model and returns the error on failure.
  Status Reload();
  // Reads auth_token_file again; new sessions need the new token, running ones are not affected.
  // Keeps the current token and returns the error on failure (or without a token file).
  Status ReloadAuthToken();
  // Makes the TLS context from tls_files again (certificate rotation); new connections use it.
  Status ReloadTls();

  std::shared_ptr<const ServedModel> model() const;
  size_t sessions() const;
  ServerStats Stats() const;
  // /metrics: Stats(), the model, the reloads, the uptime (infer/server/metrics_text.h).
  std::string MetricsText() const;

 private:
  Server(ServerOptions options, std::shared_ptr<const ServedModel> model);
  void DoAccept();
  void OnAccept(const boost::system::error_code& ec, boost::asio::ip::tcp::socket socket);
  // Admission (limits by `address`, the robot's IP) and the connection's start.
  void Admit(boost::asio::ip::tcp::socket socket, const std::string& address, ConnectionPeer peer);
  void DoWaitSignal();
  void OnClosed(uint64_t id);
  void StopOnIoThread();

  ServerOptions options_;
  boost::asio::io_context io_;
  boost::asio::strand<boost::asio::io_context::executor_type>
      strand_;  // stop, signals, grace timer
  boost::asio::ip::tcp::acceptor acceptor_;
  boost::asio::signal_set signals_;
  boost::asio::steady_timer grace_timer_;
  boost::asio::steady_timer accept_retry_timer_;  // after a failed accept (kAcceptRetryMs)
  uint16_t port_ = 0;

  mutable std::mutex mu_;  // guards model_, connections_, per_peer_, stopping_, the token
  std::shared_ptr<const ServedModel> model_;
  struct Entry {
    std::weak_ptr<Connection> connection;
    std::string peer;  // IP address, the key of per_peer_
  };
  std::map<uint64_t, Entry> connections_;
  std::map<std::string, int> per_peer_;  // open connections per peer address
  bool stopping_ = false;
  uint64_t next_id_ = 1;
  uint64_t rejected_ = 0;
  // Every connection's counters (options_.connection.counters); the rest are the strand's.
  std::shared_ptr<ConnectionCounters> counters_ = std::make_shared<ConnectionCounters>();
  std::atomic<uint64_t> accept_failures_{0};
  std::atomic<uint64_t> proxy_headers_{0}, proxy_header_failures_{0};
  std::atomic<uint64_t> reloads_ok_{0}, reloads_failed_{0};
  std::chrono::steady_clock::time_point started_ = std::chrono::steady_clock::now();
  std::shared_ptr<HttpEndpoint> http_;
  std::shared_ptr<ObserverHub> observers_;  // null with max_observers 0
  class ObserverTicker;
  std::shared_ptr<ObserverTicker> observer_ticker_;  // the hub's clock (observer_batch_ms)
  std::atomic<bool> grace_expired_{false};
};

}  // namespace sed
