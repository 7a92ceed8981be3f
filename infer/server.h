#pragma once
// The daemon's network layer (after the Asio HTTP server example): an acceptor, a connection per
// client (infer/connection.h), the current model, and the signals. Many sessions share one
// io_context run by `threads` threads; each connection's handlers run on its own strand.
//   SIGTERM / SIGINT: stop accepting, send every session its queued decisions, Error(SHUTTING_DOWN)
//   and Goodbye, close; Run() returns once all are closed or after kShutdownGraceMs.
//   SIGHUP: reload the model file; new sessions get the new model, running sessions keep theirs
//   (their Welcome stated its window and threshold); a file that fails to load changes nothing.
// Thread-safety: Stop, Reload, model() and sessions() may be called from any thread.

#include <atomic>
#include <boost/asio.hpp>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "infer/connection.h"
#include "infer/scorer.h"
#include "infer/status.h"

namespace sed {

using ModelLoader = std::function<StatusOr<std::shared_ptr<const ServedModel>>(const std::string&)>;

struct ServerOptions {
  std::string host = "127.0.0.1";
  uint16_t port = 7450;  // 0: any free port (see Server::port())
  int threads = 1;
  int max_sessions = kDefaultMaxSessions;
  std::string model_path;      // reloaded on SIGHUP
  ModelLoader loader;          // default LoadServedModel(path) (ScorerChoice::kAuto)
  bool handle_signals = true;  // false in in-process tests
  ConnectionOptions connection;
};

class Server {
 public:
  // Binds and listens. On success *server is set; the model is served as is.
  static Status Create(ServerOptions options, std::shared_ptr<const ServedModel> model,
                       std::unique_ptr<Server>* server);
  ~Server();

  uint16_t port() const { return port_; }
  // Serves until Stop() or a stopping signal; returns when every connection is closed.
  void Run();
  // Graceful stop (see above). Returns at once; Run() returns when done.
  void Stop();
  // Loads options.model_path again; keeps the current model and returns the error on failure.
  Status Reload();

  std::shared_ptr<const ServedModel> model() const;
  size_t sessions() const;

 private:
  Server(ServerOptions options, std::shared_ptr<const ServedModel> model);
  void DoAccept();
  void OnAccept(const boost::system::error_code& ec, boost::asio::ip::tcp::socket socket);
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

  mutable std::mutex mu_;  // guards model_, connections_, stopping_
  std::shared_ptr<const ServedModel> model_;
  std::map<uint64_t, std::weak_ptr<Connection>> connections_;
  bool stopping_ = false;
  uint64_t next_id_ = 1;
};

}  // namespace sed
