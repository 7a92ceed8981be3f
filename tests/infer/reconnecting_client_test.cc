// The reconnecting C++ client (infer/client/include/sedmon/reconnecting_client.h) against real
// sed_daemon children on loopback: a daemon SIGKILLed and
// another started on the same port, a daemon stopped with SIGTERM (a rolling restart), no daemon
// coming back (the attempts bound and the time they take), a refusal and a fatal error that are not
// retried, and the policy off (the old behaviour). The model is an untrained DNN exported
// in-process (tau 1 s: 3 blocks a window).
#include "sedmon/reconnecting_client.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "sedmon/daemon_process.h"
#include "sedmon/features.h"
#include "sedmon/limits.h"
#include "tests/infer/daemon_test_util.h"
#include "tests/infer/untrained_model.h"
#include "tests/status_testing.h"

namespace sed {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

constexpr double kTau = 1.0;  // 3 blocks a window
constexpr int kWindowBlocks = 3;

class ClientReconnectTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::path(SED_BINARY_DIR) / "test_tmp" / "client_reconnect");
    fs::remove_all(*dir_);
    fs::create_directories(*dir_);
    ASSERT_OK(WriteUntrainedDnn(Model(), kTau, 8, 4, 5));
  }
  static void TearDownTestSuite() { delete dir_; }
  static std::string Model() { return (*dir_ / "dnn.pt").string(); }
  static std::string Path(const std::string& name) { return (*dir_ / name).string(); }

  // A daemon on listen (127.0.0.1:0: a port it picks).
  std::unique_ptr<DaemonProcess> Start(const std::string& name, const std::string& listen,
                                       std::vector<std::string> extra = {}) {
    auto d = DaemonProcess::Start(std::string(SED_BINARY_DIR) + "/bin/sed_daemon", Model(), extra,
                                  Path(name + ".log"), /*timeout_s=*/60, listen);
    EXPECT_TRUE(d.ok()) << d.status().ToString();
    return d.ok() ? std::move(*d) : nullptr;
  }
  static std::string On(uint16_t port) { return "127.0.0.1:" + std::to_string(port); }

  static ReconnectPolicy Policy(int attempts, int initial_ms, int max_ms) {
    ReconnectPolicy p;
    p.max_attempts = attempts;
    p.initial_backoff_ms = initial_ms;
    p.max_backoff_ms = max_ms;
    p.seed = 17;
    return p;
  }
  static v1::Samples Robot(double t) {
    v1::Samples s;
    testing::AddSample(&s, v1::STREAM_ROBOT, t, static_cast<float>(std::sin(t)));
    return s;
  }
  // Reads what has arrived; decisions into *decisions. The last result.
  static StatusOr<ReconnectingClient::ReadResult> ReadAll(ReconnectingClient* c,
                                                          std::vector<v1::Decision>* decisions,
                                                          int timeout_ms = 0) {
    v1::ServerMessage m;
    for (;;) {
      StatusOr<ReconnectingClient::ReadResult> r = c->Read(&m, timeout_ms);
      if (!IsMessage(r)) return r;
      if (m.has_decision()) decisions->push_back(m.decision());
    }
  }

  static fs::path* dir_;
};
fs::path* ClientReconnectTest::dir_ = nullptr;

