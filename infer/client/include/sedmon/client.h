#pragma once
// A small blocking client of the sed daemon (proto/sed.proto) for robot programs: connect and say
// hello, send samples, read decisions with a timeout, end the session; over TCP or TLS (the
// daemon's --tls-cert; ClientOptions::tls_ca_file). Depends only on the generated protocol
// (sed_proto), sed_wire, sed_base (Status), Boost.Asio and OpenSSL; installed as sedmon::client
// (find_package(sedmon), docs/daemon.md, docs/security.md). Every call returns a sed::Status (or a
// StatusOr) whose message names what failed.
// Reconnecting (opt-in, ClientOptions::reconnect, infer/client/include/sedmon/reconnect.h): a
// connection lost after the Welcome (end of stream without a Goodbye, a reset, a broken pipe, or
// the daemon shutting down: Error SHUTTING_DOWN) is replaced by a new connection and a new session
// with the same Hello, the attempts spaced by Backoff. The caller learns it from Read
// (kReconnected, once) and last_gap(); nothing is replayed or invented: samples given while
// disconnected are dropped and counted, and the new session's first decision comes a full window
// (tau + lateness) of samples later. Never retried: the first Connect and Hello, a fatal Error
// other than SHUTTING_DOWN, a Goodbye after SendEnd or a fatal error, a bad frame. Attempts are
// made inside Read (which waits for them within its timeout) and SendSamples (which never waits: it
// makes an attempt that is due). Thread-safety: one thread at a time per Client; a program reading
// and sending from two threads must serialise its calls.

#include <boost/asio.hpp>
#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "sedmon/frame_codec.h"
#include "sedmon/reconnect.h"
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
  // Off by default (max_attempts 0): a lost connection is an error, as it always was. Checked by
  // Connect (ValidateReconnectPolicy).
  ReconnectPolicy reconnect;
};

// One outage, as the client saw it (Client::last_gap). Times are the client's steady clock.
struct Gap {
  std::chrono::steady_clock::time_point lost_at;      // the loss was noticed
  std::chrono::steady_clock::time_point restored_at;  // the new session's Welcome (when restored)
  bool restored = false;  // false: still reconnecting, given up, or ended by SendEnd meanwhile
  int attempts = 0;       // connect + hello attempts made in this outage
  // Samples given to SendSamples while disconnected (and those of the send that failed); samples
  // the lost daemon had received but not processed are not known to the client.
  uint64_t samples_dropped = 0;
  std::string reason;  // why the connection was lost, e.g. "the daemon closed the connection ..."
  std::string last_error;  // the last failed attempt's error ("" when the first one succeeded)
  // The lost session's Goodbye when the daemon sent one (shutting down), with its counts.
  std::optional<v1::Goodbye> goodbye;
  // The t of the last decision read from the lost session (none: it gave none).
  std::optional<double> last_decision_t;
  std::chrono::milliseconds duration() const {
    return std::chrono::duration_cast<std::chrono::milliseconds>(restored_at - lost_at);
  }
};

class Client {
 public:
  // What a Read that did not fail found; errors are the StatusOr's status.
  enum class ReadResult {
    kMessage,  // *message holds the next ServerMessage
    kTimeout,  // nothing whole arrived in time; the connection is still usable
    kClosed,   // the daemon closed the connection between two messages (end of stream)
    // Only with ClientOptions::reconnect: the connection was lost and a new session is open
    // (welcome() is its Welcome, last_gap() the outage). Returned once per reconnect, before any
    // message of the new session.
    kReconnected,
  };

  explicit Client(ClientOptions options = {});
  ~Client();
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;

  // Connects (TCP, no delay; then the TLS handshake when options ask for TLS, within timeout_ms
  // again) within timeout_ms. Does not say hello. A certificate that fails verification is an
  // error naming OpenSSL's reason. Reconnect attempts use the same host, port and timeout.
  Status Connect(const std::string& host, uint16_t port, int timeout_ms);
  // Sends hello and waits for the Welcome (welcome() then holds it). A fatal Error instead of a
  // Welcome is kFailedPrecondition with the daemon's code and message. Reconnect attempts send the
  // same Hello (with the token of ClientOptions when it has none) within the same timeout.
  Status Hello(const v1::Hello& hello, int timeout_ms);
  const v1::Welcome& welcome() const { return welcome_; }

  // With reconnect on and the connection lost: the samples are dropped and counted in the Gap
  // (OK is returned), after one reconnect attempt if one is due. An error once the attempts are
  // exhausted (kIoError naming them and the last reason) or a reconnect was refused for good.
  Status SendSamples(const v1::Samples& samples);
  // While reconnecting: gives up reconnecting (there is no session to end); Read then returns
  // kClosed.
  Status SendEnd();
  Status Send(const v1::ClientMessage& message);
  // Sends raw bytes as they are (tests of the daemon's framing).
  Status SendBytes(const std::string& bytes);

