#pragma once
// A sed::Client (sedmon/client.h) that gets a lost connection back: a connection lost after the
// Welcome (end of stream without a Goodbye, a reset, a broken pipe, or the daemon shutting down:
// Error SHUTTING_DOWN) is replaced by a new connection and a new session with the same Hello, the
// attempts spaced by Backoff (sedmon/reconnect.h). The caller learns it from Read (kReconnected,
// once) and last_gap(). Without replay (the default) nothing is replayed or invented: samples
// given while disconnected are dropped and counted, and the new session's first decision comes a
// full window (tau + lateness) of samples later. With Replay::kWindow the client keeps the
// samples of the blocks a decision not yet read may still read, and those given while
// disconnected (sedmon/replay_buffer.h, bounded), sends them to the new session first, and Read
// skips the decisions the new session makes again: every decision arrives once, equal to what one
// session would have made (a session's samples sent in the same order give the same blocks).
// Never retried: the first Connect and Hello, a fatal Error other than
// SHUTTING_DOWN, a Goodbye after SendEnd or a fatal error, a bad frame. Attempts are made inside
// Read (which waits for them within its timeout) and SendSamples (which never waits: it makes an
// attempt that is due). Owns its Client. Thread-safety: one thread at a time, as Client.

#include <chrono>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "sedmon/client.h"
#include "sedmon/reconnect.h"
#include "sedmon/replay_buffer.h"
#include "sedmon/sed.pb.h"
#include "sedmon/status.h"

namespace sed {

// One outage, as the client saw it (ReconnectingClient::last_gap). Times are the client's steady
// clock.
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

class ReconnectingClient {
 public:
  using Clock = Client::Clock;
  enum class ReadResult {
    kMessage,  // *message holds the next ServerMessage
    kTimeout,  // nothing whole arrived in time (or an attempt is not due yet)
    kClosed,   // the end of the stream, and no reconnecting: the session ended or the policy is off
    // The connection was lost and a new session is open (welcome() is its Welcome, last_gap() the
    // outage). Returned once per reconnect, before any message of the new session.
    kReconnected,
  };
  // Where the session is, as far as reconnecting cares.
  enum class State {
    kIdle,          // connected (or not) without a Welcome: a loss is an error, as for Client
    kConnected,     // a welcomed session: a loss starts an outage
    kShuttingDown,  // the daemon said SHUTTING_DOWN: its Goodbye or end of stream is the loss
    kReconnecting,  // lost: attempts are due (last_gap() is the outage)
    kEnded,         // SendEnd, ShutdownSend, Close or the session's Goodbye: a close is the end
    kGivenUp,       // attempts exhausted or refused for good: every call returns that error
  };

  enum class Replay {
    kOff,     // a new session starts from the samples given after it
    kWindow,  // the new session is sent the window of the next decision again (above)
  };

  // A policy with max_attempts 0 never reconnects (the Client's behaviour); it is checked by
  // Connect (ValidateReconnectPolicy).
  ReconnectingClient(ClientOptions options, ReconnectPolicy policy, Replay replay = Replay::kOff);

  // Client::Connect, after checking the policy; forgets every earlier outage. Reconnect attempts
  // use the same host, port and timeout.
  Status Connect(const std::string& host, uint16_t port, int timeout_ms);
  // Client::Hello. Reconnect attempts send the same Hello (with the token of ClientOptions when it
  // has none) within the same timeout.
  Status Hello(const v1::Hello& hello, int timeout_ms);
  const v1::Welcome& welcome() const { return client_.welcome(); }
  // Client::absent_streams of the current session (a reconnect's new session starts with none:
  // its daemon announces them again after its grace).
  const std::vector<v1::Stream>& absent_streams() const { return client_.absent_streams(); }