// The first daemon SIGKILLed after 3 s of samples, a second one started on the same port: the
// client reconnects by itself, says so once (kReconnected, the Gap), drops and counts what was
// given meanwhile, and what follows is a new session: its first decision a full window after its
// first sample, its Goodbye counting exactly the samples sent to it.
TEST_F(ClientReconnectTest, SigkilledDaemonRestartedOnTheSamePortIsANewSessionWithAGap) {
  auto first = Start("kill_first", "127.0.0.1:0");
  ASSERT_NE(first, nullptr);
  const uint16_t port = first->port();
  ReconnectingClient c({}, Policy(/*attempts=*/100, /*initial_ms=*/50, /*max_ms=*/200));
  ASSERT_OK(c.Connect("127.0.0.1", port, 2000));
  ASSERT_OK(c.Hello(testing::HelloMessage("pepper-r").hello(), 10000));
  const std::string model_id = c.welcome().model_id();
  std::vector<v1::Decision> before, after;
  int k = 0;  // t = k / 10: exact block boundaries (a sum of 0.1s drifts across them)
  for (; k < 30; ++k) {
    ASSERT_OK(c.SendSamples(Robot(k / 10.0)));
    ASSERT_TRUE(ReadAll(&c, &before).ok());
  }
  ASSERT_TRUE(ReadAll(&c, &before, 500).ok());
  EXPECT_EQ(before.size(), 2u);  // blocks 0..3 closed (the lateness, 0.5 s, keeps 4 and 5 open)

  first->Signal(SIGKILL);
  first->Wait();
  // The loss is seen by the next read (end of stream without a Goodbye); no daemon yet.
  StatusOr<ReconnectingClient::ReadResult> r = ReadAll(&c, &before, 300);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(*r, ReconnectingClient::ReadResult::kTimeout);
  EXPECT_TRUE(c.reconnecting());
  EXPECT_EQ(c.state(), ReconnectingClient::State::kReconnecting);
  ASSERT_TRUE(c.last_gap().has_value());
  EXPECT_FALSE(c.last_gap()->restored);
  EXPECT_NE(c.last_gap()->reason.find("without a Goodbye"), std::string::npos)
      << c.last_gap()->reason;
  // Given while disconnected: dropped, counted, not an error.
  uint64_t dropped = 0;
  for (int i = 0; i < 5; ++i, ++k) {
    ASSERT_OK(c.SendSamples(Robot(k / 10.0)));
    if (c.reconnecting()) ++dropped;
  }

  auto second = Start("kill_second", On(port));
  ASSERT_NE(second, nullptr);
  ASSERT_EQ(second->port(), port);
  bool reconnected = false;
  uint64_t sent_to_new = 0;
  double first_new_t = -1;
  const auto give_up = Clock::now() + std::chrono::seconds(30);
  while (Clock::now() < give_up && (!reconnected || sent_to_new < 40)) {
    ASSERT_OK(c.SendSamples(Robot(k / 10.0)));
    if (c.reconnecting()) {
      ++dropped;
    } else {
      ++sent_to_new;
      if (first_new_t < 0) first_new_t = k / 10.0;
    }
    ++k;
    for (;;) {
      r = ReadAll(&c, reconnected ? &after : &before, 20);
      ASSERT_TRUE(r.ok()) << r.status().ToString();
      if (*r != ReconnectingClient::ReadResult::kReconnected) break;
      EXPECT_FALSE(reconnected) << "kReconnected twice for one outage";
      reconnected = true;
    }
  }
  ASSERT_TRUE(reconnected);
  ASSERT_TRUE(c.last_gap().has_value());
  const Gap gap = *c.last_gap();
  EXPECT_TRUE(gap.restored);
  EXPECT_GE(gap.attempts, 1);
  EXPECT_EQ(gap.samples_dropped, dropped);
  EXPECT_GE(gap.samples_dropped, 5u);
  EXPECT_FALSE(gap.goodbye.has_value());  // a killed daemon says nothing
  ASSERT_TRUE(gap.last_decision_t.has_value());
  EXPECT_DOUBLE_EQ(*gap.last_decision_t, before.back().t());
  EXPECT_GT(gap.duration().count(), 0);
  EXPECT_EQ(c.reconnects(), 1);
  EXPECT_EQ(c.welcome().model_id(), model_id);
  EXPECT_EQ(c.state(), ReconnectingClient::State::kConnected);

  ASSERT_OK(c.SendEnd());
  EXPECT_EQ(c.state(), ReconnectingClient::State::kEnded);
  v1::ServerMessage m;
  std::optional<v1::Goodbye> goodbye;
  for (;;) {
    r = c.Read(&m, 5000);
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    if (*r != ReconnectingClient::ReadResult::kMessage) break;
    if (m.has_decision()) after.push_back(m.decision());
    if (m.has_goodbye()) goodbye = m.goodbye();
  }
  EXPECT_EQ(*r, ReconnectingClient::ReadResult::kClosed);
  ASSERT_TRUE(goodbye.has_value());
  // The new session: nothing replayed, nothing invented.
  EXPECT_EQ(goodbye->samples_received(), sent_to_new);
  EXPECT_EQ(goodbye->decisions_sent(), after.size());
  ASSERT_FALSE(after.empty());
  const double first_block = std::floor(first_new_t / kBlockSeconds) * kBlockSeconds;
  EXPECT_DOUBLE_EQ(after.front().t(), first_block + (kWindowBlocks - 1) * kBlockSeconds);
  const std::string log = second->Log();
  EXPECT_NE(log.find("event=hello conn=1 robot=pepper-r"), std::string::npos) << log;
  EXPECT_EQ(log.find("conn=2 "), std::string::npos) << log;  // one connection: the reconnect
  EXPECT_EQ(second->Stop(), 0);
}