  // Waits up to timeout_ms (0: only what has already arrived) for the next ServerMessage. An error
  // is a bad frame, a connection closed inside a frame, or a socket error. With reconnect on, a
  // lost connection is not returned: Read waits for the attempts that fall within timeout_ms
  // (kTimeout meanwhile; an attempt itself may take up to the Connect and Hello timeouts), swallows
  // the SHUTTING_DOWN Error and Goodbye of a stopping daemon (they are in last_gap()), and returns
  // kReconnected once the new session is open, or kIoError once max_attempts have failed (then
  // every call returns that error).
  StatusOr<ReadResult> Read(v1::ServerMessage* message, int timeout_ms);

  // Half-closes the sending side (the daemon sees end of stream). Over TLS this is the TCP
  // half-close, without close_notify (the daemon takes it as end of stream all the same).
  void ShutdownSend();
  // Closes the connection and stops any reconnecting.
  void Close();
  bool connected() const { return socket_.is_open(); }
  bool tls() const { return tls_ != nullptr; }
  // True between the loss of a connection and its reconnect (or giving up).
  bool reconnecting() const { return outage_; }
  // The current or last outage; nullopt before the first.
  const std::optional<Gap>& last_gap() const { return gap_; }
  int reconnects() const { return reconnects_; }  // outages restored since Connect

 private:
  using Clock = std::chrono::steady_clock;
  enum class OnTimeout { kCancel, kClose };
  // Runs the one asynchronous operation just started until it completes or `deadline` passes
  // (a deadline already past: only what is ready now). On time-out the socket is cancelled (a read:
  // the connection stays usable) or closed (connect, handshake), and io_ is run dry, so that the
  // handler, which refers to the caller's locals, has run before this returns. Returns false on
  // time-out. The one place of the deadline dance (Asio's timeouts/blocking_tcp_client.cpp, run()).
  bool RunWithDeadline(Clock::time_point deadline, OnTimeout on_timeout);
  // Connect without touching the reconnect state (the first Connect and every attempt).
  Status Open(const std::string& host, uint16_t port, int timeout_ms);
  // Hello; *refusal gets the code of a fatal Error the daemon answered with (else
  // CODE_UNSPECIFIED).
  Status SayHello(const v1::Hello& hello, int timeout_ms, v1::Error::Code* refusal);
  // Read without reconnecting: what Read was before reconnecting existed.
  StatusOr<ReadResult> ReadOnce(v1::ServerMessage* message, Clock::time_point deadline);
  // Whether a loss now is one to reconnect from (policy on, a welcomed session the caller has not
  // ended).
  bool MayReconnect() const;
  // The connection is lost: close it, start an outage, schedule the first attempt.
  void Lost(const std::string& reason);
  // One connect + hello attempt. OK both when it succeeded (outage_ false) and when it failed with
  // attempts left (next_attempt_ set); an error when the attempts are exhausted or the daemon
  // refused for good (kept in failed_).
  Status Attempt();
  void CloseSocket();  // Close without stopping an outage
  // The samples of a message sent (or not) while the connection is lost.
  void CountDropped(const v1::ClientMessage& message);
  // Takes the next frame from in_ (infer/wire/include/sedmon/frame_codec.h FrameReader, as the
  // daemon's connection does); kGood fills *message.
  DecodeResult TakeFrame(v1::ServerMessage* message, Status* error);
  Status StartTls(const std::string& host, uint16_t port, int timeout_ms);
  // One read of at most `size` bytes within deadline, over TLS or TCP; operation_aborted in *ec on
  // time-out.
  size_t ReadSome(uint8_t* data, size_t size, Clock::time_point deadline,
                  boost::system::error_code* ec);
  struct Tls;

  ClientOptions options_;
  boost::asio::io_context io_;
  boost::asio::ip::tcp::socket socket_;
  FrameReader in_;
  bool eof_ = false;
  v1::Welcome welcome_;
  std::unique_ptr<Tls> tls_;  // after socket_: destroyed first (its stream refers to socket_)

  // What a reconnect repeats.
  std::string host_;
  uint16_t port_ = 0;
  int connect_timeout_ms_ = 0, hello_timeout_ms_ = 0;
  std::optional<v1::Hello> hello_;  // set by a successful Hello
  // The session's state as far as reconnecting cares.
  bool end_sent_ = false;        // SendEnd or ShutdownSend: a close after it is the end, not a loss
  bool goodbye_seen_ = false;    // a Goodbye the caller got (not a shutting-down one)
  bool shutting_down_ = false;   // Error SHUTTING_DOWN seen: the Goodbye that follows is swallowed
  std::string shutdown_reason_;  // its message
  std::optional<v1::Goodbye> pending_goodbye_;  // that Goodbye, for the Gap
  std::optional<double> last_decision_t_;
  // The outage.
  Backoff backoff_;
  bool outage_ = false;
  bool announce_ = false;  // a reconnect Read has not yet returned as kReconnected
  Clock::time_point next_attempt_{};
  std::optional<Gap> gap_;
  Status failed_;  // sticky once reconnecting gave up
  int reconnects_ = 0;
};

// True when a Read returned a message: the loop condition of code that stops alike at a time-out,
// the end of the stream or an error.
inline bool IsMessage(const StatusOr<Client::ReadResult>& r) {
  return r.ok() && *r == Client::ReadResult::kMessage;
}

}  // namespace sed
