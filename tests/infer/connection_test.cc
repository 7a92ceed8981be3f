#include "sedmon/connection.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <boost/asio/ssl.hpp>
#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include "sedmon/frame_codec.h"
#include "tests/infer/daemon_test_util.h"

// A Connection driven in the test's own io_context over a connected pair of loopback sockets (no
// other process), with a fake clock: timeouts of 10 or 30 s are crossed by moving the clock, not by
// waiting. The robot's end is read only when a test says so (Pump), which is how a client that
// does not read its decisions is made.

namespace sed {
namespace {

namespace asio = boost::asio;
using asio::ip::tcp;
using testing::AddSample;
using testing::FakeModel;
using testing::HelloMessage;

class ConnectionTest : public ::testing::Test {
 protected:
  // robot_receive_buffer > 0: SO_RCVBUF of the robot's end (small: the daemon's writes block soon).
  void Open(ConnectionOptions options = {}, int robot_receive_buffer = 0) {
    tcp::acceptor acceptor(io_, {asio::ip::address_v4::loopback(), 0});
    robot_.open(tcp::v4());
    if (robot_receive_buffer > 0) {
      robot_.set_option(asio::socket_base::receive_buffer_size(robot_receive_buffer));
    }
    robot_.connect(acceptor.local_endpoint());
    tcp::socket daemon_end(asio::make_strand(io_));  // as Server's acceptor makes it
    acceptor.accept(daemon_end);
    options.now_us = [this] { return now_us_; };
    options.timer_poll_ms = 1;
    // Blocks close as soon as the clock passes them: the decision counts below are about the
    // connection, not about the session's lateness (tests/infer/session_test.cc).
    options.session.lateness_seconds = 0;
    options.counters = counters_;
    options.on_state = [this](ConnectionState to, size_t queued) {
      states_.push_back(to);
      queued_at_.push_back(queued);
    };
    max_queued_ = options.session.max_queued_messages;
    const auto model = FakeModel();
    conn_ = std::make_shared<Connection>(
        std::move(daemon_end), /*id=*/1, [model] { return model; }, options,
        [this](uint64_t) { closed_ = true; });
    conn_->Start();
    io_.poll();  // Start's handler: the connection's clock starts now
  }
  void TearDown() override {
    if (conn_ && !closed_) {
      conn_->Stop();
      RunUntil([&] { return closed_; });
    }
  }

  void Advance(int64_t ms) { now_us_ += ms * 1000; }

  void SendBytes(const std::string& bytes) { asio::write(robot_, asio::buffer(bytes)); }
  void Send(const v1::ClientMessage& m) {
    std::string frame;
    ASSERT_TRUE(AppendFrame(m, &frame));
    SendBytes(frame);
  }
  // A samples message whose one robot sample jumps ~600 s: ~1200 decisions, far over the queue.
  static v1::ClientMessage BigJump(int i) {
    v1::ClientMessage m;
    AddSample(m.mutable_samples(), v1::STREAM_ROBOT, 599.0 * i);
    return m;
  }

  // Reads what the robot's end has now (never blocks); sets robot_eof_ at the end of stream.
  void Pump() {
    robot_.non_blocking(true);
    for (;;) {
      boost::system::error_code ec;
      const size_t n = robot_.read_some(asio::buffer(reader_.Prepare(4096), 4096), ec);
      if (ec == asio::error::would_block) break;
      if (ec) {
        robot_eof_ = true;
        break;
      }
      reader_.Commit(n);
      Frame f;
      std::string error;
      DecodeResult r;
      while ((r = reader_.Next(&f, &error)) == DecodeResult::kGood) {
        v1::ServerMessage m;
        ASSERT_TRUE(m.ParseFromArray(f.payload, static_cast<int>(f.size)));
        received_.push_back(m);
      }
      ASSERT_NE(r, DecodeResult::kBad) << error;
      reader_.Compact();
    }
    robot_.non_blocking(false);
  }