// Replay::kWindow: the same samples as one uninterrupted session, the daemon SIGKILLed after 3 s
// and another started on the same port meanwhile: the decisions read are that session's, each once,
// equal; the samples given while disconnected are kept, not dropped.
TEST_F(ClientReconnectTest, WithReplayASigkilledDaemonLosesNoDecisionAndRepeatsNone) {
  constexpr int kSamples = 80;  // t = 0 .. 7.9 s
  auto first = Start("replay_first", "127.0.0.1:0");
  ASSERT_NE(first, nullptr);
  const uint16_t port = first->port();
  // The reference: one session of every sample, to its end.
  std::vector<v1::Decision> reference;
  {
    ReconnectingClient ref({}, Policy(/*attempts=*/1, /*initial_ms=*/50, /*max_ms=*/50));
    ASSERT_OK(ref.Connect("127.0.0.1", port, 2000));
    ASSERT_OK(ref.Hello(testing::HelloMessage("pepper-ref").hello(), 10000));
    for (int k = 0; k < kSamples; ++k) ASSERT_OK(ref.SendSamples(Robot(k / 10.0)));
    ASSERT_OK(ref.SendEnd());
    ASSERT_TRUE(ReadAll(&ref, &reference, 5000).ok());
  }
  ASSERT_GT(reference.size(), 10u);

  ReconnectingClient c({}, Policy(/*attempts=*/100, /*initial_ms=*/50, /*max_ms=*/200),
                       ReconnectingClient::Replay::kWindow);
  ASSERT_OK(c.Connect("127.0.0.1", port, 2000));
  ASSERT_OK(c.Hello(testing::HelloMessage("pepper-replay").hello(), 10000));
  std::vector<v1::Decision> got;
  int k = 0;
  for (; k < 30; ++k) {
    ASSERT_OK(c.SendSamples(Robot(k / 10.0)));
    ASSERT_TRUE(ReadAll(&c, &got).ok());
  }
  ASSERT_TRUE(ReadAll(&c, &got, 500).ok());
  ASSERT_FALSE(got.empty());
  first->Signal(SIGKILL);
  first->Wait();
  StatusOr<ReconnectingClient::ReadResult> r = ReadAll(&c, &got, 300);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  ASSERT_TRUE(c.reconnecting());
  for (int i = 0; i < 5; ++i, ++k) ASSERT_OK(c.SendSamples(Robot(k / 10.0)));  // kept

  auto second = Start("replay_second", On(port));
  ASSERT_NE(second, nullptr);
  bool reconnected = false;
  const auto give_up = Clock::now() + std::chrono::seconds(30);
  while (Clock::now() < give_up && !reconnected) {
    r = ReadAll(&c, &got, 50);
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    reconnected = *r == ReconnectingClient::ReadResult::kReconnected;
  }
  ASSERT_TRUE(reconnected);
  EXPECT_EQ(c.last_gap()->samples_dropped, 0u);
  EXPECT_GT(c.samples_resent(), 5u);
  for (; k < kSamples; ++k) {
    ASSERT_OK(c.SendSamples(Robot(k / 10.0)));
    ASSERT_TRUE(ReadAll(&c, &got).ok());
  }
  ASSERT_OK(c.SendEnd());
  r = ReadAll(&c, &got, 5000);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(*r, ReconnectingClient::ReadResult::kClosed);
  ASSERT_EQ(got.size(), reference.size());
  for (size_t i = 0; i < got.size(); ++i) {
    EXPECT_DOUBLE_EQ(got[i].t(), reference[i].t()) << i;
    EXPECT_NEAR(got[i].p_sed(), reference[i].p_sed(), 1e-6) << "t=" << got[i].t();
  }
  EXPECT_EQ(c.replay_buffer().last_decision_t(), reference.back().t());
  EXPECT_EQ(second->Stop(), 0);
}

