#pragma once
// The daemon's HTTP side (sed_daemon --http HOST:PORT; after Beast's small asynchronous HTTP server
// examples): GET requests on a few fixed paths, answered from functions the owner gives, on the
// owner's io_context. One request per connection (`Connection: close`): after Stop(), a connection
// in flight ends within kHttpRequestTimeoutMs. A request must arrive whole in that time, its head
// under kHttpMaxHeaderBytes, else the connection is closed. Other methods get 405, other paths 404,
// a route that needs the token and a request without it 401. The token comes as
// `Authorization: Bearer <token>` or, for a browser's EventSource that cannot set headers, as the
// query parameter `token=` (percent-encoded).
// A streaming route (Server-Sent Events, HttpRoute::events) answers `text/event-stream` and then
// sends what its source gives until the source ends or the client goes; a comment line every
// kHttpKeepAliveMs finds a client that went silently; what the source gives while a write is in
// flight goes out in the next one. The source batches by when it wakes the stream (the live page's
// is an observer subscription: sedmon/observer_hub.h). Its source ends it when the owner stops.
// Ownership: the endpoint is shared by its pending operations; the owner keeps one reference and
// calls Stop() before its io_context stops. Thread-safety: Stop() and port() from any thread; the
// handlers run on the io_context's threads, possibly at once, and must be thread-safe.

#include <boost/asio.hpp>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "sedmon/status.h"

namespace sed {

constexpr int kHttpRequestTimeoutMs = 5000;
constexpr size_t kHttpMaxHeaderBytes = 8192;

struct HttpResponse {
  unsigned status = 200;
  std::string content_type = "text/plain; charset=utf-8";
  std::string body;
};

constexpr int kHttpKeepAliveMs = 15000;

// What a streaming route sends. Take runs on the connection's strand once the stream starts and
// after each wake-up; what it has is taken only then, so a source must wake the stream whenever
// it has something not yet taken.
class HttpEventSource {
 public:
  virtual ~HttpEventSource() = default;
  // Appends what is ready to *out; false: the stream is over once *out is sent.
  virtual bool Take(std::string* out) = 0;
};
// Makes a stream's source; `wake` may be called from any thread when Take has something. An
// error answers 503 with its message.
using HttpEventSourceFactory =
    std::function<StatusOr<std::unique_ptr<HttpEventSource>>(std::function<void()> wake)>;

struct HttpRoute {
  std::string path;  // exact match of the request target without its query string
  bool needs_token = true;
  std::function<HttpResponse()> handler;  // a plain answer; or:
  HttpEventSourceFactory events;          // set: a Server-Sent Events stream
};

class HttpEndpoint : public std::enable_shared_from_this<HttpEndpoint> {
 public:
  // Whether a bearer token (empty when the request had none) may read the routes that need one.
  using Authorizer = std::function<bool(const std::string& bearer)>;

  // Binds and listens on host:port (port 0: any free port) and starts accepting.
  static StatusOr<std::shared_ptr<HttpEndpoint>> Start(boost::asio::io_context& io,
                                                       const std::string& host, uint16_t port,
                                                       std::vector<HttpRoute> routes,
                                                       Authorizer authorized);
  uint16_t port() const { return port_; }
  // Stops accepting (the connections in flight finish or time out).
  void Stop();

 private:
  class Connection;
  HttpEndpoint(boost::asio::io_context& io, std::vector<HttpRoute> routes, Authorizer authorized);
  void DoAccept();
  // The route for a request, or null with *refusal set (401, 404, 405).
  const HttpRoute* Route(const std::string& method, const std::string& target,
                         const std::string& authorization, HttpResponse* refusal) const;

  boost::asio::io_context& io_;
  boost::asio::ip::tcp::acceptor acceptor_;
  std::vector<HttpRoute> routes_;
  Authorizer authorized_;
  uint16_t port_ = 0;
};

}  // namespace sed