  // Runs the connection's handlers (and, if pump, reads the robot's end) until pred() or 5 s of
  // real time (a failure, not a timeout being tested: the clock of the timeouts is now_us_).
  template <typename Pred>
  bool RunUntil(Pred pred, bool pump = true) {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    while (std::chrono::steady_clock::now() < deadline) {
      io_.restart();
      io_.run_for(std::chrono::milliseconds(2));
      if (pump) Pump();
      if (pred()) return true;
    }
    return false;
  }
  // Runs the handlers for a while without reading the robot's end: what happens on its own.
  void RunIdle(int real_ms = 30) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(real_ms);
    while (std::chrono::steady_clock::now() < until) {
      io_.restart();
      io_.run_for(std::chrono::milliseconds(2));
    }
  }

  bool Received(bool (v1::ServerMessage::*has)() const) const {
    return std::any_of(received_.begin(), received_.end(),
                       [has](const v1::ServerMessage& m) { return (m.*has)(); });
  }
  int Count(bool (v1::ServerMessage::*has)() const) const {
    return static_cast<int>(
        std::count_if(received_.begin(), received_.end(),
                      [has](const v1::ServerMessage& m) { return (m.*has)(); }));
  }
  const v1::ServerMessage* FirstError() const {
    for (const auto& m : received_) {
      if (m.has_error()) return &m;
    }
    return nullptr;
  }
  void Welcome() {
    Send(HelloMessage());
    ASSERT_TRUE(RunUntil([&] { return Received(&v1::ServerMessage::has_welcome); }));
    ASSERT_EQ(conn_->state(), ConnectionState::kReading);
  }