// SIGTERM (a rolling restart): the daemon's SHUTTING_DOWN and Goodbye end up in the Gap, not in
// the caller's loop, and the client is in a new session with the next daemon.
TEST_F(ClientReconnectTest, SigtermedDaemonIsARollingRestart) {
  auto first = Start("term_first", "127.0.0.1:0");
  ASSERT_NE(first, nullptr);
  const uint16_t port = first->port();
  ReconnectingClient c({}, Policy(/*attempts=*/100, /*initial_ms=*/50, /*max_ms=*/200));
  ASSERT_OK(c.Connect("127.0.0.1", port, 2000));
  ASSERT_OK(c.Hello(testing::HelloMessage("pepper-t").hello(), 10000));
  std::vector<v1::Decision> decisions;
  for (int k = 0; k < 20; ++k) ASSERT_OK(c.SendSamples(Robot(k / 10.0)));
  ASSERT_TRUE(ReadAll(&c, &decisions, 500).ok());
  first->Signal(SIGTERM);
  EXPECT_EQ(first->Wait(), 0);
  auto second = Start("term_second", On(port));
  ASSERT_NE(second, nullptr);
  v1::ServerMessage m;
  StatusOr<ReconnectingClient::ReadResult> r = ReconnectingClient::ReadResult::kTimeout;
  const auto give_up = Clock::now() + std::chrono::seconds(30);
  while (Clock::now() < give_up) {
    r = c.Read(&m, 100);
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    if (*r == ReconnectingClient::ReadResult::kReconnected) break;
    ASSERT_NE(*r, ReconnectingClient::ReadResult::kClosed);
    if (*r == ReconnectingClient::ReadResult::kMessage) {
      EXPECT_FALSE(m.has_error() || m.has_goodbye()) << m.DebugString();
    }
  }
  ASSERT_EQ(*r, ReconnectingClient::ReadResult::kReconnected);
  const Gap& gap = *c.last_gap();
  EXPECT_NE(gap.reason.find("shutting down"), std::string::npos) << gap.reason;
  ASSERT_TRUE(gap.goodbye.has_value());
  EXPECT_EQ(gap.goodbye->reason(), "shutting down");
  EXPECT_EQ(gap.goodbye->samples_received(), 20u);
  EXPECT_OK(c.SendSamples(Robot(10.0)));
  ASSERT_OK(c.SendEnd());
  std::optional<v1::Goodbye> goodbye;
  while (IsMessage(c.Read(&m, 5000))) {
    if (m.has_goodbye()) goodbye = m.goodbye();
  }
  ASSERT_TRUE(goodbye.has_value());
  EXPECT_EQ(goodbye->samples_received(), 1u);
  EXPECT_EQ(second->Stop(), 0);
}

