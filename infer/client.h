#pragma once
// A small blocking client of the sed daemon (proto/sed.proto) for robot programs: connect and say
// hello, send samples, read decisions with a timeout, end the session; over TCP or TLS (the
// daemon's --tls-cert; ClientOptions::tls_ca_file). Depends only on the generated protocol
// (sed_proto), Boost.Asio and OpenSSL; installed as sedmon::sed_client (find_package(sedmon),
// docs/daemon.md, docs/security.md). Errors are returned as text naming what failed.
// Thread-safety: one thread at a time per Client; a program reading and sending from two threads
// must serialise its calls.

#include <boost/asio.hpp>
#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "infer/frame_codec.h"
#include "proto/sed.pb.h"

namespace sed {

// "host:port" or "[v6]:port" -> host, port. False with *error when malformed.
bool ParseHostPort(const std::string& text, std::string* host, uint16_t* port, std::string* error);

struct ClientOptions {
  // Sent as Hello.auth_token when the Hello given to Client::Hello has none (ReadTokenFile reads
  // one from a file, infer/token_file.h).
  std::string auth_token;
  // TLS, on when tls_ca_file is set (the daemon's --tls-cert): TLS 1.2 or newer; the daemon's
  // certificate must chain to a CA of this PEM file and name tls_server_name (default: the host
  // given to Connect; an IP address is checked against the certificate's IP addresses).
  std::string tls_ca_file;
  std::string tls_server_name;
  // Mutual TLS (the daemon's --tls-client-ca): this client's certificate chain and key (PEM).
  std::string tls_cert_file, tls_key_file;
};

class Client {
 public:
  enum class ReadResult { kMessage, kTimeout, kClosed, kError };

  explicit Client(ClientOptions options = {});
  ~Client();
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;

  // Connects (TCP, no delay; then the TLS handshake when options ask for TLS, within timeout_ms
  // again) within timeout_ms. Does not say hello. A certificate that fails verification is an
  // error naming OpenSSL's reason.
  bool Connect(const std::string& host, uint16_t port, int timeout_ms, std::string* error);
  // Sends hello and waits for the Welcome (welcome() then holds it). A fatal Error instead of a
  // Welcome returns false with its code and message in *error.
  bool Hello(const v1::Hello& hello, int timeout_ms, std::string* error);
  const v1::Welcome& welcome() const { return welcome_; }

  bool SendSamples(const v1::Samples& samples, std::string* error);
  bool SendEnd(std::string* error);
  bool Send(const v1::ClientMessage& message, std::string* error);
  // Sends raw bytes as they are (tests of the daemon's framing).
  bool SendBytes(const std::string& bytes, std::string* error);

  // Waits up to timeout_ms (0: only what has already arrived) for the next ServerMessage.
  ReadResult Read(v1::ServerMessage* message, int timeout_ms, std::string* error);

  // Half-closes the sending side (the daemon sees end of stream). Over TLS this is the TCP
  // half-close, without close_notify (the daemon takes it as end of stream all the same).
  void ShutdownSend();
  void Close();
  bool connected() const { return socket_.is_open(); }
  bool tls() const { return tls_ != nullptr; }

 private:
  // Tries to decode a frame from in_; kGood fills *message.
  DecodeResult TakeFrame(v1::ServerMessage* message, std::string* error);
  bool StartTls(const std::string& host, uint16_t port, int timeout_ms, std::string* error);
  // One read of at most `size` bytes within deadline (a TLS stream's buffered bytes are not
  // visible to socket.available()); operation_aborted in *ec on timeout.
  size_t ReadSomeTls(uint8_t* data, size_t size, std::chrono::steady_clock::time_point deadline,
                     boost::system::error_code* ec);
  struct Tls;

  ClientOptions options_;
  boost::asio::io_context io_;
  boost::asio::ip::tcp::socket socket_;
  std::vector<uint8_t> in_;
  size_t in_size_ = 0;
  bool eof_ = false;
  v1::Welcome welcome_;
  std::unique_ptr<Tls> tls_;  // after socket_: destroyed first (its stream refers to socket_)
};

}  // namespace sed
