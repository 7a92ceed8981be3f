#include "sedmon/server.h"

#include "live_page.h"
#include "metrics_text.h"
#include "sedmon/log.h"
#include "sedmon/model_loader.h"
#include "sedmon/readiness.h"
#include "sedmon/token_file.h"

namespace sed {

namespace asio = boost::asio;
using asio::ip::tcp;

// The observers' batching clock (ObserverHub::SetTicker): one timer, on its own strand, armed by
// the hub while an observer batches, that ticks the hub once a window later.
class Server::ObserverTicker : public std::enable_shared_from_this<ObserverTicker> {
 public:
  ObserverTicker(asio::io_context& io, std::weak_ptr<ObserverHub> hub, int window_ms)
      : strand_(asio::make_strand(io)),
        timer_(strand_),
        hub_(std::move(hub)),
        window_(std::max(0, window_ms)) {}
  // From any thread (the hub calls it under its lock): only posts.
  void Arm() {
    asio::post(strand_, [self = shared_from_this()] {
      self->timer_.expires_after(self->window_);
      self->timer_.async_wait([self](const boost::system::error_code& ec) {
        if (ec) return;
        if (auto hub = self->hub_.lock()) hub->Tick();
      });
    });
  }

 private:
  asio::strand<asio::io_context::executor_type> strand_;
  asio::steady_timer timer_;
  std::weak_ptr<ObserverHub> hub_;
  const std::chrono::milliseconds window_;
};

Server::Server(ServerOptions options, std::shared_ptr<const ServedModel> model)
    : options_(std::move(options)),
      io_(options_.threads),
      strand_(asio::make_strand(io_)),
      acceptor_(strand_),  // accept handlers and Stop run serialised
      signals_(strand_),
      grace_timer_(strand_),
      accept_retry_timer_(strand_),
      model_(std::move(model)) {
  if (!options_.loader) {
    options_.loader = [](const std::string& path) { return LoadServedModel(path); };
  }
  options_.connection.counters = counters_;
  if (options_.max_observers > 0) {
    observers_ =
        std::make_shared<ObserverHub>(options_.max_observers, options_.keep_ended_sessions);
    options_.connection.observers = observers_;
    observer_ticker_ =
        std::make_shared<ObserverTicker>(io_, observers_, options_.observer_batch_ms);
    std::weak_ptr<ObserverTicker> ticker = observer_ticker_;
    observers_->SetTicker([ticker] {
      if (auto t = ticker.lock()) t->Arm();
    });
  }
}

Server::~Server() = default;

Status Server::Create(ServerOptions options, std::shared_ptr<const ServedModel> model,
                      std::unique_ptr<Server>* server) {
  if (!model) return Status::InvalidArgument("no model to serve");
  std::unique_ptr<Server> s(new Server(std::move(options), std::move(model)));
  boost::system::error_code ec;
  const asio::ip::address address = asio::ip::make_address(s->options_.host, ec);
  if (ec) {
    return Status::InvalidArgument("--listen: '" + s->options_.host +
                                   "' is not an IP address: " + ec.message());
  }
  if (s->options_.max_sessions_per_peer < 1) {
    return Status::InvalidArgument("--max-sessions-per-peer must be at least 1");
  }
  const tcp::endpoint endpoint(address, s->options_.port);
  const std::string where = s->options_.host + ":" + std::to_string(s->options_.port);
  s->acceptor_.open(endpoint.protocol(), ec);
  if (!ec) s->acceptor_.set_option(tcp::acceptor::reuse_address(true), ec);
  if (!ec) s->acceptor_.bind(endpoint, ec);
  if (!ec) s->acceptor_.listen(asio::socket_base::max_listen_connections, ec);
  if (ec) return Status::IoError("cannot listen on " + where + ": " + ec.message());
  s->port_ = s->acceptor_.local_endpoint().port();
  if (s->options_.http) {
    Server* self = s.get();  // the routes run on io_, which Run() drains before the server dies
    auto text = [](unsigned status, std::string body) {
      return HttpResponse{status, "text/plain; charset=utf-8", std::move(body)};
    };
    std::vector<HttpRoute> routes = {
        {"/healthz", false, [text] { return text(200, "ok\n"); }, {}},
        {"/readyz",
         false,
         [self, text] {
           std::lock_guard<std::mutex> lock(self->mu_);
           if (self->stopping_) return text(503, "stopping\n");
           return self->model_ ? text(200, "ready\n") : text(503, "no model\n");
         },
         {}},
        {"/metrics",
         true,
         [self] {
           return HttpResponse{200, "text/plain; version=0.0.4; charset=utf-8",
                               self->MetricsText()};
         },
         {}},
        // The page is the same for everyone and shows nothing by itself; its stream needs the
        // token (the page takes it from its URL's #token=, which the browser never sends).
        {"/",
         false,
         [] {
           return HttpResponse{200, "text/html; charset=utf-8", LivePageHtml()};
         },
         {}},
    };
    if (s->observers_) {
      HttpRoute events{"/events", true, nullptr, ObserverEventStream(s->observers_)};
      routes.push_back(std::move(events));
    }
    auto authorized = [self](const std::string& bearer) {
      std::lock_guard<std::mutex> lock(self->mu_);
      const std::string& token = self->options_.connection.session.auth_token;
      return token.empty() || SameToken(bearer, token);
    };
    auto http = HttpEndpoint::Start(s->io_, s->options_.http_host, s->options_.http_port,
                                    std::move(routes), std::move(authorized));
    if (!http.ok()) return http.status();
    s->http_ = std::move(*http);
  }
  if (s->options_.handle_signals) {
    s->signals_.add(SIGINT);
    s->signals_.add(SIGTERM);
    s->signals_.add(SIGHUP);
  }
  *server = std::move(s);
  return Status::Ok();
}

void Server::Run() {
  {
    const auto m = model();
    LogEvent(LogLevel::kInfo, "listening",
             {{"address", options_.host + ":" + std::to_string(port_)},
              {"model", m->info.Id()},
              {"scorer", m->scorer_name},
              {"threads", std::to_string(options_.threads)},
              {"max_sessions", std::to_string(options_.max_sessions)},
              {"max_sessions_per_peer", std::to_string(options_.max_sessions_per_peer)},
              {"proxy_protocol_from", options_.proxy_protocol_from.empty()
                                          ? "-"
                                          : FormatAddressRanges(options_.proxy_protocol_from)},
              {"idle_timeout_ms", std::to_string(options_.connection.session.idle_timeout_ms)},
              {"frame_timeout_ms", std::to_string(options_.connection.frame_timeout_ms)},
              {"lateness_s", std::to_string(options_.connection.session.lateness_seconds)},
              {"stream_grace_s", std::to_string(options_.connection.session.stream_grace_seconds)},
              {"auth", options_.connection.session.auth_token.empty() ? "none" : "token"},
              {"tls", !options_.connection.tls               ? "off"
                      : options_.tls_files.client_ca.empty() ? "on"
                                                             : "mutual"},
              {"http", http_ ? options_.http_host + ":" + std::to_string(http_->port()) : "off"}});
    boost::system::error_code ec;
    const asio::ip::address address = acceptor_.local_endpoint(ec).address();
    const bool token = !options_.connection.session.auth_token.empty();
    const bool client_certs = options_.connection.tls && !options_.tls_files.client_ca.empty();
    if (!ec && !address.is_loopback() && (!(token || client_certs) || !options_.connection.tls)) {
      LogEvent(LogLevel::kWarn, "insecure_listen",
               {{"address", options_.host + ":" + std::to_string(port_)},
                {"why", !(token || client_certs)
                            ? "listening beyond loopback with no --auth-token-file and no "
                              "--tls-client-ca: any host that can reach this port can open "
                              "sessions (docs/security.md)"
                            : "listening beyond loopback without TLS: the token and the samples "
                              "cross the network in clear (docs/security.md)"}});
    }
  }
  DoAccept();
  if (options_.handle_signals) DoWaitSignal();
  const std::string status =
      "serving " + model()->info.Id() + " on " + options_.host + ":" + std::to_string(port_);
  if (Status s = NotifyReady(options_.ready_fd, port_, http_port(), status); !s.ok()) {
    LogEvent(LogLevel::kError, "ready_fd_failed", {{"error", s.message()}});
  }
  options_.ready_fd = -1;  // written once, and closed
  std::vector<std::thread> pool;
  for (int i = 1; i < options_.threads; ++i) pool.emplace_back([this] { io_.run(); });
  io_.run();
  for (std::thread& t : pool) t.join();
  LogEvent(LogLevel::kInfo, "stopped", {{"open_sessions", std::to_string(sessions())}});
}

void Server::DoAccept() {
  acceptor_.async_accept(asio::make_strand(io_),
                         [this](const boost::system::error_code& ec, tcp::socket socket) {
                           OnAccept(ec, std::move(socket));
                         });
}

void Server::OnAccept(const boost::system::error_code& ec, tcp::socket socket) {
  if (ec == asio::error::operation_aborted || !acceptor_.is_open()) return;
  if (ec) {
    // EMFILE and the like: log, and accept again after a pause (the connection waits in the
    // backlog; an immediate retry would fail at once, in a loop).
    ++accept_failures_;
    LogEvent(LogLevel::kError, "accept_failed",
             {{"error", ec.message()}, {"retry_ms", std::to_string(kAcceptRetryMs)}});
    accept_retry_timer_.expires_after(std::chrono::milliseconds(kAcceptRetryMs));
    accept_retry_timer_.async_wait([this](const boost::system::error_code& e) {
      if (!e && acceptor_.is_open()) DoAccept();
    });
    return;
  }
  boost::system::error_code peer_ec;
  const tcp::endpoint remote = socket.remote_endpoint(peer_ec);
  const std::string remote_text =
      peer_ec ? "?" : remote.address().to_string() + ":" + std::to_string(remote.port());
  if (!peer_ec && InRanges(options_.proxy_protocol_from, remote.address())) {
    // A balancer: the robot's address comes in the PROXY header, before admission can count it.
    ReadProxyPreamble(
        std::move(socket), kProxyHeaderTimeoutMs,
        [this, remote, remote_text](Status s, tcp::socket sock, std::optional<ProxyHeader> header) {
          if (!s.ok()) {
            ++proxy_header_failures_;
            LogEvent(LogLevel::kWarn, "proxy_header_rejected",
                     {{"via", remote_text}, {"error", s.message()}});
            return;  // the socket closes here
          }
          ConnectionPeer peer;
          peer.refuse_proxy_header = false;  // its first bytes were the header, or not one
          std::string address = remote.address().to_string();
          if (header && header->has_source) {
            ++proxy_headers_;
            address = header->source.to_string();
            peer.address = address + ":" + std::to_string(header->source_port);
            peer.via = remote_text;
          }
          Admit(std::move(sock), address, std::move(peer));
        });
    DoAccept();
    return;
  }
  Admit(std::move(socket), peer_ec ? "?" : remote.address().to_string(), ConnectionPeer{});
  DoAccept();
}

void Server::Admit(tcp::socket socket, const std::string& peer, ConnectionPeer connection_peer) {
  std::shared_ptr<Connection> conn;
  std::string reject;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (stopping_) return;
    const uint64_t id = next_id_++;
    int& from_peer = per_peer_[peer];
    if (static_cast<int>(connections_.size()) >= options_.max_sessions) {
      reject = "the daemon serves at most " + std::to_string(options_.max_sessions) +
               " sessions (--max-sessions); try again later";
    } else if (from_peer >= options_.max_sessions_per_peer) {
      reject = "the daemon serves at most " + std::to_string(options_.max_sessions_per_peer) +
               " sessions from one address (--max-sessions-per-peer); " + peer + " has " +
               std::to_string(from_peer) + "; try again later";
    }
    if (!reject.empty()) ++rejected_;
    ++from_peer;  // a rejected connection holds its place until it is closed
    conn = std::make_shared<Connection>(
        std::move(socket), id, [this] { return model(); }, options_.connection,
        [this](uint64_t closed) { OnClosed(closed); }, std::move(connection_peer));
    connections_[id] = Entry{conn, peer};
  }
  if (!reject.empty()) {
    conn->Reject(reject);
  } else {
    conn->Start();
  }
}

