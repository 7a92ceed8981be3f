#include "infer/client.h"

#include <boost/asio/ssl.hpp>
#include <chrono>
#include <cstring>

namespace sed {

namespace asio = boost::asio;
namespace ssl = asio::ssl;
using asio::ip::tcp;

struct Client::Tls {
  Tls() : context(ssl::context::tls_client) {}
  ssl::context context;
  std::unique_ptr<ssl::stream<tcp::socket&>> stream;  // made once the context is set up
};

bool ParseHostPort(const std::string& text, std::string* host, uint16_t* port, std::string* error) {
  std::string h, p;
  if (!text.empty() && text[0] == '[') {
    const size_t close = text.find(']');
    if (close == std::string::npos || close + 1 >= text.size() || text[close + 1] != ':') {
      *error = "'" + text + "': expected [v6-address]:port";
      return false;
    }
    h = text.substr(1, close - 1);
    p = text.substr(close + 2);
  } else {
    const size_t colon = text.rfind(':');
    if (colon == std::string::npos || colon == 0) {
      *error = "'" + text + "': expected host:port, e.g. 127.0.0.1:7450";
      return false;
    }
    h = text.substr(0, colon);
    p = text.substr(colon + 1);
  }
  if (p.empty() || p.size() > 5 || p.find_first_not_of("0123456789") != std::string::npos ||
      std::stoul(p) > 65535) {
    *error = "'" + text + "': port '" + p + "' is not a number from 0 to 65535";
    return false;
  }
  *host = h;
  *port = static_cast<uint16_t>(std::stoul(p));
  return true;
}

Client::Client(ClientOptions options) : options_(std::move(options)), socket_(io_) {}
Client::~Client() { Close(); }

bool Client::Connect(const std::string& host, uint16_t port, int timeout_ms, std::string* error) {
  tls_.reset();
  eof_ = false;
  in_size_ = 0;
  boost::system::error_code ec;
  tcp::resolver resolver(io_);
  const auto endpoints = resolver.resolve(host, std::to_string(port), ec);
  if (ec) {
    *error = "cannot resolve " + host + ": " + ec.message();
    return false;
  }
  boost::system::error_code result = asio::error::would_block;
  asio::async_connect(
      socket_, endpoints,
      [&](const boost::system::error_code& e, const tcp::endpoint&) { result = e; });
  io_.restart();
  io_.run_for(std::chrono::milliseconds(timeout_ms));
  if (result == asio::error::would_block) {
    socket_.close(ec);
    io_.restart();
    io_.run();
    *error = "connecting to " + host + ":" + std::to_string(port) + ": timed out after " +
             std::to_string(timeout_ms) + " ms";
    return false;
  }
  if (result) {
    *error = "connecting to " + host + ":" + std::to_string(port) + ": " + result.message();
    socket_.close(ec);
    return false;
  }
  socket_.set_option(tcp::no_delay(true), ec);
  if (options_.tls_ca_file.empty()) return true;
  return StartTls(host, port, timeout_ms, error);
}

bool Client::StartTls(const std::string& host, uint16_t port, int timeout_ms, std::string* error) {
  const std::string where = host + ":" + std::to_string(port);
  auto fail = [&](const std::string& what) {
    *error = what;
    boost::system::error_code ignored;
    socket_.close(ignored);
    return false;
  };
  auto tls = std::make_unique<Tls>();
  boost::system::error_code ec;
  tls->context.set_options(ssl::context::default_workarounds | ssl::context::no_sslv2 |
                               ssl::context::no_sslv3 | ssl::context::no_tlsv1 |
                               ssl::context::no_tlsv1_1,
                           ec);
  SSL_CTX_set_min_proto_version(tls->context.native_handle(), TLS1_2_VERSION);
  tls->context.load_verify_file(options_.tls_ca_file, ec);
  if (ec) return fail("TLS CA file " + options_.tls_ca_file + ": " + ec.message());
  if (!options_.tls_cert_file.empty()) {
    tls->context.use_certificate_chain_file(options_.tls_cert_file, ec);
    if (ec) return fail("TLS certificate " + options_.tls_cert_file + ": " + ec.message());
    tls->context.use_private_key_file(options_.tls_key_file, ssl::context::pem, ec);
    if (ec) return fail("TLS key " + options_.tls_key_file + ": " + ec.message());
  }
  tls->stream = std::make_unique<ssl::stream<tcp::socket&>>(socket_, tls->context);
  const std::string name = options_.tls_server_name.empty() ? host : options_.tls_server_name;
  tls->stream->set_verify_mode(ssl::verify_peer);
  // host_name_verification leaves OpenSSL's result unspecified when only the name is wrong:
  // remember it, to say so.
  auto wrong_name = std::make_shared<bool>(false);
  tls->stream->set_verify_callback([check = ssl::host_name_verification(name), wrong_name](
                                       bool preverified, ssl::verify_context& ctx) {
    const bool ok = check(preverified, ctx);
    if (preverified && !ok) *wrong_name = true;
    return ok;
  });
  boost::system::error_code not_ip;
  asio::ip::make_address(name, not_ip);
  if (not_ip) SSL_set_tlsext_host_name(tls->stream->native_handle(), name.c_str());  // SNI
  boost::system::error_code result = asio::error::would_block;
  tls->stream->async_handshake(ssl::stream_base::client,
                               [&](const boost::system::error_code& e) { result = e; });
  io_.restart();
  io_.run_for(std::chrono::milliseconds(timeout_ms));
  if (result == asio::error::would_block) {
    socket_.close(ec);
    io_.restart();
    io_.run();
    return fail("TLS handshake with " + where + ": timed out after " + std::to_string(timeout_ms) +
                " ms");
  }
  if (result) {
    std::string why = result.message();
    const long verify = SSL_get_verify_result(tls->stream->native_handle());
    if (*wrong_name) {
      why += " (the certificate is not for " + name + ")";
    } else if (verify != X509_V_OK) {
      why += std::string(" (") + X509_verify_cert_error_string(verify) + ")";
    }
    return fail("TLS handshake with " + where + ": " + why);
  }
  tls_ = std::move(tls);
  return true;
}

size_t Client::ReadSomeTls(uint8_t* data, size_t size,
                           std::chrono::steady_clock::time_point deadline,
                           boost::system::error_code* ec) {
  bool done = false;
  size_t got = 0;
  tls_->stream->async_read_some(asio::buffer(data, size),
                                [&](const boost::system::error_code& e, size_t n) {
                                  done = true;
                                  *ec = e;
                                  got = n;
                                });
  io_.restart();
  const auto now = std::chrono::steady_clock::now();
  if (now < deadline) {
    io_.run_for(deadline - now);
  } else {
    io_.poll();  // only what has already arrived
  }
  if (!done) {
    socket_.cancel();
    io_.restart();
    io_.run();  // completes the read, with data or operation_aborted
  }
  return got;
}

bool Client::Hello(const v1::Hello& hello, int timeout_ms, std::string* error) {
  v1::ClientMessage m;
  *m.mutable_hello() = hello;
  if (hello.auth_token().empty()) m.mutable_hello()->set_auth_token(options_.auth_token);
  if (!Send(m, error)) return false;
  v1::ServerMessage reply;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  for (;;) {
    const int left = static_cast<int>(std::chrono::duration_cast<std::chrono::milliseconds>(
                                          deadline - std::chrono::steady_clock::now())
                                          .count());
    const ReadResult r = Read(&reply, left > 0 ? left : 0, error);
    if (r == ReadResult::kTimeout) {
      *error = "no welcome within " + std::to_string(timeout_ms) + " ms";
      return false;
    }
    if (r == ReadResult::kClosed) {
      *error = "the daemon closed the connection before its welcome";
      return false;
    }
    if (r != ReadResult::kMessage) return false;
    if (reply.has_welcome()) {
      welcome_ = reply.welcome();
      return true;
    }
    if (reply.has_error() && reply.error().fatal()) {
      *error = "daemon refused the session: " + v1::Error::Code_Name(reply.error().code()) + ": " +
               reply.error().message();
      return false;
    }
    if (reply.has_goodbye()) {
      *error = "daemon closed the session: " + reply.goodbye().reason();
      return false;
    }
  }
}

bool Client::Send(const v1::ClientMessage& message, std::string* error) {
  std::string frame;
  if (!AppendFrame(message, &frame)) {
    *error = "message of " + std::to_string(message.ByteSizeLong()) + " bytes exceeds the " +
             std::to_string(kMaxFrameBytes) + "-byte frame limit: send fewer samples per message";
    return false;
  }
  return SendBytes(frame, error);
}

bool Client::SendSamples(const v1::Samples& samples, std::string* error) {
  v1::ClientMessage m;
  *m.mutable_samples() = samples;
  return Send(m, error);
}

bool Client::SendEnd(std::string* error) {
  v1::ClientMessage m;
  m.mutable_end();
  return Send(m, error);
}

bool Client::SendBytes(const std::string& bytes, std::string* error) {
  boost::system::error_code ec;
  if (tls_) {
    asio::write(*tls_->stream, asio::buffer(bytes), ec);
  } else {
    asio::write(socket_, asio::buffer(bytes), ec);
  }
  if (ec) {
    *error = "sending to the daemon: " + ec.message();
    return false;
  }
  return true;
}

DecodeResult Client::TakeFrame(v1::ServerMessage* message, std::string* error) {
  Frame frame;
  const DecodeResult r = DecodeFrame(in_.data(), in_.data() + in_size_, &frame, error);
  if (r != DecodeResult::kGood) return r;
  const bool parsed = message->ParseFromArray(frame.payload, static_cast<int>(frame.size));
  std::memmove(in_.data(), in_.data() + frame.consumed, in_size_ - frame.consumed);
  in_size_ -= frame.consumed;
  if (!parsed) {
    *error = "the daemon sent a frame that is not a sed.v1.ServerMessage";
    return DecodeResult::kBad;
  }
  return DecodeResult::kGood;
}

Client::ReadResult Client::Read(v1::ServerMessage* message, int timeout_ms, std::string* error) {
  constexpr size_t kChunk = 64 * 1024;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  for (;;) {
    const DecodeResult r = TakeFrame(message, error);
    if (r == DecodeResult::kGood) return ReadResult::kMessage;
    if (r == DecodeResult::kBad) return ReadResult::kError;
    if (eof_ || !socket_.is_open()) {
      if (in_size_ > 0) {
        *error = "the daemon closed the connection inside a frame";
        return ReadResult::kError;
      }
      return ReadResult::kClosed;
    }
    if (in_.size() < in_size_ + kChunk) in_.resize(in_size_ + kChunk);
    boost::system::error_code ec;
    if (tls_) {
      const size_t got = ReadSomeTls(in_.data() + in_size_, kChunk, deadline, &ec);
      if (ec == asio::error::operation_aborted) return ReadResult::kTimeout;
      if (!ec) {
        in_size_ += got;
        continue;
      }
      // The daemon ends TLS without close_notify: Goodbye, not close_notify, marks a whole session.
      if (ec == asio::error::eof || ec == ssl::error::stream_truncated) {
        eof_ = true;
        continue;
      }
      *error = "reading from the daemon (TLS): " + ec.message();
      return ReadResult::kError;
    }
    // Whatever is already there, without blocking.
    const size_t available = socket_.available(ec);
    if (!ec && available > 0) {
      const size_t n = socket_.read_some(asio::buffer(in_.data() + in_size_, kChunk), ec);
      if (!ec) {
        in_size_ += n;
        continue;
      }
    } else if (!ec) {
      const auto now = std::chrono::steady_clock::now();
      if (now >= deadline) return ReadResult::kTimeout;
      bool done = false;
      size_t got = 0;
      socket_.async_read_some(asio::buffer(in_.data() + in_size_, kChunk),
                              [&](const boost::system::error_code& e, size_t n) {
                                done = true;
                                ec = e;
                                got = n;
                              });
      io_.restart();
      io_.run_for(deadline - now);
      if (!done) {
        socket_.cancel();
        io_.restart();
        io_.run();  // completes the read, with data or operation_aborted
      }
      if (ec == asio::error::operation_aborted) return ReadResult::kTimeout;
      if (!ec) {
        in_size_ += got;
        continue;
      }
    }
    if (ec == asio::error::eof) {
      eof_ = true;
      continue;
    }
    *error = "reading from the daemon: " + ec.message();
    return ReadResult::kError;
  }
}

void Client::ShutdownSend() {
  boost::system::error_code ignored;
  socket_.shutdown(tcp::socket::shutdown_send, ignored);
}

void Client::Close() {
  boost::system::error_code ignored;
  if (socket_.is_open()) {
    socket_.shutdown(tcp::socket::shutdown_both, ignored);
    socket_.close(ignored);
  }
}

}  // namespace sed
