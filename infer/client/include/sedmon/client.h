#pragma once
// A small blocking client of the sed daemon (proto/sed.proto) for robot programs: one connection,
// one session. Connect and say hello, send samples, read decisions with a timeout, end the session;
// over TCP or TLS (the daemon's --tls-cert; ClientOptions::tls_ca_file). A lost connection is an
// error or the end of the stream; sed::ReconnectingClient (sedmon/reconnecting_client.h) wraps a
// Client and gets a lost connection back. Depends only on the generated protocol (sed_proto),
// sed_wire, sed_base (Status), Boost.Asio and OpenSSL; installed as sedmon::client
// (find_package(sedmon), docs/daemon.md, docs/security.md). Every call returns a sed::Status (or a
// StatusOr) whose message names what failed. Thread-safety: one thread at a time per Client; a
// program reading and sending from two threads must serialise its calls.

#include <boost/asio.hpp>
#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "sedmon/frame_codec.h"
#include "sedmon/sed.pb.h"
#include "sedmon/status.h"

namespace sed {

// "host:port" or "[v6]:port" -> host, port. InvalidArgument naming the text when malformed.
Status ParseHostPort(const std::string& text, std::string* host, uint16_t* port);

// A Hello of this protocol's version (1) for robot_id and session_id: what Client::Hello takes.
v1::Hello MakeHello(const std::string& robot_id, const std::string& session_id = "");
// Appends a sample of `stream` at t with the tool's raw values in Welcome.schema's order; a NaN
// value is sent as missing (its missing_mask bit set, the value 0), as the daemon requires.
v1::Sample* AddSample(v1::Samples* samples, v1::Stream stream, double t,
                      const std::vector<double>& values);

// ClientOptions::ack_timeout_ms by default: a live daemon's host acknowledges what a client sends
// within milliseconds, even while the daemon is busy or has paused reading it; 10 s without an
// acknowledgement is a dead link (one that drops every packet sends no FIN or RST, and the kernel
// alone would retransmit for about 15 minutes before the connection fails).
constexpr int kDefaultAckTimeoutMs = 10'000;

struct ClientOptions {
  // Sent as Hello.auth_token when the Hello given to Client::Hello has none (ReadTokenFile reads
  // one from a file, infer/wire/include/sedmon/token_file.h).
  std::string auth_token;
  // TLS, on when tls_ca_file is set (the daemon's --tls-cert): TLS 1.2 or newer; the daemon's
  // certificate must chain to a CA of this PEM file and name tls_server_name (default: the host
  // given to Connect; an IP address is checked against the certificate's IP addresses).
  std::string tls_ca_file;
  std::string tls_server_name;
  // Mutual TLS (the daemon's --tls-client-ca): this client's certificate chain and key (PEM).
  std::string tls_cert_file, tls_key_file;
  // What was sent may go unacknowledged this long before the connection fails (TCP_USER_TIMEOUT):
  // Read and SendSamples then return an IoError, which ReconnectingClient takes as a lost
  // connection. 0: the system's.
  int ack_timeout_ms = kDefaultAckTimeoutMs;
};

// Frames message into *frame (appended). OutOfRange naming the size when the message exceeds
// kMaxFrameBytes (too many samples in one message).
Status FrameClientMessage(const v1::ClientMessage& message, std::string* frame);

class Client {
 public:
  using Clock = std::chrono::steady_clock;
  // What a Read that did not fail found; errors are the StatusOr's status.
  enum class ReadResult {
    kMessage,  // *message holds the next ServerMessage
    kTimeout,  // nothing whole arrived in time; the connection is still usable
    kClosed,   // the daemon closed the connection between two messages (end of stream)
  };

  explicit Client(ClientOptions options = {});
  ~Client();
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;