void Server::DoWaitSignal() {
  signals_.async_wait([this](const boost::system::error_code& ec, int signo) {
    if (ec) return;
    if (signo == SIGHUP) {
      LogEvent(LogLevel::kInfo, "signal", {{"signal", "SIGHUP"}, {"action", "reload"}});
      NotifyReloading();
      Status s = Reload();
      (void)s;  // logged by Reload
      if (!options_.auth_token_file.empty()) {
        s = ReloadAuthToken();
        (void)s;  // logged by ReloadAuthToken
      }
      if (options_.tls_files.enabled()) {
        s = ReloadTls();
        (void)s;  // logged by ReloadTls
      }
      NotifyReloaded("serving " + model()->info.Id());
      DoWaitSignal();
      return;
    }
    LogEvent(LogLevel::kInfo, "signal",
             {{"signal", signo == SIGTERM ? "SIGTERM" : "SIGINT"}, {"action", "shutdown"}});
    StopOnIoThread();
  });
}

void Server::Stop() {
  asio::post(strand_, [this] { StopOnIoThread(); });
}

void Server::StopOnIoThread() {
  std::vector<std::shared_ptr<Connection>> open;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (stopping_) return;
    stopping_ = true;
    for (auto& [id, entry] : connections_) {
      if (auto c = entry.connection.lock()) open.push_back(std::move(c));
    }
  }
  LogEvent(LogLevel::kInfo, "shutdown_begin", {{"open_sessions", std::to_string(open.size())}});
  NotifyStopping();
  boost::system::error_code ignored;
  acceptor_.close(ignored);
  if (http_) http_->Stop();
  accept_retry_timer_.cancel();
  signals_.cancel(ignored);
  for (auto& c : open) c->Stop();
  // The live pages' streams end; observer connections are stopped above like any other.
  if (observers_) observers_->Close();
  if (open.empty()) return;
  grace_timer_.expires_after(std::chrono::milliseconds(kShutdownGraceMs));
  grace_timer_.async_wait([this](const boost::system::error_code& ec) {
    if (ec) return;
    LogEvent(LogLevel::kWarn, "shutdown_grace_expired",
             {{"open_sessions", std::to_string(sessions())}});
    grace_expired_ = true;
    io_.stop();
  });
}

