#include "sedmon/server.h"

#include <gtest/gtest.h>
#include <sys/stat.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <thread>

#include "sedmon/client.h"
#include "sedmon/frame_codec.h"
#include "sedmon/tls_context.h"
#include "tests/infer/daemon_test_util.h"
#include "tests/status_testing.h"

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
    ASSERT_OK(c->Connect("127.0.0.1", server_->port(), 2000));
    if (hello) {
      ASSERT_OK(c->Hello(HelloMessage().hello(), 2000));
    }
  }
  // Reads until a message satisfying pred arrives (true) or the connection ends / times out.
  template <typename Pred>
  static bool ReadUntil(Client* c, Pred pred, v1::ServerMessage* m, int timeout_ms = 3000) {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
    while (std::chrono::steady_clock::now() < deadline) {
      if (IsMessage(c->Read(m, 200))) {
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
    bool goodbye = false;
    for (;;) {
      if (!IsMessage(c->Read(&m, 3000))) return goodbye;
      if (m.has_decision() && decisions) ++*decisions;
      if (m.has_goodbye()) goodbye = true;
    }
  }
  // Waits (on the server's counters, not the clock) until pred(Stats()); false after 5 s.
  template <typename Pred>
  bool WaitForStats(Pred pred) {
    for (int i = 0; i < 500; ++i) {
      if (pred(server_->Stats())) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return pred(server_->Stats());
  }
  // Connects c as an observer of every session; *m is its Welcome.
  void ConnectObserver(Client* c, v1::ServerMessage* m) {
    ASSERT_OK(c->Connect("127.0.0.1", server_->port(), 2000));
    v1::ClientMessage observe;
    observe.mutable_observe()->set_protocol_version(1);
    ASSERT_OK(c->Send(observe));
    ASSERT_TRUE(ReadUntil(
        c, [](const v1::ServerMessage& x) { return x.has_welcome(); }, m));
  }
  // Starts the server with o and --proxy-protocol-from `balancers`.
  void StartBehind(const std::string& balancers, ServerOptions o = {}) {
    auto ranges = ParseAddressRanges(balancers);
    ASSERT_OK(ranges.status());
    o.proxy_protocol_from = *ranges;
    Start(o);
  }
  void Stream(Client* c, double t0, double t1) {
    for (const auto& m : testing::RobotStream(t0, t1, 0.1)) ASSERT_OK(c->Send(m));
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
  ASSERT_OK(c.SendEnd());
  int decisions = 0;
  EXPECT_TRUE(DrainToGoodbye(&c, &decisions));
  EXPECT_EQ(decisions, 10 - 3 + 1);
  // The counters say the same without the log (the connection has closed once Goodbye is read
  // to the end of the stream).
  ASSERT_TRUE(WaitForStats([](const ServerStats& s) { return s.sessions_open == 0; }));
  const ServerStats s = server_->Stats();
  EXPECT_EQ(s.sessions_total, 1u);
  EXPECT_EQ(s.sessions_rejected, 0u);
  EXPECT_EQ(s.frames, 1u + 50 + 1);  // hello, 50 samples messages, end
  EXPECT_EQ(s.samples_received, 50u);
  EXPECT_EQ(s.samples_rejected, 0u);
  EXPECT_EQ(s.samples_late, 0u);
  EXPECT_EQ(s.decisions, 8u);
  EXPECT_EQ(s.errors, 0u);
  EXPECT_GT(s.bytes_in, 50u * 10);
  EXPECT_GT(s.bytes_out, 8u * 10);
  EXPECT_EQ(s.unsent, 0u);
}

// Late samples are counted in the daemon's counters beside the rest, read through Stats(): the
// same number the session's Goodbye gives, none of them an error.
// A stream the model reads and the robot never sends: the client reads a StreamNotice like a
// decision, keeps the absent streams (absent_streams), and the counters and /metrics count it.
TEST_F(ServerTest, AnAbsentStreamIsNoticedByTheClientAndCounted) {
  ServerOptions o;
  o.connection.session.stream_grace_seconds = 1.0;
  Start(o);
  Client c;
  Connect(&c);
  EXPECT_DOUBLE_EQ(c.welcome().stream_grace_s(), 1.0);
  EXPECT_TRUE(c.absent_streams().empty());
  Stream(&c, 0, 3);  // robot only
  std::vector<v1::StreamNotice> notices;
  int decisions = 0;
  v1::ServerMessage m;
  while (notices.size() < 3 && IsMessage(c.Read(&m, 3000))) {
    if (m.has_notice()) notices.push_back(m.notice());
    if (m.has_decision()) ++decisions;
  }
  ASSERT_EQ(notices.size(), 3u);
  EXPECT_EQ(notices[2].stream(), v1::STREAM_DIALOG);
  EXPECT_EQ(DescribeNotice(notices[2]).rfind("stream dialog absent: stream dialog: no sample", 0),
            0u)
      << DescribeNotice(notices[2]);
  EXPECT_EQ(c.absent_streams(), (std::vector<v1::Stream>{v1::STREAM_OPENFACE, v1::STREAM_OPENSMILE,
                                                         v1::STREAM_DIALOG}));
  // The camera comes back: RESUMED, and the client's list follows.
  v1::Samples camera;
  AddSample(&camera, v1::STREAM_OPENFACE, 3.0);
  ASSERT_OK(c.SendSamples(camera));
  ASSERT_TRUE(ReadUntil(
      &c, [](const v1::ServerMessage& x) { return x.has_notice(); }, &m));
  EXPECT_EQ(m.notice().kind(), v1::StreamNotice::RESUMED);
  EXPECT_EQ(c.absent_streams(), (std::vector<v1::Stream>{v1::STREAM_OPENSMILE, v1::STREAM_DIALOG}));
  ASSERT_OK(c.SendEnd());
  EXPECT_TRUE(DrainToGoodbye(&c, &decisions));
  EXPECT_GT(decisions, 0);  // the decisions go on after the notices
  ASSERT_TRUE(WaitForStats([](const ServerStats& s) { return s.sessions_open == 0; }));
  const ServerStats s = server_->Stats();
  EXPECT_EQ(s.streams_absent, (std::array<uint64_t, kNumStreams>{0, 1, 1, 1}));
  EXPECT_EQ(s.errors, 0u);  // a notice is not an error
  const std::string metrics = server_->MetricsText();
  EXPECT_NE(metrics.find("sedmon_stream_absent_total{stream=\"dialog\"} 1\n"), std::string::npos)
      << metrics;
  EXPECT_NE(metrics.find("sedmon_stream_absent_total{stream=\"robot\"} 0\n"), std::string::npos);
  // A new session starts with no absent stream.
  Client d;
  Connect(&d);
  EXPECT_TRUE(d.absent_streams().empty());
}

TEST_F(ServerTest, LateSamplesAreCountedInStats) {
  Start();  // the default lateness (kDefaultLatenessSeconds)
  Client c;
  Connect(&c);
  Stream(&c, 0, 3);  // t = 2.9 less the 0.5 s lateness: the blocks before t = 2.0 are closed
  v1::Samples late;
  for (double t : {0.1, 0.2, 0.3}) AddSample(&late, v1::STREAM_OPENFACE, t);
  ASSERT_OK(c.SendSamples(late));
  ASSERT_OK(c.SendEnd());
  v1::ServerMessage m;
  ASSERT_TRUE(ReadUntil(
      &c, [](const v1::ServerMessage& x) { return x.has_goodbye(); }, &m));
  EXPECT_EQ(m.goodbye().samples_late(), 3u);
  ASSERT_TRUE(WaitForStats([](const ServerStats& s) { return s.sessions_open == 0; }));
  const ServerStats s = server_->Stats();
  EXPECT_EQ(s.samples_late, 3u);
  EXPECT_EQ(s.samples_rejected, 3u);
  EXPECT_EQ(s.samples_received, 30u + 3);
  EXPECT_EQ(s.errors, 0u);
}

// The client's one deadline helper: a read that times out cancels only that read (the session
// goes on and its decisions still arrive), a refused connect is an error naming the address.
TEST_F(ServerTest, ClientReadTimesOutAndTheConnectionStaysUsable) {
  Start();
  Client c;
  Connect(&c);
  v1::ServerMessage m;
  const auto start = std::chrono::steady_clock::now();
  const StatusOr<Client::ReadResult> quiet = c.Read(&m, /*timeout_ms=*/100);
  ASSERT_OK(quiet.status());
  EXPECT_EQ(*quiet, Client::ReadResult::kTimeout);
  EXPECT_GE(std::chrono::steady_clock::now() - start, std::chrono::milliseconds(90));
  const StatusOr<Client::ReadResult> now = c.Read(&m, /*timeout_ms=*/0);
  ASSERT_OK(now.status());
  EXPECT_EQ(*now, Client::ReadResult::kTimeout);
  Stream(&c, 0, 5);
  ASSERT_OK(c.SendEnd());
  int decisions = 0;
  EXPECT_TRUE(DrainToGoodbye(&c, &decisions));
  EXPECT_EQ(decisions, 10 - 3 + 1);
  const StatusOr<Client::ReadResult> after = c.Read(&m, /*timeout_ms=*/100);
  ASSERT_OK(after.status());
  EXPECT_EQ(*after, Client::ReadResult::kClosed);

  const uint16_t port = server_->port();
  server_->Stop();
  thread_.join();
  server_.reset();  // the acceptor is closed: nothing listens on the port any more
  Client refused;
  const Status s = refused.Connect("127.0.0.1", port, /*timeout_ms=*/2000);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.code(), StatusCode::kIoError);
  EXPECT_NE(s.message().find("127.0.0.1:" + std::to_string(port)), std::string::npos)
      << s.message();
}

TEST_F(ServerTest, OversizedFrameIsFatalOnlyForItsSession) {
  Start();
  Client good, bad;
  Connect(&good);
  Connect(&bad);
  std::string header, error;
  AppendVarint32(kMaxFrameBytes + 1, &header);
  ASSERT_OK(bad.SendBytes(header));
  v1::ServerMessage m;
  ASSERT_TRUE(ReadError(&bad, v1::Error::BAD_FRAME, &m));
  EXPECT_TRUE(m.error().fatal());
  EXPECT_NE(m.error().message().find("exceeds the maximum"), std::string::npos);
  EXPECT_TRUE(DrainToGoodbye(&bad));
  Stream(&good, 0, 3);
  ASSERT_OK(good.SendEnd());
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
  ASSERT_OK(c.Send(m));
  ASSERT_OK(c.SendEnd());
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
  ASSERT_OK(c.SendBytes(std::string("\xff\xff\xff\xff\xff\xff", 6)));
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
  ASSERT_OK(c.SendBytes(frame.substr(0, frame.size() - 3)));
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
  ASSERT_OK(c.SendBytes(std::string("\x03\xff\xff\xff", 4)));
  v1::ServerMessage m;
  ASSERT_TRUE(ReadError(&c, v1::Error::BAD_FRAME, &m));
  EXPECT_FALSE(m.error().fatal());
  Stream(&c, 0, 2);
  ASSERT_OK(c.SendEnd());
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
  EXPECT_EQ(server_->Stats().sessions_rejected, 1u);
  a.Close();
  // Once a and c are gone, a new session is accepted.
  ASSERT_TRUE(WaitForStats([](const ServerStats& s) { return s.sessions_open <= 1; }));
  Client d;
  Connect(&d);
  EXPECT_EQ(server_->Stats().sessions_total, 4u);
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
  FrameReader reader;
  v1::ServerMessage reply;
  for (;;) {
    boost::system::error_code ec;
    const size_t n = s.read_some(asio::buffer(reader.Prepare(4096), 4096), ec);
    if (ec) break;
    reader.Commit(n);
    Frame f;
    std::string error;
    if (reader.Next(&f, &error) == DecodeResult::kGood) {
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
    ASSERT_OK(none.Connect("127.0.0.1", server_->port(), 2000));
    error = none.Hello(HelloMessage().hello(), 2000).ToString();
    EXPECT_NE(error, "OK") << "expected a failure";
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
    ASSERT_OK(old.Connect("127.0.0.1", server_->port(), 2000));
    error = old.Hello(HelloMessage().hello(), 2000).ToString();
    EXPECT_NE(error, "OK") << "expected a failure";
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
  ASSERT_OK(before.SendEnd());
  int decisions = 0;
  EXPECT_TRUE(DrainToGoodbye(&before, &decisions));
  EXPECT_EQ(decisions, 2);
}

// TLS: a throwaway CA and certificates made once per process by tests/data/tls/make_test_pki.sh.
class TlsServerTest : public ServerTest {
 protected:
  static void SetUpTestSuite() {
    pki_ = new std::string(std::string(SED_BINARY_DIR) + "/test_tmp/server_tls_pki");
    std::filesystem::remove_all(*pki_);
    const std::string cmd =
        std::string(SED_TEST_DATA_DIR) + "/tls/make_test_pki.sh " + *pki_ + " >/dev/null";
    ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
  }
  static void TearDownTestSuite() { delete pki_; }
  static std::string Pki(const std::string& name) { return *pki_ + "/" + name; }
  static TlsServerFiles Files(bool mutual = false) {
    return {Pki("server.pem"), Pki("server.key"), mutual ? Pki("ca.pem") : ""};
  }
  static ServerOptions TlsOptions(bool mutual = false) {
    ServerOptions o;
    o.tls_files = Files(mutual);
    auto context = MakeServerTlsContext(o.tls_files, nullptr);
    EXPECT_TRUE(context.ok()) << context.status().ToString();
    if (context.ok()) o.connection.tls = std::move(context).value();
    return o;
  }
  static ClientOptions TlsClient(const std::string& ca = "ca.pem") {
    ClientOptions o;
    o.tls_ca_file = Pki(ca);
    return o;
  }
  // The decisions (t, p) of a fixed 5 s stream, then Goodbye.
  static std::vector<std::pair<double, float>> Decisions(Client* c) {
    std::string error;
    for (const auto& m : testing::RobotStream(0, 5, 0.1)) EXPECT_OK(c->Send(m));
    EXPECT_OK(c->SendEnd());
    std::vector<std::pair<double, float>> out;
    v1::ServerMessage m;
    bool goodbye = false;
    while (IsMessage(c->Read(&m, 3000))) {
      if (m.has_decision()) out.emplace_back(m.decision().t(), m.decision().p_sed());
      goodbye |= m.has_goodbye();
    }
    EXPECT_TRUE(goodbye) << error;
    return out;
  }
  static std::string* pki_;
};
std::string* TlsServerTest::pki_ = nullptr;

TEST_F(TlsServerTest, TlsSessionGetsThePlainDecisions) {
  std::unique_ptr<Server> plain;
  ServerOptions po;
  po.port = 0;
  po.handle_signals = false;
  ASSERT_TRUE(Server::Create(po, FakeModel(), &plain).ok());
  std::thread plain_thread([&] { plain->Run(); });
  Client p;
  ASSERT_OK(p.Connect("127.0.0.1", plain->port(), 2000));
  ASSERT_OK(p.Hello(HelloMessage().hello(), 2000));
  const auto expected = Decisions(&p);
  plain->Stop();
  plain_thread.join();

  Start(TlsOptions());
  for (const char* host : {"127.0.0.1", "localhost"}) {  // the certificate names both
    Client c(TlsClient());
    ASSERT_OK(c.Connect(host, server_->port(), 2000));
    EXPECT_TRUE(c.tls());
    ASSERT_OK(c.Hello(HelloMessage().hello(), 2000));
    EXPECT_EQ(c.welcome().model_id(), "fake-tau1-eta0.5");
    const auto got = Decisions(&c);
    EXPECT_EQ(got.size(), 10u - 3 + 1);
    EXPECT_EQ(got, expected) << host;
  }
}

TEST_F(TlsServerTest, PlainClientOnTheTlsPortFailsCleanly) {
  Start(TlsOptions());
  Client plain;
  std::string error;
  ASSERT_OK(plain.Connect("127.0.0.1", server_->port(), 2000));
  error = plain.Hello(HelloMessage().hello(), 3000).ToString();
  EXPECT_NE(error, "OK") << "expected a failure";
  EXPECT_EQ(error.find("no welcome within"), std::string::npos) << "not closed at once: " << error;
  for (int i = 0; i < 50 && server_->sessions() > 0; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_EQ(server_->sessions(), 0u);
  Client tls(TlsClient());
  ASSERT_OK(tls.Connect("127.0.0.1", server_->port(), 2000));
  EXPECT_OK(tls.Hello(HelloMessage().hello(), 2000));
}

TEST_F(TlsServerTest, WrongCaOrHostNameFailsVerification) {
  Start(TlsOptions());
  std::string error;
  Client other(TlsClient("other_ca.pem"));
  error = other.Connect("127.0.0.1", server_->port(), 2000).ToString();
  EXPECT_NE(error, "OK") << "expected a failure";
  EXPECT_NE(error.find("certificate verify failed"), std::string::npos) << error;
  EXPECT_NE(error.find("unable to get local issuer certificate"), std::string::npos) << error;
  EXPECT_FALSE(other.connected());
  ClientOptions o = TlsClient();
  o.tls_server_name = "robots.example.org";
  Client wrong_name(o);
  error = wrong_name.Connect("127.0.0.1", server_->port(), 2000).ToString();
  EXPECT_NE(error, "OK") << "expected a failure";
  EXPECT_NE(error.find("not for robots.example.org"), std::string::npos) << error;
  o.tls_ca_file = Pki("no-such-ca.pem");
  Client no_ca(o);
  error = no_ca.Connect("127.0.0.1", server_->port(), 2000).ToString();
  EXPECT_NE(error, "OK") << "expected a failure";
  EXPECT_NE(error.find("no-such-ca.pem"), std::string::npos) << error;
}

TEST_F(TlsServerTest, MutualTlsNeedsAClientCertificateFromTheCa) {
  Start(TlsOptions(/*mutual=*/true));
  {
    Client anonymous(TlsClient());
    // TLS 1.3 finishes the client's side of the handshake before the daemon checks the client:
    // the refusal shows at Connect or at Hello.
    const bool ok = anonymous.Connect("127.0.0.1", server_->port(), 2000).ok() &&
                    anonymous.Hello(HelloMessage().hello(), 2000).ok();
    EXPECT_FALSE(ok);
  }
  ClientOptions o = TlsClient();
  o.tls_cert_file = Pki("client.pem");
  o.tls_key_file = Pki("client.key");
  Client robot(o);
  ASSERT_OK(robot.Connect("127.0.0.1", server_->port(), 2000));
  ASSERT_OK(robot.Hello(HelloMessage().hello(), 2000));
  EXPECT_EQ(Decisions(&robot).size(), 10u - 3 + 1);
}

TEST_F(TlsServerTest, TlsHandshakeTimeoutIsCrossed) {
  ServerOptions o = TlsOptions();
  o.connection.tls_handshake_timeout_ms = 200;
  Start(o);
  Client silent;  // TCP only: never starts the handshake
  ASSERT_OK(silent.Connect("127.0.0.1", server_->port(), 2000));
  v1::ServerMessage m;
  const StatusOr<Client::ReadResult> r = silent.Read(&m, 3000);
  ASSERT_OK(r.status());
  EXPECT_EQ(*r, Client::ReadResult::kClosed);
  // Closed by the handshake timeout, not by another one (the idle timeout is 30 s).
  ASSERT_TRUE(WaitForStats([](const ServerStats& s) { return s.sessions_open == 0; }));
  EXPECT_EQ(server_->Stats().tls_handshake_failures, 1u);
  EXPECT_EQ(server_->Stats().idle_timeouts, 0u);
}

TEST_F(TlsServerTest, RefusalIsReadableOverTls) {
  ServerOptions o = TlsOptions();
  o.max_sessions = 1;
  Start(o);
  Client first(TlsClient()), second(TlsClient());
  std::string error;
  ASSERT_OK(first.Connect("127.0.0.1", server_->port(), 2000));
  ASSERT_OK(first.Hello(HelloMessage().hello(), 2000));
  ASSERT_OK(second.Connect("127.0.0.1", server_->port(), 2000));
  error = second.Hello(HelloMessage().hello(), 2000).ToString();
  EXPECT_NE(error, "OK") << "expected a failure";
  EXPECT_NE(error.find("RESOURCE_EXHAUSTED"), std::string::npos) << error;
  EXPECT_NE(error.find("at most 1 sessions"), std::string::npos) << error;
}

TEST_F(TlsServerTest, ReloadTlsKeepsTheOldCertificateOnFailure) {
  ServerOptions o = TlsOptions();
  o.tls_files.key = Pki("client.key");  // does not match server.pem: the reload must fail
  Start(o);
  EXPECT_FALSE(server_->ReloadTls().ok());
  Client c(TlsClient());
  ASSERT_OK(c.Connect("127.0.0.1", server_->port(), 2000));
  EXPECT_OK(c.Hello(HelloMessage().hello(), 2000));
}

TEST_F(ServerTest, IdleTimeoutIsCrossed) {
  ServerOptions o;
  o.connection.session.idle_timeout_ms = 200;
  Start(o);
  Client busy, idle;
  Connect(&busy);
  Connect(&idle);
  v1::ServerMessage m;
  std::string error;
  // busy keeps talking faster than the timeout and stays.
  for (int i = 0; i < 6; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    v1::Samples s;
    AddSample(&s, v1::STREAM_ROBOT, 0.1 * i);
    ASSERT_OK(busy.SendSamples(s));
  }
  ASSERT_TRUE(ReadError(&idle, v1::Error::RESOURCE_EXHAUSTED, &m));
  EXPECT_NE(m.error().message().find("idle timeout"), std::string::npos);
  EXPECT_TRUE(DrainToGoodbye(&idle));
  ASSERT_OK(busy.SendEnd());
  EXPECT_TRUE(DrainToGoodbye(&busy));
  ASSERT_TRUE(WaitForStats([](const ServerStats& s) { return s.sessions_open == 0; }));
  EXPECT_EQ(server_->Stats().idle_timeouts, 1u);  // idle's, not busy's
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
  // Each message jumps almost the largest gap: ~1200 decisions, never read.
  bool send_failed = false;
  for (int i = 0; i < 200 && !send_failed; ++i) {
    v1::Samples s;
    AddSample(&s, v1::STREAM_ROBOT, 599.0 * i);
    send_failed = !slow.SendSamples(s).ok();
    if (server_->sessions() < 2) break;
  }
  // The slow reader is gone (closed as one), the other stays.
  ASSERT_TRUE(WaitForStats(
      [](const ServerStats& s) { return s.slow_readers == 1 && s.sessions_open == 1; }));
  EXPECT_GE(server_->Stats().backpressure, 1u);  // paused before it was closed
  Stream(&other, 0, 2);
  ASSERT_OK(other.SendEnd());
  int decisions = 0;
  EXPECT_TRUE(DrainToGoodbye(&other, &decisions));
  EXPECT_EQ(decisions, 2);
}

// An observer (Observe instead of Hello) gets the robot's session as events: its start, each
// decision exactly as the robot got it, and its end with the Goodbye's counts.
TEST_F(ServerTest, ObserverSeesEveryDecisionOfARobot) {
  Start();
  Client observer, robot;
  v1::ServerMessage m;
  ConnectObserver(&observer, &m);
  EXPECT_EQ(m.welcome().model_id(), "fake-tau1-eta0.5");
  ASSERT_TRUE(WaitForStats([](const ServerStats& s) { return s.observers == 1; }));
  Connect(&robot);
  Stream(&robot, 0, 5);
  ASSERT_OK(robot.SendEnd());
  std::vector<double> sent;
  for (;;) {
    if (!IsMessage(robot.Read(&m, 3000))) break;
    if (m.has_decision()) sent.push_back(m.decision().t());
  }
  ASSERT_EQ(sent.size(), 8u);
  std::vector<double> seen;
  v1::SessionEvent ended;
  ASSERT_TRUE(ReadUntil(
      &observer,
      [&](const v1::ServerMessage& x) {
        if (!x.has_event()) return false;
        if (seen.empty() && x.event().kind() != v1::SessionEvent::DECISION) {
          EXPECT_EQ(x.event().kind(), v1::SessionEvent::STARTED);
          EXPECT_EQ(x.event().welcome().schema_size(), 0);
        }
        if (x.event().kind() == v1::SessionEvent::DECISION)
          seen.push_back(x.event().decision().t());
        if (x.event().kind() != v1::SessionEvent::ENDED) return false;
        ended = x.event();
        return true;
      },
      &m));
  EXPECT_EQ(seen, sent);
  EXPECT_EQ(ended.robot_id(), HelloMessage().hello().robot_id());
  EXPECT_EQ(ended.goodbye().decisions_sent(), 8u);
  EXPECT_EQ(ended.goodbye().reason(), "end of session");
}

// A session that ended before an observer came is in its catch-up when it asks
// (Observe.ended_sessions), with its true totals; the server keeps --keep-ended-sessions of them.
// An observer that does not ask gets open sessions only, as before the field.
TEST_F(ServerTest, ALateObserverGetsTheEndedSessionsWithTheirTotals) {
  ServerOptions o;
  o.keep_ended_sessions = 1;
  Start(o);
  for (int i = 0; i < 2; ++i) {  // two sessions end; the second is kept
    Client robot;
    Connect(&robot);
    Stream(&robot, 0, 2.5 + i);  // 3, then 5 decisions
    ASSERT_OK(robot.SendEnd());
    ASSERT_TRUE(DrainToGoodbye(&robot));
  }
  ASSERT_TRUE(WaitForStats([](const ServerStats& s) { return s.sessions_open == 0; }));
  Client late, old;
  v1::ServerMessage m;
  ASSERT_OK(late.Connect("127.0.0.1", server_->port(), 2000));
  v1::ClientMessage observe;
  observe.mutable_observe()->set_protocol_version(1);
  observe.mutable_observe()->set_ended_sessions(true);
  ASSERT_OK(late.Send(observe));
  ASSERT_TRUE(ReadUntil(
      &late, [](const v1::ServerMessage& x) { return x.has_welcome(); }, &m));
  std::vector<v1::SessionEvent> events;
  while (IsMessage(late.Read(&m, 500))) {
    if (m.has_event()) events.push_back(m.event());
  }
  ASSERT_EQ(events.size(), 2u);
  EXPECT_EQ(events[0].kind(), v1::SessionEvent::STARTED);
  EXPECT_EQ(events[1].kind(), v1::SessionEvent::ENDED);
  EXPECT_TRUE(events[1].catch_up());
  EXPECT_EQ(events[1].goodbye().reason(), "end of session");
  EXPECT_EQ(events[1].goodbye().decisions_sent(), 5u);
  EXPECT_EQ(events[1].totals().decisions(), 5u);
  EXPECT_EQ(events[0].totals().decisions(), 5u);
  EXPECT_TRUE(events[1].totals().has_last_decision());
  ConnectObserver(&old, &m);  // no ended_sessions: nothing to catch up on
  EXPECT_FALSE(IsMessage(old.Read(&m, 300)));
}

// An observer that stops reading is dropped (as a slow reader, or when its queue fills), and the
// robots it watched get every decision, as without it.
TEST_F(ServerTest, StalledObserverIsDroppedAndTheRobotIsNot) {
  ServerOptions o;
  o.connection.session.max_queued_messages = 4;
  o.connection.slow_reader_timeout_ms = 300;
  o.connection.socket_send_buffer_bytes = 4096;
  Start(o);
  Client observer;
  v1::ServerMessage m;
  ConnectObserver(&observer, &m);
  // ~1200 decisions per message; the robot reads its own, the observer reads nothing.
  auto run_robot = [&] {
    Client robot;
    Connect(&robot);
    int decisions = 0;
    for (int i = 0; i < 40; ++i) {
      v1::Samples s;
      AddSample(&s, v1::STREAM_ROBOT, 599.0 * i);
      EXPECT_OK(robot.SendSamples(s));
      while (IsMessage(robot.Read(&m, 0))) decisions += m.has_decision() ? 1 : 0;
    }
    EXPECT_OK(robot.SendEnd());
    for (;;) {
      if (!IsMessage(robot.Read(&m, 3000))) break;
      decisions += m.has_decision() ? 1 : 0;
    }
    return decisions;
  };
  const int watched = run_robot();
  ASSERT_TRUE(WaitForStats([](const ServerStats& s) { return s.observers == 0; }));
  const int alone = run_robot();  // the same stream with no observer at all
  EXPECT_GT(alone, 39 * 1000);
  EXPECT_EQ(watched, alone);
  const ServerStats s = server_->Stats();
  EXPECT_EQ(s.decisions, static_cast<uint64_t>(watched + alone));
  EXPECT_EQ(s.observers_dropped + s.slow_readers, 1u);
}

// Reads an observer's events until the robot's ENDED; the decisions' times in *decisions.
bool ReadObservedSession(Client* observer, std::vector<double>* decisions, int* events) {
  v1::ServerMessage m;
  for (;;) {
    if (!IsMessage(observer->Read(&m, 5000))) return false;
    if (!m.has_event()) continue;
    ++*events;
    if (m.event().kind() == v1::SessionEvent::DECISION) {
      decisions->push_back(m.event().decision().t());
    }
    if (m.event().kind() == v1::SessionEvent::ENDED) return true;
  }
}

// Events queued while an observer's write is in flight (here: while it does not read) go out
// together once it reads, every one of them and in order, in far fewer writes than events.
TEST_F(ServerTest, EventsQueuedWhileAnObserverWriteIsInFlightArriveInOrderInFewWrites) {
  ServerOptions o;
  o.connection.slow_reader_timeout_ms = 60'000;  // not reading for a while is not a drop here
  Start(o);
  Client observer;
  v1::ServerMessage m;
  ConnectObserver(&observer, &m);
  ASSERT_TRUE(WaitForStats([](const ServerStats& s) { return s.observers == 1; }));
  const ServerStats before = server_->Stats();
  Client robot;
  Connect(&robot);
  std::vector<double> sent;
  for (int i = 0; i < 3; ++i) {  // ~1200 decisions per message, under the subscription's 4096
    v1::Samples samples;
    AddSample(&samples, v1::STREAM_ROBOT, 599.0 * i);
    ASSERT_OK(robot.SendSamples(samples));
  }
  ASSERT_OK(robot.SendEnd());
  for (;;) {
    if (!IsMessage(robot.Read(&m, 3000))) break;
    if (m.has_decision()) sent.push_back(m.decision().t());
  }
  ASSERT_GT(sent.size(), 2000u);
  std::vector<double> seen;
  int events = 0;
  ASSERT_TRUE(ReadObservedSession(&observer, &seen, &events));
  EXPECT_EQ(seen, sent);
  ASSERT_TRUE(WaitForStats([&](const ServerStats& s) {
    return s.observer_events - before.observer_events == static_cast<uint64_t>(events);
  }));
  const ServerStats after = server_->Stats();
  const uint64_t writes = after.observer_writes - before.observer_writes;
  EXPECT_GE(writes, 1u);
  EXPECT_LE(writes * 20, static_cast<uint64_t>(events)) << writes << " writes";
  EXPECT_EQ(after.observers_dropped, 0u);
}

// An observer that keeps up gets a robot's decisions, published one at a time, in one write per
// batching window (--observer-batch-ms; here not the default, so that the bound holds the option
// to be used) rather than one per event, and all of them in order.
TEST_F(ServerTest, ObserverWritesAreOnePerWindowNotOnePerEvent) {
  constexpr int kWindowMs = 3 * kObserverBatchMs;
  ServerOptions o;
  o.observer_batch_ms = kWindowMs;
  Start(o);
  Client observer;
  v1::ServerMessage m;
  ConnectObserver(&observer, &m);
  ASSERT_TRUE(WaitForStats([](const ServerStats& s) { return s.observers == 1; }));
  const ServerStats before = server_->Stats();
  const auto start = std::chrono::steady_clock::now();
  Client robot;
  Connect(&robot);
  std::vector<double> sent;
  constexpr int kMessages = 600;
  for (int i = 0; i < kMessages; ++i) {  // a block each: the robot waits for its decisions, so
    v1::Samples samples;                 // that they are published one at a time
    AddSample(&samples, v1::STREAM_ROBOT, 0.5 * i);
    ASSERT_OK(robot.SendSamples(samples));
    while (static_cast<int>(sent.size()) < i - 4 && IsMessage(robot.Read(&m, 3000))) {
      if (m.has_decision()) sent.push_back(m.decision().t());
    }
  }
  ASSERT_OK(robot.SendEnd());
  for (;;) {
    if (!IsMessage(robot.Read(&m, 3000))) break;
    if (m.has_decision()) sent.push_back(m.decision().t());
  }
  ASSERT_GT(sent.size(), kMessages - 10u);
  std::vector<double> seen;
  int events = 0;
  ASSERT_TRUE(ReadObservedSession(&observer, &seen, &events));
  EXPECT_EQ(seen, sent);
  ASSERT_TRUE(WaitForStats([&](const ServerStats& s) {
    return s.observer_events - before.observer_events == static_cast<uint64_t>(events);
  }));
  const double elapsed_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  const uint64_t writes = server_->Stats().observer_writes - before.observer_writes;
  // Each window ends in at most one take (the hub's tick); a tick that found nothing lets the
  // next event be written at once and opens the next window: at most two writes per window.
  const double bound = 2 * (elapsed_ms / kWindowMs + 1) + 2;
  EXPECT_LE(static_cast<double>(writes), bound)
      << writes << " writes for " << events << " events in " << elapsed_ms << " ms";
  EXPECT_LT(writes, static_cast<uint64_t>(events));
}

// Behind a listed balancer, the PROXY v2 header's address is the robot's: observers see it, and
// --max-sessions-per-peer counts it, not the balancer's. A direct client from the balancer's host
// (no header) and a LOCAL header (a health check) keep the socket's own address.
TEST_F(ServerTest, ProxyHeaderFromAListedBalancerNamesTheRobot) {
  ServerOptions o;
  o.max_sessions_per_peer = 2;  // the observer is one of 127.0.0.1's
  StartBehind("127.0.0.0/8", o);
  Client observer;
  v1::ServerMessage m;
  ConnectObserver(&observer, &m);
  auto via_balancer = [&](Client* c, const std::string& robot_ip, int command = 1) {
    ASSERT_OK(c->Connect("127.0.0.1", server_->port(), 2000));
    const std::string daemon_ip = robot_ip.find(':') == std::string::npos ? "127.0.0.1" : "::1";
    ASSERT_OK(
        c->SendBytes(testing::ProxyV2Header(robot_ip, 40001, daemon_ip, server_->port(), command)));
  };
  Client a;
  via_balancer(&a, "203.0.113.7");
  ASSERT_OK(a.Hello(HelloMessage("behind-lb").hello(), 2000));
  ASSERT_TRUE(ReadUntil(
      &observer,
      [](const v1::ServerMessage& x) {
        return x.has_event() && x.event().kind() == v1::SessionEvent::STARTED;
      },
      &m));
  EXPECT_EQ(m.event().peer(), "203.0.113.7:40001");
  EXPECT_EQ(m.event().robot_id(), "behind-lb");
  // The same robot address a third time is over the per-peer limit of 2, named in the refusal.
  Client a2, b;
  via_balancer(&a2, "203.0.113.7");
  ASSERT_OK(a2.Hello(HelloMessage().hello(), 2000));
  via_balancer(&b, "203.0.113.7");
  ASSERT_TRUE(ReadError(&b, v1::Error::RESOURCE_EXHAUSTED, &m));
  EXPECT_NE(m.error().message().find("203.0.113.7 has 2"), std::string::npos)
      << m.error().message();
  // Another robot through the same balancer, and a direct client from the balancer's host, are
  // not affected.
  Client c, direct;
  via_balancer(&c, "2001:db8::9");
  ASSERT_OK(c.Hello(HelloMessage().hello(), 2000));
  Connect(&direct);
  // A health check's LOCAL header: the balancer's own address, which has its two (the observer
  // and the direct client).
  Client check;
  via_balancer(&check, "203.0.113.8", /*command=*/0);
  ASSERT_TRUE(ReadError(&check, v1::Error::RESOURCE_EXHAUSTED, &m));
  EXPECT_NE(m.error().message().find("127.0.0.1 has 2"), std::string::npos) << m.error().message();
  EXPECT_EQ(server_->Stats().proxy_headers, 4u);  // a, a2, b (refused after its header), c
  EXPECT_EQ(server_->Stats().proxy_header_failures, 0u);
}

// A PROXY header from an address that is not a listed balancer is refused: otherwise any client
// could claim any address. From a balancer, a malformed header closes the connection, counted.
TEST_F(ServerTest, ProxyHeaderFromAnotherAddressIsRefused) {
  StartBehind("10.0.0.0/8");
  Client c;
  Connect(&c, /*hello=*/false);
  const std::string header = testing::ProxyV2Header("203.0.113.7", 40001, "127.0.0.1", 1);
  // Sent in two parts: the first bytes alone do not decide.
  ASSERT_OK(c.SendBytes(header.substr(0, 6)));
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  ASSERT_OK(c.SendBytes(header.substr(6)));
  v1::ServerMessage m;
  ASSERT_TRUE(ReadError(&c, v1::Error::BAD_FRAME, &m));
  EXPECT_TRUE(m.error().fatal());
  EXPECT_NE(m.error().message().find("not a --proxy-protocol-from address"), std::string::npos)
      << m.error().message();
  EXPECT_TRUE(DrainToGoodbye(&c));
  EXPECT_EQ(server_->Stats().proxy_headers, 0u);
}

TEST_F(ServerTest, MalformedProxyHeaderFromABalancerIsClosedAndCounted) {
  StartBehind("127.0.0.1");
  std::string header = testing::ProxyV2Header("203.0.113.7", 40001, "127.0.0.1", 1);
  header[12] = 0x11;  // version 1
  Client c;
  Connect(&c, /*hello=*/false);
  ASSERT_OK(c.SendBytes(header));
  v1::ServerMessage m;
  EXPECT_FALSE(ReadUntil(
      &c, [](const v1::ServerMessage&) { return true; }, &m));
  EXPECT_TRUE(WaitForStats([](const ServerStats& s) { return s.proxy_header_failures == 1; }));
  // The daemon goes on serving.
  Client d;
  Connect(&d);
}

TEST_F(ServerTest, StopSendsShuttingDownAndGoodbye) {
  Start();
  Client c;
  Connect(&c);
  Stream(&c, 0, 3);  // the last sample (2.9 s) closes blocks 0..3 after the 0.5 s lateness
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
  EXPECT_FALSE(late.Connect("127.0.0.1", 1, 500).ok());
}

TEST_F(ServerTest, StopGivesUpAfterTheGracePeriod) {
  ServerOptions o;
  o.connection.session.max_queued_messages = 1 << 20;  // never paused: the writes just pile up
  o.connection.slow_reader_timeout_ms = 60'000;
  o.connection.socket_send_buffer_bytes = 4096;
  Start(o);
  Client stuck;
  Connect(&stuck);
  for (int i = 0; i < 30; ++i) {  // ~36000 decisions the client never reads
    v1::Samples s;
    AddSample(&s, v1::STREAM_ROBOT, 599.0 * i);
    ASSERT_OK(stuck.SendSamples(s));
  }
  // Stop once the daemon is stuck behind the full socket (its queue is never written).
  ASSERT_TRUE(WaitForStats([](const ServerStats& s) { return s.decisions > 10'000; }));
  server_->Stop();
  thread_.join();  // Run() returns: after the grace period, with the connection still open
  const ServerStats s = server_->Stats();
  server_.reset();
  EXPECT_TRUE(s.shutdown_grace_expired);
  EXPECT_EQ(s.sessions_open, 1u);
}

TEST_F(ServerTest, ReloadKeepsTheOldModelOnFailure) {
  ServerOptions o;
  o.model_path = "model.pt";
  bool fail = true;
  o.loader = [&fail](const std::string&) -> StatusOr<std::shared_ptr<const ServedModel>> {
    if (fail) return Status::InvalidArgument("model.pt: not a TorchScript file");
    return FakeModel(2.0, 1.0);
  };
  Start(o);
  Client before;
  Connect(&before);
  EXPECT_FALSE(server_->Reload().ok());
  EXPECT_EQ(server_->model()->info.Id(), "fake-tau1-eta0.5");
  fail = false;
  ASSERT_TRUE(server_->Reload().ok());
  Client after;
  Connect(&after);
  EXPECT_EQ(after.welcome().model_id(), "fake-tau2-eta1");
  // The session opened before keeps its model and window (3 blocks).
  Stream(&before, 0, 2);
  ASSERT_OK(before.SendEnd());
  int decisions = 0;
  EXPECT_TRUE(DrainToGoodbye(&before, &decisions));
  EXPECT_EQ(decisions, 2);
}

}  // namespace
}  // namespace sed
