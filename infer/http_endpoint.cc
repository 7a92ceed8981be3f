#include "infer/http_endpoint.h"

#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <chrono>

namespace sed {
namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = boost::beast::http;
using tcp = asio::ip::tcp;

// One request, one answer, then close: a connection's whole life.
class HttpEndpoint::Connection : public std::enable_shared_from_this<Connection> {
 public:
  Connection(std::shared_ptr<const HttpEndpoint> endpoint, tcp::socket socket)
      : endpoint_(std::move(endpoint)), stream_(std::move(socket)) {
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
    const HttpResponse answer =
        endpoint_->Answer(std::string(request.method_string()), std::string(request.target()),
                          std::string(request[http::field::authorization]));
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

  void Close() {
    beast::error_code ignored;
    stream_.socket().shutdown(tcp::socket::shutdown_send, ignored);
    stream_.close();
  }

  std::shared_ptr<const HttpEndpoint> endpoint_;
  beast::tcp_stream stream_;
  beast::flat_buffer buffer_;
  http::request_parser<http::empty_body> parser_;
  http::response<http::string_body> response_;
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

HttpResponse HttpEndpoint::Answer(const std::string& method, const std::string& target,
                                  const std::string& authorization) const {
  const std::string path = target.substr(0, target.find('?'));
  for (const HttpRoute& route : routes_) {
    if (route.path != path) continue;
    if (method != "GET") return {405, "text/plain; charset=utf-8", "only GET\n"};
    if (route.needs_token) {
      const std::string prefix = "Bearer ";
      const std::string bearer =
          authorization.rfind(prefix, 0) == 0 ? authorization.substr(prefix.size()) : "";
      if (!authorized_(bearer)) {
        return {401, "text/plain; charset=utf-8",
                "this path needs the daemon's token: Authorization: Bearer <token>\n"};
      }
    }
    return route.handler();
  }
  return {404, "text/plain; charset=utf-8", "no such path: " + path + "\n"};
}

}  // namespace sed