void Server::OnClosed(uint64_t id) {
  std::lock_guard<std::mutex> lock(mu_);
  const auto it = connections_.find(id);
  if (it != connections_.end()) {
    const auto peer = per_peer_.find(it->second.peer);
    if (peer != per_peer_.end() && --peer->second <= 0) per_peer_.erase(peer);
    connections_.erase(it);
  }
  if (stopping_ && connections_.empty()) {
    asio::post(strand_, [this] { grace_timer_.cancel(); });
  }
}

Status Server::Reload() {
  if (options_.model_path.empty()) {
    return Status::FailedPrecondition(
        "no model file to reload (the daemon was given a model object)");
  }
  StatusOr<std::shared_ptr<const ServedModel>> loaded = options_.loader(options_.model_path);
  if (!loaded.ok()) {
    ++reloads_failed_;
    LogEvent(LogLevel::kError, "reload_failed",
             {{"path", options_.model_path},
              {"error", loaded.status().ToString()},
              {"serving", model()->info.Id()}});
    return loaded.status();
  }
  {
    std::lock_guard<std::mutex> lock(mu_);
    model_ = *loaded;
  }
  ++reloads_ok_;
  LogEvent(LogLevel::kInfo, "reload_ok",
           {{"path", options_.model_path},
            {"model", (*loaded)->info.Id()},
            {"scorer", (*loaded)->scorer_name}});
  return Status::Ok();
}

