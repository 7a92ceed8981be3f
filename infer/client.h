#pragma once
// A small blocking client of the sed daemon (proto/sed.proto) for robot programs: connect and say
// hello, send samples, read decisions with a timeout, end the session. Depends only on the
// generated protocol (sed_proto) and Boost.Asio; installed as sedmon::sed_client
// (find_package(sedmon), docs/daemon.md). Errors are returned as text naming what failed.
// Thread-safety: one thread at a time per Client; a program reading and sending from two threads
// must serialise its calls.

#include <boost/asio.hpp>
#include <cstdint>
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
};

class Client {
 public:
  enum class ReadResult { kMessage, kTimeout, kClosed, kError };

  explicit Client(ClientOptions options = {});
  ~Client();
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;

  // Connects (TCP, no delay) within timeout_ms. Does not say hello.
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

  // Half-closes the sending side (the daemon sees end of stream).
  void ShutdownSend();
  void Close();
  bool connected() const { return socket_.is_open(); }

 private:
  // Tries to decode a frame from in_; kGood fills *message.
  DecodeResult TakeFrame(v1::ServerMessage* message, std::string* error);

  ClientOptions options_;
  boost::asio::io_context io_;
  boost::asio::ip::tcp::socket socket_;
  std::vector<uint8_t> in_;
  size_t in_size_ = 0;
  bool eof_ = false;
  v1::Welcome welcome_;
};

}  // namespace sed
