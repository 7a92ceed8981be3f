#pragma once
// The byte stream of one daemon connection: a TCP socket, or TLS over that socket (Boost.Asio's
// SSL support on Debian's OpenSSL). It has the socket's interface where Connection uses it
// (async_read_some, async_write_some, shutdown, close, options), so a TLS session runs the same
// Connection and Session code as a plain one; only the handshake is extra.
// TLS ends without close_notify: the protocol's Goodbye marks a complete conversation, and a
// peer's end without close_notify (ssl::error::stream_truncated) is taken as end of stream.
// Thread-safety: like a socket, one operation of each kind at a time, on its executor.

#include <boost/asio.hpp>
#include <boost/asio/ssl.hpp>
#include <memory>
#include <string>
#include <utility>

namespace sed {

class Transport {
 public:
  using executor_type = boost::asio::ip::tcp::socket::executor_type;
  using lowest_layer_type = boost::asio::ip::tcp::socket;

  // tls null: plain TCP. Otherwise TLS as a server with that context (kept alive here).
  Transport(boost::asio::ip::tcp::socket socket, std::shared_ptr<boost::asio::ssl::context> tls)
      : context_(std::move(tls)), socket_(std::move(socket)) {
    if (context_) {
      tls_ = std::make_unique<boost::asio::ssl::stream<boost::asio::ip::tcp::socket&>>(socket_,
                                                                                       *context_);
    }
  }
  Transport(const Transport&) = delete;
  Transport& operator=(const Transport&) = delete;

  bool tls() const { return tls_ != nullptr; }
  executor_type get_executor() { return socket_.get_executor(); }
  lowest_layer_type& lowest_layer() { return socket_; }

  // Plain TCP: calls handler(success) at once (through the executor).
  template <typename Handler>
  void async_handshake(Handler&& handler) {
    if (tls_) {
      tls_->async_handshake(boost::asio::ssl::stream_base::server, std::forward<Handler>(handler));
    } else {
      boost::asio::post(socket_.get_executor(), [h = std::forward<Handler>(handler)]() mutable {
        h(boost::system::error_code());
      });
    }
  }
  template <typename Buffers, typename Handler>
  void async_read_some(const Buffers& buffers, Handler&& handler) {
    if (tls_) {
      tls_->async_read_some(buffers, std::forward<Handler>(handler));
    } else {
      socket_.async_read_some(buffers, std::forward<Handler>(handler));
    }
  }
  template <typename Buffers, typename Handler>
  void async_write_some(const Buffers& buffers, Handler&& handler) {
    if (tls_) {
      tls_->async_write_some(buffers, std::forward<Handler>(handler));
    } else {
      socket_.async_write_some(buffers, std::forward<Handler>(handler));
    }
  }

  // The socket's own (TCP level; TLS sends no close_notify, see above).
  template <typename Option>
  void set_option(const Option& option, boost::system::error_code& ec) {
    socket_.set_option(option, ec);
  }
  boost::asio::ip::tcp::endpoint remote_endpoint(boost::system::error_code& ec) const {
    return socket_.remote_endpoint(ec);
  }
  void shutdown(boost::asio::socket_base::shutdown_type what, boost::system::error_code& ec) {
    socket_.shutdown(what, ec);
  }
  void close(boost::system::error_code& ec) { socket_.close(ec); }

  // After a handshake: "TLSv1.3 TLS_AES_256_GCM_SHA384"; plain TCP: "".
  std::string Describe() {
    if (!tls_) return "";
    SSL* ssl = tls_->native_handle();
    return std::string(SSL_get_version(ssl)) + " " +
           SSL_CIPHER_get_name(SSL_get_current_cipher(ssl));
  }

 private:
  std::shared_ptr<boost::asio::ssl::context> context_;  // outlives tls_
  boost::asio::ip::tcp::socket socket_;
  std::unique_ptr<boost::asio::ssl::stream<boost::asio::ip::tcp::socket&>> tls_;
};

}  // namespace sed