Status Server::ReloadAuthToken() {
  if (options_.auth_token_file.empty()) {
    return Status::FailedPrecondition("no --auth-token-file to reload");
  }
  std::string token, error;
  if (!ReadTokenFile(options_.auth_token_file, &token, &error)) {
    LogEvent(
        LogLevel::kError, "reload_failed",
        {{"path", options_.auth_token_file}, {"error", error}, {"serving", "the previous token"}});
    return Status::InvalidArgument(error);
  }
  {
    std::lock_guard<std::mutex> lock(mu_);
    options_.connection.session.auth_token = std::move(token);
  }
  LogEvent(LogLevel::kInfo, "reload_ok",
           {{"path", options_.auth_token_file}, {"what", "auth token"}});
  return Status::Ok();
}

Status Server::ReloadTls() {
  if (!options_.tls_files.enabled()) return Status::FailedPrecondition("no TLS files to reload");
  std::string warning;
  StatusOr<std::shared_ptr<asio::ssl::context>> context =
      MakeServerTlsContext(options_.tls_files, &warning);
  if (!context.ok()) {
    LogEvent(LogLevel::kError, "reload_failed",
             {{"path", options_.tls_files.cert},
              {"error", context.status().message()},
              {"serving", "the previous certificate"}});
    return context.status();
  }
  if (!warning.empty()) LogEvent(LogLevel::kWarn, "tls_key_readable", {{"why", warning}});
  {
    std::lock_guard<std::mutex> lock(mu_);
    options_.connection.tls = std::move(context).value();
  }
  LogEvent(LogLevel::kInfo, "reload_ok", {{"path", options_.tls_files.cert}, {"what", "tls"}});
  return Status::Ok();
}

