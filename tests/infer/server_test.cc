#include "infer/server.h"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <thread>

#include "infer/client.h"
#include "infer/frame_codec.h"
#include "tests/infer/daemon_test_util.h"

namespace sed {
namespace {

using testing::AddSample;
using testing::FakeModel;
using testing::HelloMessage;

class ServerTest : public ::testing::Test {
 protected:
  void Start(ServerOptions options = {}) {
    options.port = 0;
    options.handle_signals = false;
    ASSERT_TRUE(Server::Create(options, FakeModel(), &server_).ok());
    thread_ = std::thread([this] { server_->Run(); });
  }
  void TearDown() override {
    if (server_) {
      server_->Stop();
      thread_.join();
    }
  }
  void Connect(Client* c, bool hello = true) {
    std::string error;
    ASSERT_TRUE(c->Connect("127.0.0.1", server_->port(), 2000, &error)) << error;
    if (hello) {
      ASSERT_TRUE(c->Hello(HelloMessage().hello(), 2000, &error)) << error;
    }
  }
  // Reads until a message satisfying pred arrives (true) or the connection ends / times out.
  template <typename Pred>
  static bool ReadUntil(Client* c, Pred pred, v1::ServerMessage* m, int timeout_ms = 3000) {
    std::string error;
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
    while (std::chrono::steady_clock::now() < deadline) {
      if (c->Read(m, 200, &error) == Client::ReadResult::kMessage) {
        if (pred(*m)) return true;
      } else if (!c->connected()) {
        return false;
      }
    }
    return false;
  }
  static bool ReadError(Client* c, v1::Error::Code code, v1::ServerMessage* m) {
    return ReadUntil(
        c, [code](const v1::ServerMessage& x) { return x.has_error() && x.error().code() == code; },
        m);
  }
  // Reads everything until the daemon closes; true when the stream ended with goodbye.
  static bool DrainToGoodbye(Client* c, int* decisions = nullptr) {
    v1::ServerMessage m;
    std::string error;
    bool goodbye = false;
    for (;;) {
      const auto r = c->Read(&m, 3000, &error);
      if (r != Client::ReadResult::kMessage) return goodbye;
      if (m.has_decision() && decisions) ++*decisions;
      if (m.has_goodbye()) goodbye = true;
    }
  }
  void Stream(Client* c, double t0, double t1) {
    std::string error;
    for (const auto& m : testing::RobotStream(t0, t1, 0.1))
      ASSERT_TRUE(c->Send(m, &error)) << error;
  }