// The daemon's StreamNotices reach the caller through Read like any message, absent_streams()
// follows them, and a reconnect's new session starts with none (its daemon announces again).
TEST_F(ClientReconnectTest, AbsentStreamsAreTheCurrentSessions) {
  auto first = Start("notice_first", "127.0.0.1:0", {"--stream-grace-s", "1"});
  ASSERT_NE(first, nullptr);
  const uint16_t port = first->port();
  ReconnectingClient c({}, Policy(/*attempts=*/100, /*initial_ms=*/50, /*max_ms=*/200));
  ASSERT_OK(c.Connect("127.0.0.1", port, 2000));
  ASSERT_OK(c.Hello(testing::HelloMessage("pepper-n").hello(), 10000));
  EXPECT_DOUBLE_EQ(c.welcome().stream_grace_s(), 1.0);
  for (int k = 0; k < 15; ++k) ASSERT_OK(c.SendSamples(Robot(k / 10.0)));
  v1::ServerMessage m;
  int notices = 0;
  while (notices < 3 && IsMessage(c.Read(&m, 5000))) notices += m.has_notice();
  ASSERT_EQ(notices, 3);
  EXPECT_EQ(c.absent_streams(), (std::vector<v1::Stream>{v1::STREAM_OPENFACE, v1::STREAM_OPENSMILE,
                                                         v1::STREAM_DIALOG}));
  first->Signal(SIGTERM);
  EXPECT_EQ(first->Wait(), 0);
  const std::string log = first->Log();
  EXPECT_NE(log.find("event=stream_absent"), std::string::npos) << log;
  auto second = Start("notice_second", On(port), {"--stream-grace-s", "1"});
  ASSERT_NE(second, nullptr);
  StatusOr<ReconnectingClient::ReadResult> r = ReconnectingClient::ReadResult::kTimeout;
  const auto give_up = Clock::now() + std::chrono::seconds(30);
  while (Clock::now() < give_up) {
    r = c.Read(&m, 100);
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    if (*r == ReconnectingClient::ReadResult::kReconnected) break;
  }
  ASSERT_EQ(*r, ReconnectingClient::ReadResult::kReconnected);
  EXPECT_TRUE(c.absent_streams().empty());
  ASSERT_OK(c.SendEnd());
  while (IsMessage(c.Read(&m, 5000))) {
  }
  EXPECT_EQ(second->Stop(), 0);
}

// No daemon comes back: every call fails after max_attempts, once their backoff has been waited
// (the delays a Backoff of the same seed draws), naming the attempts and the reason.
TEST_F(ClientReconnectTest, NoDaemonComesBackIsAnErrorAfterMaxAttempts) {
  auto daemon = Start("gone", "127.0.0.1:0");
  ASSERT_NE(daemon, nullptr);
  const ReconnectPolicy policy = Policy(/*attempts=*/4, /*initial_ms=*/100, /*max_ms=*/400);
  Backoff expected(policy);
  int64_t total_ms = 0;
  while (auto d = expected.Next()) total_ms += d->count();
  ReconnectingClient c({}, policy);
  ASSERT_OK(c.Connect("127.0.0.1", daemon->port(), 2000));
  ASSERT_OK(c.Hello(testing::HelloMessage("pepper-g").hello(), 10000));
  daemon->Signal(SIGKILL);
  daemon->Wait();
  v1::ServerMessage m;
  StatusOr<ReconnectingClient::ReadResult> r = ReconnectingClient::ReadResult::kTimeout;
  const auto give_up = Clock::now() + std::chrono::seconds(20);
  while (r.ok() && Clock::now() < give_up) r = c.Read(&m, 50);
  const auto failed_at = Clock::now();
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kIoError);
  EXPECT_NE(r.status().message().find("4 reconnect attempts"), std::string::npos)
      << r.status().ToString();
  EXPECT_NE(r.status().message().find("without a Goodbye"), std::string::npos)
      << r.status().ToString();
  ASSERT_TRUE(c.last_gap().has_value());
  EXPECT_EQ(c.last_gap()->attempts, 4);
  EXPECT_FALSE(c.last_gap()->restored);
  EXPECT_FALSE(c.last_gap()->last_error.empty());
  const int64_t waited =
      std::chrono::duration_cast<std::chrono::milliseconds>(failed_at - c.last_gap()->lost_at)
          .count();
  EXPECT_GE(waited, total_ms);
  EXPECT_LT(waited, total_ms + 1000);  // refused connects on loopback cost next to nothing
  EXPECT_EQ(c.state(), ReconnectingClient::State::kGivenUp);
  // The error sticks: every call says it.
  EXPECT_EQ(c.SendSamples(Robot(0)).code(), StatusCode::kIoError);
  EXPECT_EQ(c.Read(&m, 0).status().code(), StatusCode::kIoError);
}

