#include "sedmon/http_endpoint.h"

#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <chrono>
#include <cstdlib>

namespace sed {
namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = boost::beast::http;
using tcp = asio::ip::tcp;

namespace {

// The value of query parameter `name` in target, percent-decoded; empty when absent.
std::string QueryParameter(const std::string& target, const std::string& name) {
  const size_t q = target.find('?');
  if (q == std::string::npos) return "";
  size_t at = q + 1;
  while (at < target.size()) {
    size_t end = target.find('&', at);
    if (end == std::string::npos) end = target.size();
    const std::string pair = target.substr(at, end - at);
    if (pair.rfind(name + "=", 0) == 0) {
      std::string out;
      const std::string raw = pair.substr(name.size() + 1);
      for (size_t i = 0; i < raw.size(); ++i) {
        if (raw[i] == '%' && i + 2 < raw.size()) {
          const std::string hex = raw.substr(i + 1, 2);
          char* stop = nullptr;
          const long v = std::strtol(hex.c_str(), &stop, 16);
          if (stop == hex.c_str() + 2) {
            out.push_back(static_cast<char>(v));
            i += 2;
            continue;
          }
        }
        out.push_back(raw[i] == '+' ? ' ' : raw[i]);
      }
      return out;
    }
    at = end + 1;
  }
  return "";
}

}  // namespace

// One request, then one answer or one event stream, then close: a connection's whole life.
class HttpEndpoint::Connection : public std::enable_shared_from_this<Connection> {
 public:
  Connection(std::shared_ptr<const HttpEndpoint> endpoint, tcp::socket socket)
      : endpoint_(std::move(endpoint)),
        stream_(std::move(socket)),
        keep_alive_(stream_.get_executor()) {
    parser_.header_limit(static_cast<std::uint32_t>(kHttpMaxHeaderBytes));
    parser_.body_limit(0);  // GET only: a body is refused
  }

  void Start() {
    stream_.expires_after(std::chrono::milliseconds(kHttpRequestTimeoutMs));
    http::async_read(
        stream_, buffer_, parser_,
        [self = shared_from_this()](beast::error_code ec, size_t) { self->OnRead(ec); });
  }

 private:
  void OnRead(beast::error_code ec) {
    if (ec) {  // timeout, a head too large, a body, a reset: nothing worth answering
      Close();
      return;
    }
    const auto& request = parser_.get();
    std::string authorization(request[http::field::authorization]);
    const std::string target(request.target());
    if (authorization.empty()) {
      const std::string token = QueryParameter(target, "token");
      if (!token.empty()) authorization = "Bearer " + token;
    }
    HttpResponse answer;
    const HttpRoute* route =
        endpoint_->Route(std::string(request.method_string()), target, authorization, &answer);
    if (route != nullptr && route->events) {
      std::weak_ptr<Connection> weak = weak_from_this();
      auto executor = stream_.get_executor();
      auto wake = [weak, executor] {
        asio::post(executor, [weak] {
          if (auto self = weak.lock()) self->Pump();
        });
      };
      StatusOr<std::unique_ptr<HttpEventSource>> source = route->events(std::move(wake));
      if (source.ok()) {
        source_ = std::move(source).value();
        StartStream(request.version());
        return;
      }
      answer = {503, "text/plain; charset=utf-8", source.status().message() + "\n"};
    } else if (route != nullptr) {
      answer = route->handler();
    }
    response_.version(request.version());
    response_.result(answer.status);
    response_.set(http::field::server, "sed_daemon");
    response_.set(http::field::content_type, answer.content_type);
    response_.set(http::field::cache_control, "no-store");
    if (answer.status == 401) response_.set(http::field::www_authenticate, "Bearer");
    if (answer.status == 405) response_.set(http::field::allow, "GET");
    response_.keep_alive(false);
    response_.body() = answer.body;
    response_.prepare_payload();
    http::async_write(stream_, response_,
                      [self = shared_from_this()](beast::error_code, size_t) { self->Close(); });
  }

  // The head, then events as the source has them (Pump), a keep-alive comment when quiet, and a
  // read that only learns that the client went.
  void StartStream(unsigned version) {
    stream_.expires_never();
    out_ = std::string(version == 10 ? "HTTP/1.0" : "HTTP/1.1") +
           " 200 OK\r\nServer: sed_daemon\r\nContent-Type: text/event-stream\r\n"
           "Cache-Control: no-store\r\nConnection: close\r\nX-Accel-Buffering: no\r\n\r\n"
           "retry: 2000\n\n";
    WatchClient();
    ArmKeepAlive();
    Pump();
  }

  void WatchClient() {
    stream_.socket().async_read_some(asio::buffer(discard_), [self = shared_from_this()](
                                                                 beast::error_code ec, size_t) {
      if (ec) {
        self->Close();
        return;
      }
      self->WatchClient();  // a client does not talk on an event stream; whatever it is, ignored
    });
  }