  // While reconnecting: the samples are dropped and counted in the Gap (with kWindow: kept for the
  // new session, and only those over the buffer's bound dropped and counted; OK is returned),
  // after one reconnect attempt if one is due. An error once the attempts are exhausted (kIoError
  // naming them and the last reason) or a reconnect was refused for good.
  Status SendSamples(const v1::Samples& samples);
  // While reconnecting: gives up reconnecting (there is no session to end); Read then returns
  // kClosed.
  Status SendEnd();
  Status Send(const v1::ClientMessage& message);
  Status SendBytes(const std::string& bytes) { return client_.SendBytes(bytes); }

  // Client::Read, but a lost connection is not returned: Read waits for the attempts that fall
  // within timeout_ms (kTimeout meanwhile; an attempt itself may take up to the Connect and Hello
  // timeouts), swallows the SHUTTING_DOWN Error and Goodbye of a stopping daemon (they are in
  // last_gap()), and returns kReconnected once the new session is open, or kIoError once
  // max_attempts have failed (then every call returns that error).
  StatusOr<ReadResult> Read(v1::ServerMessage* message, int timeout_ms);

  // Client::ShutdownSend; the session is ended (no reconnecting, also while reconnecting).
  void ShutdownSend();
  // Closes the connection and stops any reconnecting.
  void Close();
  bool connected() const { return client_.connected(); }
  bool tls() const { return client_.tls(); }
  State state() const { return state_; }
  // True between the loss of a connection and its reconnect (or giving up).
  bool reconnecting() const { return state_ == State::kReconnecting; }
  // The current or last outage; nullopt before the first.
  const std::optional<Gap>& last_gap() const { return gap_; }
  int reconnects() const { return reconnects_; }  // outages restored since Connect
  // kWindow: samples sent again to new sessions, and decisions they made again that Read skipped.
  uint64_t samples_resent() const { return samples_resent_; }
  uint64_t decisions_repeated() const { return decisions_repeated_; }
  const ReplayBuffer& replay_buffer() const { return replay_; }

 private:
  // A loss now is one to reconnect from: the policy is on and a welcomed session is not ended.
  bool MayReconnect() const;
  // The connection is lost: close it, start an outage, schedule the first attempt.
  void Lost(const std::string& reason);
  // One connect + hello attempt. OK both when it succeeded (kConnected) and when it failed with
  // attempts left (next_attempt_ set); an error when the attempts are exhausted or the daemon
  // refused for good (kGivenUp, the error kept in failed_).
  Status Attempt();
  // The samples of a message sent (or not) while the connection is lost.
  void CountDropped(const v1::ClientMessage& message);
  // kWindow, after a reconnect's Welcome: the replay buffer to the new session. False when that
  // failed (Lost is called).
  bool Resend();

  Client client_;
  ReconnectPolicy policy_;
  State state_ = State::kIdle;
  Status failed_;  // kGivenUp's error

  // What a reconnect repeats.
  std::string host_;
  uint16_t port_ = 0;
  int connect_timeout_ms_ = 0, hello_timeout_ms_ = 0;
  std::optional<v1::Hello> hello_;  // set by a successful Hello

  std::string shutdown_reason_;                 // kShuttingDown: the daemon's message
  std::optional<v1::Goodbye> pending_goodbye_;  // kShuttingDown: its Goodbye, for the Gap
  std::optional<double> last_decision_t_;       // of the current session
  // The outage.
  Backoff backoff_;
  Clock::time_point next_attempt_{};
  std::optional<Gap> gap_;
  // Reconnects Read has returned as kReconnected; one behind reconnects_ until it has.
  int reconnects_ = 0, reconnects_reported_ = 0;
  Replay replay_mode_;
  ReplayBuffer replay_;
  uint64_t dropped_at_loss_ = 0;  // replay_.dropped() when the outage began
  uint64_t samples_resent_ = 0, decisions_repeated_ = 0;
};

// True when a Read returned a message (as IsMessage of Client::ReadResult).
inline bool IsMessage(const StatusOr<ReconnectingClient::ReadResult>& r) {
  return r.ok() && *r == ReconnectingClient::ReadResult::kMessage;
}

}  // namespace sed