// A reconnect refused for good (the restarted daemon wants another token) is not retried; nor is a
// fatal error in the session (a frame over the limit): the caller gets it as without the policy.
TEST_F(ClientReconnectTest, FatalRefusalsAndErrorsAreNotRetried) {
  auto write_token = [&](const std::string& name, const std::string& token) {
    const std::string path = Path(name);
    std::ofstream(path) << token << "\n";
    ::chmod(path.c_str(), 0600);
    return path;
  };
  auto first =
      Start("token_first", "127.0.0.1:0", {"--auth-token-file", write_token("token_a", "token-a")});
  ASSERT_NE(first, nullptr);
  const uint16_t port = first->port();
  ClientOptions options;
  options.auth_token = "token-a";
  const ReconnectPolicy policy = Policy(/*attempts=*/100, /*initial_ms=*/50, /*max_ms=*/200);
  {
    ReconnectingClient c(options, policy);
    ASSERT_OK(c.Connect("127.0.0.1", port, 2000));
    ASSERT_OK(c.Hello(testing::HelloMessage("pepper-f").hello(), 10000));
    // A fatal error of the session itself: delivered, then the Goodbye, then the end.
    ASSERT_OK(c.SendBytes(std::string("\xff\xff\xff\xff\x0f", 5)));
    v1::ServerMessage m;
    bool fatal = false, goodbye = false;
    StatusOr<ReconnectingClient::ReadResult> r = ReconnectingClient::ReadResult::kTimeout;
    for (r = c.Read(&m, 5000); IsMessage(r); r = c.Read(&m, 5000)) {
      fatal = fatal || (m.has_error() && m.error().fatal());
      goodbye = goodbye || m.has_goodbye();
    }
    ASSERT_TRUE(r.ok()) << r.status().ToString();
    EXPECT_EQ(*r, ReconnectingClient::ReadResult::kClosed);
    EXPECT_TRUE(fatal);
    EXPECT_TRUE(goodbye);
    EXPECT_EQ(c.state(), ReconnectingClient::State::kEnded);
    EXPECT_FALSE(c.reconnecting());
    EXPECT_FALSE(c.last_gap().has_value());
  }
  ReconnectingClient c(options, policy);
  ASSERT_OK(c.Connect("127.0.0.1", port, 2000));
  ASSERT_OK(c.Hello(testing::HelloMessage("pepper-f").hello(), 10000));
  first->Signal(SIGKILL);
  first->Wait();
  auto second =
      Start("token_second", On(port), {"--auth-token-file", write_token("token_b", "token-b")});
  ASSERT_NE(second, nullptr);
  v1::ServerMessage m;
  StatusOr<ReconnectingClient::ReadResult> r = ReconnectingClient::ReadResult::kTimeout;
  const auto give_up = Clock::now() + std::chrono::seconds(20);
  while (r.ok() && Clock::now() < give_up) r = c.Read(&m, 50);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(r.status().message().find("UNAUTHENTICATED"), std::string::npos)
      << r.status().ToString();
  EXPECT_EQ(c.last_gap()->attempts, 1);  // the first refusal ends it
  EXPECT_EQ(second->Stop(), 0);
}

// The policy off (max_attempts 0): a killed daemon is the end of the stream, as for a plain Client.
TEST_F(ClientReconnectTest, PolicyOffKeepsTheOldBehaviour) {
  auto daemon = Start("off", "127.0.0.1:0");
  ASSERT_NE(daemon, nullptr);
  ReconnectingClient c({}, ReconnectPolicy{});
  ASSERT_OK(c.Connect("127.0.0.1", daemon->port(), 2000));
  ASSERT_OK(c.Hello(testing::HelloMessage("pepper-o").hello(), 10000));
  daemon->Signal(SIGKILL);
  daemon->Wait();
  v1::ServerMessage m;
  StatusOr<ReconnectingClient::ReadResult> r = c.Read(&m, 5000);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_EQ(*r, ReconnectingClient::ReadResult::kClosed);
  EXPECT_FALSE(c.reconnecting());
  EXPECT_FALSE(c.last_gap().has_value());
  EXPECT_EQ(c.reconnects(), 0);
}

TEST_F(ClientReconnectTest, AnInvalidPolicyIsRefusedByConnect) {
  ReconnectPolicy policy;
  policy.max_attempts = 3;
  policy.jitter = 2.0;
  ReconnectingClient c({}, policy);
  const Status s = c.Connect("127.0.0.1", 1, 1000);
  EXPECT_EQ(s.code(), StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("jitter"), std::string::npos) << s.ToString();
}

}  // namespace
}  // namespace sed