  std::unique_ptr<Server> server_;
  std::thread thread_;
};

TEST_F(ServerTest, DecisionsOverLoopback) {
  Start();
  Client c;
  Connect(&c);
  EXPECT_EQ(c.welcome().model_id(), "fake-tau1-eta0.5");
  Stream(&c, 0, 5);
  std::string error;
  ASSERT_TRUE(c.SendEnd(&error));
  int decisions = 0;
  EXPECT_TRUE(DrainToGoodbye(&c, &decisions));
  EXPECT_EQ(decisions, 10 - 3 + 1);
}

TEST_F(ServerTest, OversizedFrameIsFatalOnlyForItsSession) {
  Start();
  Client good, bad;
  Connect(&good);
  Connect(&bad);
  std::string header, error;
  AppendVarint32(kMaxFrameBytes + 1, &header);
  ASSERT_TRUE(bad.SendBytes(header, &error));
  v1::ServerMessage m;
  ASSERT_TRUE(ReadError(&bad, v1::Error::BAD_FRAME, &m));
  EXPECT_TRUE(m.error().fatal());
  EXPECT_NE(m.error().message().find("exceeds the maximum"), std::string::npos);
  EXPECT_TRUE(DrainToGoodbye(&bad));
  Stream(&good, 0, 3);
  ASSERT_TRUE(good.SendEnd(&error));
  int decisions = 0;
  EXPECT_TRUE(DrainToGoodbye(&good, &decisions));
  EXPECT_EQ(decisions, 6 - 3 + 1);
}

TEST_F(ServerTest, FrameNearTheLimitIsServed) {
  Start();
  Client c;
  Connect(&c);
  v1::ClientMessage m;
  int n = 0;
  while (m.ByteSizeLong() < kMaxFrameBytes - 100) {
    AddSample(m.mutable_samples(), v1::STREAM_ROBOT, 0.01 * n++);
  }
  std::string error;
  ASSERT_TRUE(c.Send(m, &error)) << error;
  ASSERT_TRUE(c.SendEnd(&error));
  int decisions = 0;
  EXPECT_TRUE(DrainToGoodbye(&c, &decisions));
  const int blocks = static_cast<int>(BlockIndexOf(0.01 * (n - 1))) + 1;
  EXPECT_EQ(decisions, blocks - 3 + 1);
}

TEST_F(ServerTest, MalformedLengthIsFatal) {
  Start();
  Client c;
  Connect(&c);
  std::string error;
  ASSERT_TRUE(c.SendBytes(std::string("\xff\xff\xff\xff\xff\xff", 6), &error));
  v1::ServerMessage m;
  ASSERT_TRUE(ReadError(&c, v1::Error::BAD_FRAME, &m));
  EXPECT_NE(m.error().message().find("not a varint32"), std::string::npos) << m.error().message();
}

TEST_F(ServerTest, TruncatedFrameAtEndOfStream) {
  Start();
  Client c;
  Connect(&c);
  std::string frame, error;
  v1::ClientMessage samples;
  AddSample(samples.mutable_samples(), v1::STREAM_ROBOT, 0.1);
  ASSERT_TRUE(AppendFrame(samples, &frame));
  ASSERT_TRUE(c.SendBytes(frame.substr(0, frame.size() - 3), &error));
  c.ShutdownSend();
  v1::ServerMessage m;
  ASSERT_TRUE(ReadError(&c, v1::Error::BAD_FRAME, &m));
  EXPECT_NE(m.error().message().find("ended inside a frame"), std::string::npos);
  EXPECT_TRUE(DrainToGoodbye(&c));
}

TEST_F(ServerTest, InvalidProtobufIsNotFatal) {
  Start();
  Client c;
  Connect(&c);
  std::string error;
  ASSERT_TRUE(c.SendBytes(std::string("\x03\xff\xff\xff", 4), &error));
  v1::ServerMessage m;
  ASSERT_TRUE(ReadError(&c, v1::Error::BAD_FRAME, &m));
  EXPECT_FALSE(m.error().fatal());
  Stream(&c, 0, 2);
  ASSERT_TRUE(c.SendEnd(&error));
  int decisions = 0;
  EXPECT_TRUE(DrainToGoodbye(&c, &decisions));
  EXPECT_EQ(decisions, 2);
}

TEST_F(ServerTest, MaxSessionsIsCrossed) {
  ServerOptions o;
  o.max_sessions = 2;
  Start(o);
  Client a, b, c;
  Connect(&a);
  Connect(&b);
  Connect(&c, /*hello=*/false);
  v1::ServerMessage m;
  ASSERT_TRUE(ReadError(&c, v1::Error::RESOURCE_EXHAUSTED, &m));
  EXPECT_TRUE(m.error().fatal());
  EXPECT_NE(m.error().message().find("at most 2 sessions"), std::string::npos);
  a.Close();
  // Once a is gone, a new session is accepted.
  for (int i = 0; i < 50 && server_->sessions() > 1; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  Client d;
  Connect(&d);
}

// Opens a session from source address `from` (any 127.x.y.z is loopback on Linux) without
// sed::Client, which does not bind; returns the first reply to Hello.
v1::ServerMessage HelloFrom(const std::string& from, uint16_t port) {
  namespace asio = boost::asio;
  asio::io_context io;
  asio::ip::tcp::socket s(io);
  s.open(asio::ip::tcp::v4());
  s.bind({asio::ip::make_address(from), 0});
  s.connect({asio::ip::make_address("127.0.0.1"), port});
  std::string frame;
  EXPECT_TRUE(AppendFrame(HelloMessage(), &frame));
  asio::write(s, asio::buffer(frame));
  std::vector<uint8_t> in;
  v1::ServerMessage reply;
  for (;;) {
    uint8_t chunk[4096];
    boost::system::error_code ec;
    const size_t n = s.read_some(asio::buffer(chunk), ec);
    if (ec) break;
    in.insert(in.end(), chunk, chunk + n);
    Frame f;
    std::string error;
    if (DecodeFrame(in.data(), in.data() + in.size(), &f, &error) == DecodeResult::kGood) {
      EXPECT_TRUE(reply.ParseFromArray(f.payload, static_cast<int>(f.size)));
      break;
    }
  }
  return reply;
}

TEST_F(ServerTest, MaxSessionsPerPeerIsCrossed) {
  ServerOptions o;
  o.max_sessions_per_peer = 2;
  Start(o);
  Client a, b, c;
  Connect(&a);
  Connect(&b);
  Connect(&c, /*hello=*/false);
  v1::ServerMessage m;
  ASSERT_TRUE(ReadError(&c, v1::Error::RESOURCE_EXHAUSTED, &m));
  EXPECT_TRUE(m.error().fatal());
  EXPECT_NE(m.error().message().find("at most 2 sessions from one address"), std::string::npos)
      << m.error().message();
  EXPECT_NE(m.error().message().find("127.0.0.1"), std::string::npos) << m.error().message();
  EXPECT_TRUE(DrainToGoodbye(&c));
  // Another address is not affected by 127.0.0.1's sessions.
  EXPECT_TRUE(HelloFrom("127.0.0.2", server_->port()).has_welcome());
  // Once a is gone, 127.0.0.1 gets a session again.
  a.Close();
  c.Close();
  for (int i = 0; i < 50 && server_->sessions() > 1; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  Client d;
  Connect(&d);
}

TEST_F(ServerTest, AuthTokenIsRequiredAndReloaded) {
  const std::string dir = std::string(SED_BINARY_DIR) + "/test_tmp/server_token";
  std::filesystem::create_directories(dir);
  const std::string file = dir + "/token";
  auto write = [&](const std::string& text) {
    std::ofstream(file, std::ios::trunc) << text;
    ::chmod(file.c_str(), 0600);
  };
  write("first-token\n");
  ServerOptions o;
  o.auth_token_file = file;
  o.connection.session.auth_token = "first-token";
  Start(o);
  std::string error;
  {
    Client none;
    ASSERT_TRUE(none.Connect("127.0.0.1", server_->port(), 2000, &error)) << error;
    EXPECT_FALSE(none.Hello(HelloMessage().hello(), 2000, &error));
    EXPECT_NE(error.find("UNAUTHENTICATED"), std::string::npos) << error;
  }
  ClientOptions first;
  first.auth_token = "first-token";
  Client before(first);
  Connect(&before);
  // SIGHUP's token reload: the new token is needed for new sessions; the old one is refused.
  write("second-token\n");
  ASSERT_TRUE(server_->ReloadAuthToken().ok());
  {
    Client old(first);
    ASSERT_TRUE(old.Connect("127.0.0.1", server_->port(), 2000, &error)) << error;
    EXPECT_FALSE(old.Hello(HelloMessage().hello(), 2000, &error));
    EXPECT_NE(error.find("UNAUTHENTICATED"), std::string::npos) << error;
  }
  ClientOptions second;
  second.auth_token = "second-token";
  Client after(second);
  Connect(&after);
  // An empty file keeps the current token.
  write("");
  EXPECT_FALSE(server_->ReloadAuthToken().ok());
  Client still(second);
  Connect(&still);
  // The session opened before the reload goes on.
  Stream(&before, 0, 2);
  ASSERT_TRUE(before.SendEnd(&error));
  int decisions = 0;
  EXPECT_TRUE(DrainToGoodbye(&before, &decisions));
  EXPECT_EQ(decisions, 2);
}

TEST_F(ServerTest, IdleTimeoutIsCrossed) {
  ServerOptions o;
  o.connection.session.idle_timeout_ms = 200;
  Start(o);
  Client busy, idle;
  Connect(&busy);
  Connect(&idle);
  const auto start = std::chrono::steady_clock::now();
  v1::ServerMessage m;
  std::string error;
  // busy keeps talking faster than the timeout and stays.
  for (int i = 0; i < 6; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    v1::Samples s;
    AddSample(&s, v1::STREAM_ROBOT, 0.1 * i);
    ASSERT_TRUE(busy.SendSamples(s, &error));
  }
  ASSERT_TRUE(ReadError(&idle, v1::Error::RESOURCE_EXHAUSTED, &m));
  EXPECT_NE(m.error().message().find("idle timeout"), std::string::npos);
  EXPECT_GE(std::chrono::steady_clock::now() - start, std::chrono::milliseconds(200));
  EXPECT_TRUE(DrainToGoodbye(&idle));
  ASSERT_TRUE(busy.SendEnd(&error));
  EXPECT_TRUE(DrainToGoodbye(&busy));
}

TEST_F(ServerTest, SlowReaderIsPausedThenClosed) {
  ServerOptions o;
  o.connection.session.max_queued_messages = 4;
  o.connection.slow_reader_timeout_ms = 300;
  o.connection.socket_send_buffer_bytes = 4096;
  Start(o);
  Client slow, other;
  Connect(&slow);
  Connect(&other);
  std::string error;
  // Each message jumps almost the largest gap: ~1200 decisions, never read.
  bool send_failed = false;
  for (int i = 0; i < 200 && !send_failed; ++i) {
    v1::Samples s;
    AddSample(&s, v1::STREAM_ROBOT, 599.0 * i);
    send_failed = !slow.SendSamples(s, &error);
    if (server_->sessions() < 2) break;
  }
  for (int i = 0; i < 100 && server_->sessions() > 1; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_EQ(server_->sessions(), 1u);  // the slow reader is gone, the other stays
  Stream(&other, 0, 2);
  ASSERT_TRUE(other.SendEnd(&error));
  int decisions = 0;
  EXPECT_TRUE(DrainToGoodbye(&other, &decisions));
  EXPECT_EQ(decisions, 2);
}

TEST_F(ServerTest, StopSendsShuttingDownAndGoodbye) {
  Start();
  Client c;
  Connect(&c);
  Stream(&c, 0, 2);
  int decisions = 0;
  v1::ServerMessage m;
  ASSERT_TRUE(ReadUntil(
      &c, [](const v1::ServerMessage& x) { return x.has_decision(); }, &m));
  server_->Stop();
  ASSERT_TRUE(ReadError(&c, v1::Error::SHUTTING_DOWN, &m));
  EXPECT_TRUE(DrainToGoodbye(&c, &decisions));
  thread_.join();
  server_.reset();
  Client late;
  std::string error;
  EXPECT_FALSE(late.Connect("127.0.0.1", 1, 500, &error));
}

TEST_F(ServerTest, StopGivesUpAfterTheGracePeriod) {
  ServerOptions o;
  o.connection.session.max_queued_messages = 1 << 20;  // never paused: the writes just pile up
  o.connection.slow_reader_timeout_ms = 60'000;
  o.connection.socket_send_buffer_bytes = 4096;
  Start(o);
  Client stuck;
  Connect(&stuck);
  std::string error;
  for (int i = 0; i < 30; ++i) {  // ~36000 decisions the client never reads
    v1::Samples s;
    AddSample(&s, v1::STREAM_ROBOT, 599.0 * i);
    ASSERT_TRUE(stuck.SendSamples(s, &error)) << error;
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  const auto start = std::chrono::steady_clock::now();
  server_->Stop();
  thread_.join();
  const auto took = std::chrono::steady_clock::now() - start;
  server_.reset();
  EXPECT_GE(took, std::chrono::milliseconds(kShutdownGraceMs - 100));
  EXPECT_LT(took, std::chrono::milliseconds(kShutdownGraceMs + 2000));
}

TEST_F(ServerTest, ReloadKeepsTheOldModelOnFailure) {
  ServerOptions o;
  o.model_path = "model.pt";
  bool fail = true;
  o.loader = [&fail](const std::string&) -> StatusOr<std::shared_ptr<const ServedModel>> {
    if (fail) return Status::InvalidArgument("model.pt: not a TorchScript file");
    return FakeModel(2.0, 1.0, "fake-tau2-eta1");
  };
  Start(o);
  Client before;
  Connect(&before);
  EXPECT_FALSE(server_->Reload().ok());
  EXPECT_EQ(server_->model()->id, "fake-tau1-eta0.5");
  fail = false;
  ASSERT_TRUE(server_->Reload().ok());
  Client after;
  Connect(&after);
  EXPECT_EQ(after.welcome().model_id(), "fake-tau2-eta1");
  // The session opened before keeps its model and window (3 blocks).
  Stream(&before, 0, 2);
  std::string error;
  ASSERT_TRUE(before.SendEnd(&error));
  int decisions = 0;
  EXPECT_TRUE(DrainToGoodbye(&before, &decisions));
  EXPECT_EQ(decisions, 2);
}

}  // namespace
}  // namespace sed