  asio::io_context io_;
  tcp::socket robot_{io_};
  int64_t now_us_ = 1'000'000'000;
  std::shared_ptr<ConnectionCounters> counters_ = std::make_shared<ConnectionCounters>();
  std::shared_ptr<Connection> conn_;
  bool closed_ = false;
  std::vector<ConnectionState> states_;
  std::vector<size_t> queued_at_;
  size_t max_queued_ = 0;
  FrameReader reader_;
  std::vector<v1::ServerMessage> received_;
  bool robot_eof_ = false;
};

TEST_F(ConnectionTest, IdleTimeoutFiresWhenTheFakeClockPassesIt) {
  ConnectionOptions o;
  o.session.idle_timeout_ms = 30'000;
  Open(o);
  Welcome();
  Advance(29'000);
  RunIdle();
  EXPECT_EQ(conn_->state(), ConnectionState::kReading);
  // Data resets the count: 20 s after it, 49 s after the hello, the session is still open.
  v1::ClientMessage samples;
  AddSample(samples.mutable_samples(), v1::STREAM_ROBOT, 0.1);
  Send(samples);
  ASSERT_TRUE(RunUntil([&] { return counters_->samples_received == 1; }));
  Advance(20'000);
  RunIdle();
  EXPECT_EQ(conn_->state(), ConnectionState::kReading);
  EXPECT_EQ(counters_->idle_timeouts, 0u);
  Advance(10'001);
  ASSERT_TRUE(RunUntil([&] { return closed_ && robot_eof_; }));
  const v1::ServerMessage* error = FirstError();
  ASSERT_NE(error, nullptr);
  EXPECT_EQ(error->error().code(), v1::Error::RESOURCE_EXHAUSTED);
  EXPECT_TRUE(error->error().fatal());
  EXPECT_NE(error->error().message().find("idle timeout"), std::string::npos);
  EXPECT_TRUE(received_.back().has_goodbye());
  EXPECT_EQ(counters_->idle_timeouts, 1u);
  EXPECT_EQ(states_,
            (std::vector<ConnectionState>{ConnectionState::kReading, ConnectionState::kDraining,
                                          ConnectionState::kClosed}));
}

// Heartbeats are activity: a robot with nothing to send for three idle timeouts keeps its session
// by sending one every third of it, and gets no reply to them; silence then ends it as before.
TEST_F(ConnectionTest, HeartbeatsKeepAnIdleSessionOpenWithoutReplies) {
  ConnectionOptions o;
  o.session.idle_timeout_ms = 30'000;
  Open(o);
  Welcome();
  const size_t before = received_.size();
  v1::ClientMessage heartbeat;
  heartbeat.mutable_heartbeat();
  for (int i = 0; i < 9; ++i) {
    Advance(10'000);
    RunIdle();
    ASSERT_EQ(conn_->state(), ConnectionState::kReading) << "after " << i << " heartbeats";
    const uint64_t in = counters_->bytes_in;
    Send(heartbeat);
    ASSERT_TRUE(RunUntil([&] { return counters_->bytes_in > in; }));
  }
  EXPECT_EQ(counters_->idle_timeouts, 0u);
  EXPECT_EQ(received_.size(), before);  // no error, no reply
  Advance(30'001);
  ASSERT_TRUE(RunUntil([&] { return closed_ && robot_eof_; }));
  EXPECT_EQ(counters_->idle_timeouts, 1u);
}

// Slow-loris: every byte restarts the idle timeout, so a frame trickled a byte at a time would hold
// the session for ever. Each frame has frame_timeout_ms from its first byte to be whole: a frame
// finished inside it is served (and the next frame starts its own count); one that is not closes
// the session with RESOURCE_EXHAUSTED, though bytes kept coming.
TEST_F(ConnectionTest, FrameTimeoutClosesATrickleThatNeverFinishesAFrame) {
  ConnectionOptions o;
  o.session.idle_timeout_ms = 30'000;
  o.frame_timeout_ms = 10'000;
  Open(o);
  Welcome();
  v1::ClientMessage samples;
  AddSample(samples.mutable_samples(), v1::STREAM_ROBOT, 0.1);
  std::string frame;
  ASSERT_TRUE(AppendFrame(samples, &frame));
  ASSERT_GE(frame.size(), 4u);
  const auto trickle = [&](size_t from, size_t to) {  // bytes [from, to), 0.999 s of clock apart
    for (size_t i = from; i < to; ++i) {
      const uint64_t in = counters_->bytes_in;
      SendBytes(frame.substr(i, 1));
      ASSERT_TRUE(RunUntil([&] { return counters_->bytes_in > in; }));
      Advance(999);
      RunIdle(5);
    }
  };
  // The first frame: two bytes, 7.5 s of nothing, the rest: whole 9.5 s after it began, served.
  trickle(0, 2);
  Advance(7'500);
  RunIdle();
  ASSERT_EQ(conn_->state(), ConnectionState::kReading);
  SendBytes(frame.substr(2));
  ASSERT_TRUE(RunUntil([&] { return counters_->samples_received == 1; }));
  // The second: a byte a second, each inside the idle timeout, never the whole frame.
  v1::ClientMessage next;
  AddSample(next.mutable_samples(), v1::STREAM_ROBOT, 0.2);
  frame.clear();
  ASSERT_TRUE(AppendFrame(next, &frame));
  ASSERT_GE(frame.size(), 12u);
  trickle(0, 10);  // 10 bytes, the clock 9.99 s on: the idle timeout restarted ten times
  EXPECT_EQ(conn_->state(), ConnectionState::kReading);
  const uint64_t in = counters_->bytes_in;
  SendBytes(frame.substr(10, 1));
  ASSERT_TRUE(RunUntil([&] { return counters_->bytes_in > in; }));
  Advance(10);  // 10 s after its first byte
  ASSERT_TRUE(RunUntil([&] { return closed_ && robot_eof_; }));
  const v1::ServerMessage* error = FirstError();
  ASSERT_NE(error, nullptr);
  EXPECT_EQ(error->error().code(), v1::Error::RESOURCE_EXHAUSTED);
  EXPECT_TRUE(error->error().fatal());
  EXPECT_NE(error->error().message().find("frame timeout 10000 ms"), std::string::npos)
      << error->error().message();
  EXPECT_NE(error->error().message().find("(11 bytes of it received"), std::string::npos)
      << error->error().message();
  EXPECT_TRUE(received_.back().has_goodbye());
  EXPECT_EQ(counters_->frame_timeouts, 1u);
  EXPECT_EQ(counters_->idle_timeouts, 0u);
  EXPECT_EQ(counters_->samples_received, 1u);
}

TEST_F(ConnectionTest, BackpressurePausesAtTheBoundAndResumesAtHalf) {
  ConnectionOptions o;
  o.session.max_queued_messages = 8;
  o.socket_send_buffer_bytes = 4096;
  Open(o, /*robot_receive_buffer=*/4096);
  Welcome();
  for (int i = 1; i <= 4; ++i) Send(BigJump(i));
  ASSERT_TRUE(RunUntil([&] { return conn_->state() == ConnectionState::kPaused; },
                       /*pump=*/false));
  // Paused: the frames behind the one that filled the queue wait in the socket, unread.
  RunIdle();
  EXPECT_EQ(conn_->state(), ConnectionState::kPaused);
  EXPECT_LT(counters_->frames, 5u);
  // The robot reads: the connection resumes, and every frame is served in the end.
  v1::ClientMessage end;
  end.mutable_end();
  Send(end);
  ASSERT_TRUE(RunUntil([&] { return robot_eof_; }));
  EXPECT_EQ(counters_->frames, 6u);
  ASSERT_TRUE(received_.back().has_goodbye());
  EXPECT_EQ(received_.back().goodbye().decisions_sent(),
            static_cast<uint64_t>(Count(&v1::ServerMessage::has_decision)));
  EXPECT_GT(Count(&v1::ServerMessage::has_decision), 3 * 1000);  // 3 jumps after the first
  EXPECT_GE(counters_->backpressure, 1u);
  EXPECT_EQ(counters_->slow_readers, 0u);
  // Every pause happened at the bound, every resumption at half of it or less.
  int resumed = 0;
  for (size_t i = 1; i < states_.size(); ++i) {
    if (states_[i] == ConnectionState::kPaused) {
      EXPECT_GE(queued_at_[i], max_queued_) << i;
    }
    if (states_[i] == ConnectionState::kReading && states_[i - 1] == ConnectionState::kPaused) {
      EXPECT_LE(queued_at_[i], max_queued_ / 2) << i;
      ++resumed;
    }
  }
  EXPECT_GE(resumed, 1);
}

TEST_F(ConnectionTest, SlowReaderIsClosedAfterTheStallTimeout) {
  ConnectionOptions o;
  o.session.max_queued_messages = 8;
  o.socket_send_buffer_bytes = 4096;
  o.slow_reader_timeout_ms = 10'000;
  Open(o, /*robot_receive_buffer=*/4096);
  Welcome();
  for (int i = 1; i <= 3; ++i) Send(BigJump(i));
  ASSERT_TRUE(RunUntil([&] { return conn_->state() == ConnectionState::kPaused; },
                       /*pump=*/false));
  Advance(9'999);
  RunIdle();
  EXPECT_EQ(conn_->state(), ConnectionState::kPaused);
  Advance(2);
  ASSERT_TRUE(RunUntil([&] { return closed_; }, /*pump=*/false));
  EXPECT_EQ(counters_->slow_readers, 1u);
  EXPECT_GT(counters_->unsent, 0u);  // closed at once, with its queue
  EXPECT_EQ(states_.back(), ConnectionState::kClosed);
  EXPECT_EQ(states_[states_.size() - 2], ConnectionState::kPaused);  // not drained first
}

TEST_F(ConnectionTest, FatalErrorDrainsTheQueueThenCloses) {
  Open();
  Welcome();
  // Decisions, then a length over the frame limit, in one write: the decisions go out first.
  std::string bytes;
  for (const auto& m : testing::RobotStream(0, 3, 0.1)) ASSERT_TRUE(AppendFrame(m, &bytes));
  const size_t bad_at = [&] {
    std::string hello;
    EXPECT_TRUE(AppendFrame(HelloMessage(), &hello));
    return hello.size() + bytes.size();
  }();
  AppendVarint32(kMaxFrameBytes + 1, &bytes);
  SendBytes(bytes);
  ASSERT_TRUE(RunUntil([&] { return robot_eof_; }));
  ASSERT_GE(received_.size(), 3u);
  EXPECT_EQ(Count(&v1::ServerMessage::has_decision), 5 - 3 + 1);  // blocks 0-4 closed, 5 open
  const v1::ServerMessage& error = received_[received_.size() - 2];
  ASSERT_TRUE(error.has_error());
  EXPECT_EQ(error.error().code(), v1::Error::BAD_FRAME);
  EXPECT_TRUE(error.error().fatal());
  EXPECT_NE(error.error().message().find("frame at stream byte " + std::to_string(bad_at)),
            std::string::npos)
      << error.error().message();
  EXPECT_TRUE(received_.back().has_goodbye());
  EXPECT_EQ(counters_->unsent, 0u);
  EXPECT_EQ(states_,
            (std::vector<ConnectionState>{ConnectionState::kReading, ConnectionState::kDraining,
                                          ConnectionState::kClosed}));
}

TEST_F(ConnectionTest, EndOfStreamInsideAFrameIsFatalWithItsOffset) {
  Open();
  Welcome();
  std::string frame;
  ASSERT_TRUE(AppendFrame(testing::RobotStream(0, 0.1, 0.1)[0], &frame));
  SendBytes(frame.substr(0, frame.size() - 2));
  robot_.shutdown(tcp::socket::shutdown_send);
  ASSERT_TRUE(RunUntil([&] { return robot_eof_; }));
  const v1::ServerMessage* error = FirstError();
  ASSERT_NE(error, nullptr);
  EXPECT_EQ(error->error().code(), v1::Error::BAD_FRAME);
  EXPECT_NE(error->error().message().find("ended inside a frame (" +
                                          std::to_string(frame.size() - 2) + " bytes"),
            std::string::npos)
      << error->error().message();
  EXPECT_TRUE(received_.back().has_goodbye());
}

TEST_F(ConnectionTest, StopSendsShuttingDownAndGoodbye) {
  Open();
  Welcome();
  for (const auto& m : testing::RobotStream(0, 2, 0.1)) Send(m);
  ASSERT_TRUE(RunUntil([&] { return Count(&v1::ServerMessage::has_decision) == 1; }));  // block 2
  conn_->Stop();
  ASSERT_TRUE(RunUntil([&] { return robot_eof_; }));
  EXPECT_TRUE(closed_);
  ASSERT_GE(received_.size(), 2u);
  const v1::ServerMessage& error = received_[received_.size() - 2];
  ASSERT_TRUE(error.has_error());
  EXPECT_EQ(error.error().code(), v1::Error::SHUTTING_DOWN);
  EXPECT_TRUE(error.error().fatal());
  ASSERT_TRUE(received_.back().has_goodbye());
  EXPECT_EQ(received_.back().goodbye().reason(), "shutting down");
  EXPECT_EQ(received_.back().goodbye().decisions_sent(), 1u);  // open blocks are not closed
  EXPECT_EQ(counters_->decisions, 1u);
  EXPECT_EQ(states_.back(), ConnectionState::kClosed);
}

TEST_F(ConnectionTest, TlsHandshakeTimesOutOnItsOwnTimer) {
  ConnectionOptions o;
  // No certificate is needed: the robot never says ClientHello, so the handshake never gets far.
  o.tls = std::make_shared<asio::ssl::context>(asio::ssl::context::tls_server);
  o.tls_handshake_timeout_ms = 10'000;
  o.session.idle_timeout_ms = 1'000;  // shorter than the handshake's: it must not be the one
  Open(o);
  Advance(9'999);
  RunIdle();
  EXPECT_EQ(conn_->state(), ConnectionState::kHandshake);
  EXPECT_FALSE(closed_);
  Advance(2);
  ASSERT_TRUE(RunUntil([&] { return closed_ && robot_eof_; }));
  EXPECT_TRUE(received_.empty());  // no session to say anything
  EXPECT_EQ(counters_->tls_handshake_failures, 1u);
  EXPECT_EQ(counters_->idle_timeouts, 0u);
  EXPECT_EQ(states_, std::vector<ConnectionState>{ConnectionState::kClosed});
}

}  // namespace
}  // namespace sed