  void ArmKeepAlive() {
    keep_alive_.expires_after(std::chrono::milliseconds(kHttpKeepAliveMs));
    keep_alive_.async_wait([self = shared_from_this()](beast::error_code ec) {
      if (ec || self->closed_) return;
      if (self->out_.empty() && !self->writing_) self->out_ = ": keep-alive\n\n";
      self->Write();
      self->ArmKeepAlive();
    });
  }

  void Pump() {
    if (closed_ || !source_) return;
    if (source_open_) source_open_ = source_->Take(&out_);
    Write();
  }

  void Write() {
    if (closed_ || writing_) return;
    if (out_.empty()) {
      if (!source_open_) Close();
      return;
    }
    writing_ = true;
    inflight_.swap(out_);
    out_.clear();
    asio::async_write(stream_.socket(), asio::buffer(inflight_),
                      [self = shared_from_this()](beast::error_code ec, size_t) {
                        self->writing_ = false;
                        self->inflight_.clear();
                        if (ec) {
                          self->Close();
                          return;
                        }
                        self->Write();  // what the source gave meanwhile; else its next wake-up
                      });
  }

  void Close() {
    if (closed_) return;
    closed_ = true;
    keep_alive_.cancel();
    source_.reset();  // an observer subscription ends here
    beast::error_code ignored;
    stream_.socket().shutdown(tcp::socket::shutdown_send, ignored);
    stream_.close();
  }

  std::shared_ptr<const HttpEndpoint> endpoint_;
  beast::tcp_stream stream_;
  beast::flat_buffer buffer_;
  http::request_parser<http::empty_body> parser_;
  http::response<http::string_body> response_;
  // An event stream's state.
  asio::steady_timer keep_alive_;
  std::unique_ptr<HttpEventSource> source_;
  bool source_open_ = true, writing_ = false, closed_ = false;
  std::string out_, inflight_;
  char discard_[512];
};

HttpEndpoint::HttpEndpoint(asio::io_context& io, std::vector<HttpRoute> routes,
                           Authorizer authorized)
    : io_(io), acceptor_(io), routes_(std::move(routes)), authorized_(std::move(authorized)) {}

StatusOr<std::shared_ptr<HttpEndpoint>> HttpEndpoint::Start(asio::io_context& io,
                                                            const std::string& host, uint16_t port,
                                                            std::vector<HttpRoute> routes,
                                                            Authorizer authorized) {
  std::shared_ptr<HttpEndpoint> e(new HttpEndpoint(io, std::move(routes), std::move(authorized)));
  const std::string where = host + ":" + std::to_string(port);
  boost::system::error_code ec;
  const asio::ip::address address = asio::ip::make_address(host, ec);
  if (ec) return Status::InvalidArgument("--http: '" + host + "' is not an IP address");
  const tcp::endpoint endpoint(address, port);
  e->acceptor_.open(endpoint.protocol(), ec);
  if (!ec) e->acceptor_.set_option(tcp::acceptor::reuse_address(true), ec);
  if (!ec) e->acceptor_.bind(endpoint, ec);
  if (!ec) e->acceptor_.listen(asio::socket_base::max_listen_connections, ec);
  if (ec) return Status::IoError("--http: cannot listen on " + where + ": " + ec.message());
  e->port_ = e->acceptor_.local_endpoint().port();
  e->DoAccept();
  return e;
}

void HttpEndpoint::DoAccept() {
  acceptor_.async_accept(
      asio::make_strand(io_),
      [self = shared_from_this()](boost::system::error_code ec, tcp::socket socket) {
        if (!self->acceptor_.is_open()) return;  // stopped
        if (!ec) std::make_shared<Connection>(self, std::move(socket))->Start();
        self->DoAccept();
      });
}

void HttpEndpoint::Stop() {
  asio::post(io_, [self = shared_from_this()] {
    boost::system::error_code ignored;
    self->acceptor_.close(ignored);
  });
}

const HttpRoute* HttpEndpoint::Route(const std::string& method, const std::string& target,
                                     const std::string& authorization,
                                     HttpResponse* refusal) const {
  const std::string path = target.substr(0, target.find('?'));
  for (const HttpRoute& route : routes_) {
    if (route.path != path) continue;
    if (method != "GET") {
      *refusal = {405, "text/plain; charset=utf-8", "only GET\n"};
      return nullptr;
    }
    if (route.needs_token) {
      const std::string prefix = "Bearer ";
      const std::string bearer =
          authorization.rfind(prefix, 0) == 0 ? authorization.substr(prefix.size()) : "";
      if (!authorized_(bearer)) {
        *refusal = {401, "text/plain; charset=utf-8",
                    "this path needs the daemon's token: Authorization: Bearer <token>, or "
                    "?token=<token>\n"};
        return nullptr;
      }
    }
    return &route;
  }
  *refusal = {404, "text/plain; charset=utf-8", "no such path: " + path + "\n"};
  return nullptr;
}

}  // namespace sed