std::shared_ptr<const ServedModel> Server::model() const {
  std::lock_guard<std::mutex> lock(mu_);
  return model_;
}

size_t Server::sessions() const {
  std::lock_guard<std::mutex> lock(mu_);
  return connections_.size();
}

std::string Server::MetricsText() const {
  MetricsInput in;
  in.stats = Stats();
  const std::shared_ptr<const ServedModel> m = model();
  in.model_id = m->info.Id();
  in.model_kind = m->info.kind;
  in.scorer = m->scorer_name;
  in.tau = m->info.spec.tau;
  in.eta = m->info.spec.eta;
  in.threshold = m->info.threshold;
  in.reloads_ok = reloads_ok_;
  in.reloads_failed = reloads_failed_;
  in.uptime_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started_).count();
  return PrometheusText(in);
}

ServerStats Server::Stats() const {
  ServerStats s;
  {
    std::lock_guard<std::mutex> lock(mu_);
    s.sessions_open = connections_.size();
    s.sessions_total = next_id_ - 1;
    s.sessions_rejected = rejected_;
  }
  const ConnectionCounters& c = *counters_;
  s.frames = c.frames;
  s.samples_received = c.samples_received;
  s.samples_rejected = c.samples_rejected;
  s.samples_late = c.samples_late;
  s.decisions = c.decisions;
  s.errors = c.errors;
  s.bytes_in = c.bytes_in;
  s.bytes_out = c.bytes_out;
  s.unsent = c.unsent;
  s.backpressure = c.backpressure;
  s.idle_timeouts = c.idle_timeouts;
  s.frame_timeouts = c.frame_timeouts;
  s.slow_readers = c.slow_readers;
  s.tls_handshake_failures = c.tls_handshake_failures;
  s.observer_writes = c.observer_writes;
  s.observer_events = c.observer_events;
  s.accept_failures = accept_failures_;
  s.proxy_headers = proxy_headers_;
  s.proxy_header_failures = proxy_header_failures_;
  s.shutdown_grace_expired = grace_expired_;
  for (size_t k = 0; k < s.errors_by_code.size(); ++k) s.errors_by_code[k] = c.errors_by_code[k];
  for (size_t k = 0; k < s.server_us_buckets.size(); ++k)
    s.server_us_buckets[k] = c.server_us_buckets[k];
  s.server_us_sum = c.server_us_sum;
  for (size_t k = 0; k < s.streams_absent.size(); ++k) s.streams_absent[k] = c.streams_absent[k];
  if (observers_) {
    s.observers = observers_->observers();
    s.observers_dropped = observers_->dropped();
  }
  return s;
}

}  // namespace sed