  // Closes any earlier connection, then connects (TCP, no delay; then the TLS handshake when
  // options ask for TLS, within timeout_ms again) within timeout_ms. Does not say hello. A
  // certificate that fails verification is an error naming OpenSSL's reason.
  Status Connect(const std::string& host, uint16_t port, int timeout_ms);
  // Sends hello and waits for the Welcome (welcome() then holds it). A fatal Error instead of a
  // Welcome is kFailedPrecondition with the daemon's code and message; *refusal (when given) gets
  // that code, CODE_UNSPECIFIED for any other outcome.
  Status Hello(const v1::Hello& hello, int timeout_ms, v1::Error::Code* refusal = nullptr);
  const v1::Welcome& welcome() const { return welcome_; }
  // The streams the daemon has said are absent from this session (StreamNotice ABSENT, not yet
  // RESUMED), in protocol order: kept up to date by Read, emptied by Hello. The notices themselves
  // come out of Read as messages, like decisions. A daemon before notices sends none.
  const std::vector<v1::Stream>& absent_streams() const { return absent_; }

  Status SendSamples(const v1::Samples& samples);
  Status SendEnd();
  Status Send(const v1::ClientMessage& message);
  // Sends raw bytes as they are (a frame of FrameClientMessage; tests of the daemon's framing).
  Status SendBytes(const std::string& bytes);

  // Waits up to timeout_ms (0: only what has already arrived) for the next ServerMessage. An error
  // is a bad frame (kInvalidArgument), a connection closed inside a frame, or a socket error
  // (kIoError).
  StatusOr<ReadResult> Read(v1::ServerMessage* message, int timeout_ms);
  // Read until a deadline (one already past: only what has already arrived).
  StatusOr<ReadResult> ReadUntil(v1::ServerMessage* message, Clock::time_point deadline);

  // Half-closes the sending side (the daemon sees end of stream). Over TLS this is the TCP
  // half-close, without close_notify (the daemon takes it as end of stream all the same).
  void ShutdownSend();
  void Close();
  bool connected() const { return socket_.is_open(); }
  bool tls() const { return tls_ != nullptr; }

 private:
  enum class OnTimeout { kCancel, kClose };
  // Runs the one asynchronous operation just started until it completes or `deadline` passes
  // (a deadline already past: only what is ready now). On time-out the socket is cancelled (a read:
  // the connection stays usable) or closed (connect, handshake), and io_ is run dry, so that the
  // handler, which refers to the caller's locals, has run before this returns. Returns false on
  // time-out. The one place of the deadline dance (Asio's timeouts/blocking_tcp_client.cpp, run()).
  bool RunWithDeadline(Clock::time_point deadline, OnTimeout on_timeout);
  // Takes the next frame from in_ (infer/wire/include/sedmon/frame_codec.h FrameReader, as the
  // daemon's connection does); kGood fills *message.
  DecodeResult TakeFrame(v1::ServerMessage* message, Status* error);
  Status StartTls(const std::string& host, uint16_t port, int timeout_ms);
  // One read of at most `size` bytes within deadline, over TLS or TCP; operation_aborted in *ec on
  // time-out.
  size_t ReadSome(uint8_t* data, size_t size, Clock::time_point deadline,
                  boost::system::error_code* ec);
  struct Tls;
  void NoteStream(const v1::StreamNotice& notice);

  ClientOptions options_;
  boost::asio::io_context io_;
  boost::asio::ip::tcp::socket socket_;
  FrameReader in_;
  bool eof_ = false;  // the daemon's end of stream was read; in_ may still hold whole frames
  v1::Welcome welcome_;
  std::vector<v1::Stream> absent_;
  std::unique_ptr<Tls> tls_;  // after socket_: destroyed first (its stream refers to socket_)
};

// One line for people about a notice: "stream dialog absent: <the daemon's message>".
std::string DescribeNotice(const v1::StreamNotice& notice);

// A decision's provenance as CSV, for every tool that writes decisions (sed_stream --csv,
// sed_replay --out; train_sed predict writes the same columns offline): the header's columns
// and a row's fields, each with its leading comma. A decision without coverage (a daemon before
// provenance) gives empty coverage fields.
inline constexpr const char* kProvenanceCsvColumns =
    ",coverage_robot,coverage_openface,coverage_opensmile,coverage_dialog,partial,late_samples";
std::string ProvenanceCsvFields(const v1::Decision& decision);

// True when a Read returned a message: the loop condition of code that stops alike at a time-out,
// the end of the stream or an error.
inline bool IsMessage(const StatusOr<Client::ReadResult>& r) {
  return r.ok() && *r == Client::ReadResult::kMessage;
}

}  // namespace sed
