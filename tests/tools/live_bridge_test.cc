#include "live_bridge.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <stdlib.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <string>
#include <vector>

#include "tests/status_testing.h"

namespace sed {
namespace {

using ::testing::HasSubstr;
using TimePoint = BridgeClock::TimePoint;

// Time moves only when the bridge sleeps or waits for a reply; each move lets the test's writer
// append what is due, so files grow at "real rate" in no real time.
class FakeClock : public BridgeClock {
 public:
  TimePoint Now() override { return now_; }
  void SleepUntil(TimePoint t) override {
    sleeps_ms.push_back(std::chrono::duration<double, std::milli>(t - now_).count());
    if (t > now_) MoveTo(t);
  }
  void Advance(int ms) { MoveTo(now_ + std::chrono::milliseconds(ms)); }
  double seconds() const { return std::chrono::duration<double>(now_ - TimePoint{}).count(); }

  std::function<void(double)> on_move;  // called with seconds() after each move
  std::vector<double> sleeps_ms;

 private:
  void MoveTo(TimePoint t) {
    now_ = t;
    if (on_move) on_move(seconds());
  }
  TimePoint now_{};
};

// The daemon as the bridge sees it: a decision per 0.5 s block once a sample at or after the
// block's end + lateness arrives (as the real one closes blocks), a Goodbye with the counts at
// EndSession; scripted failures.
struct FakeDaemon {
  FakeClock* clock = nullptr;
  v1::Welcome welcome;
  int unreachable = 0;              // the next this many connects fail
  bool refuse = false;              // Hello: the daemon's fatal error (a bad token)
  int close_after_decisions = -1;   // once: the connection closes after this many decisions
  int unreachable_after_close = 0;  // ... and the next this many connects fail
  int notice_after_decisions = -1;  // each session: `notice` follows this many decisions
  v1::StreamNotice notice;
  int connects = 0, ends = 0, decisions_sent = 0, heartbeats = 0;
  std::vector<double> heartbeat_at;                // the clock's seconds at each heartbeat
  std::vector<std::string> sessions;               // Hello.session_id, in order
  std::vector<std::vector<v1::Sample>> received;   // per session
  std::vector<std::vector<double>> received_when;  // the clock's seconds at each sample
};

class FakeLink : public DaemonLink {
 public:
  explicit FakeLink(FakeDaemon* d) : d_(d) {}
  Status Connect(const std::string&, uint16_t, int) override {
    ++d_->connects;
    if (d_->unreachable > 0) {
      --d_->unreachable;
      return Status::IoError("connection refused");
    }
    return Status::Ok();
  }
  Status Hello(const v1::Hello& hello, int) override {
    if (d_->refuse) return Status::FailedPrecondition("UNAUTHENTICATED: bad token");
    d_->sessions.push_back(hello.session_id());
    d_->received.emplace_back();
    d_->received_when.emplace_back();
    session_ = d_->received.size() - 1;
    return Status::Ok();
  }
  const v1::Welcome& welcome() const override { return d_->welcome; }
  Status SendSamples(const v1::Samples& samples) override {
    if (closed_) return Status::IoError("broken pipe");
    for (const v1::Sample& s : samples.samples()) {
      d_->received[session_].push_back(s);
      d_->received_when[session_].push_back(d_->clock->seconds());
      if (next_block_ < 0) next_block_ = static_cast<int64_t>(std::floor(s.t() / 0.5));
      while ((next_block_ + 1) * 0.5 + d_->welcome.lateness_s() <= s.t()) Decide();
    }
    return Status::Ok();
  }
  Status SendEnd() override {
    if (closed_) return Status::IoError("broken pipe");
    ++d_->ends;
    v1::ServerMessage m;
    m.mutable_goodbye()->set_reason("end of session");
    m.mutable_goodbye()->set_decisions_sent(decisions_);
    m.mutable_goodbye()->set_samples_received(d_->received[session_].size());
    out_.push_back(m);
    return Status::Ok();
  }
  Status SendHeartbeat() override {
    if (closed_) return Status::IoError("broken pipe");
    ++d_->heartbeats;
    d_->heartbeat_at.push_back(d_->clock->seconds());
    return Status::Ok();
  }
  StatusOr<Client::ReadResult> Read(v1::ServerMessage* m, int timeout_ms) override {
    if (!out_.empty()) {
      *m = out_.front();
      out_.pop_front();
      return Client::ReadResult::kMessage;
    }
    if (closed_) return Client::ReadResult::kClosed;
    d_->clock->Advance(timeout_ms);
    return Client::ReadResult::kTimeout;
  }
  void Close() override {}

 private:
  void Decide() {
    if (closed_) return;
    v1::ServerMessage m;
    m.mutable_decision()->set_t(next_block_ * 0.5);
    m.mutable_decision()->set_t_label(next_block_ * 0.5);
    m.mutable_decision()->set_p_sed(0.25f);
    out_.push_back(m);
    ++next_block_;
    ++decisions_;
    ++d_->decisions_sent;
    if (decisions_ == d_->notice_after_decisions)
      *out_.emplace_back().mutable_notice() = d_->notice;
    if (decisions_ == d_->close_after_decisions) {
      d_->close_after_decisions = -1;
      d_->unreachable = d_->unreachable_after_close;
      closed_ = true;
    }
  }

  FakeDaemon* d_;
  size_t session_ = 0;
  std::deque<v1::ServerMessage> out_;
  bool closed_ = false;
  int64_t next_block_ = -1;
  int decisions_ = 0;
};

// A CSV file written as the clock moves: the header at `start_s`, each row once the clock reaches
// its t + start_s.
struct ScriptedFile {
  std::string path, header;
  std::vector<std::pair<double, std::string>> rows;
  double start_s = 0;
  size_t next = 0;
  bool started = false;

  void WriteDue(double now_s) {
    if (now_s < start_s) return;
    std::ofstream f(path, started ? std::ios::app : std::ios::trunc);
    if (!started) f << header << "\n";
    started = true;
    for (; next < rows.size() && rows[next].first + start_s <= now_s; ++next) {
      f << rows[next].second << "\n";
    }
  }
};

// robot.csv rows with two columns every `step` s in [from, to).
ScriptedFile RobotFile(const std::string& path, double from, double to, double step = 0.1) {
  ScriptedFile f;
  f.path = path;
  f.header = "timestamp,sonar_front,head_x";
  for (int i = 0; from + i * step < to - 1e-9; ++i) {
    const double t = from + i * step;
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.3f,%.3f,0.5", t, 1 + t / 100);
    f.rows.emplace_back(t, buf);
  }
  return f;
}

ScriptedFile DialogFile(const std::string& path, double from, double to) {
  ScriptedFile f;
  f.path = path;
  f.header = "timestamp,robot_speaking";
  for (int i = 0; from + i * 0.1 < to - 1e-9; ++i) {
    const double t = from + i * 0.1;
    f.rows.emplace_back(t, std::to_string(t) + ",1");
  }
  return f;
}

v1::StreamSchema Schema(v1::Stream stream, std::vector<std::string> columns) {
  v1::StreamSchema s;
  s.set_stream(stream);
  for (auto& c : columns) {
    s.add_values(c);
    s.add_source_columns(c);
  }
  return s;
}

class LiveBridgeTest : public ::testing::Test {
 protected:
  void SetUp() override {
    char tmpl[] = "/tmp/live_bridge_test_XXXXXX";
    ASSERT_NE(mkdtemp(tmpl), nullptr);
    dir_ = tmpl;
    daemon_.clock = &clock_;
    daemon_.welcome.set_model_id("fake");
    daemon_.welcome.set_tau(2);
    daemon_.welcome.set_lateness_s(0.5);
    *daemon_.welcome.add_schema() = Schema(v1::STREAM_ROBOT, {"sonar_front", "head_x"});
    *daemon_.welcome.add_schema() = Schema(v1::STREAM_DIALOG, {"robot_speaking"});
    log_ = open_memstream(&log_text_, &log_size_);
    out_ = open_memstream(&out_text_, &out_size_);
    clock_.on_move = [this](double now_s) {
      for (ScriptedFile* f : files_) f->WriteDue(now_s);
    };
    options_.exit_at_eof = true;
    options_.idle_ms = 1000;
    options_.quiet = true;
  }
  void TearDown() override {
    std::fclose(log_);
    std::fclose(out_);
    free(log_text_);
    free(out_text_);
    std::filesystem::remove_all(dir_);
  }

  std::string Path(const std::string& name) const { return dir_ + "/" + name; }
  void Follow(const std::string& flag, v1::Stream stream, ScriptedFile* f) {
    options_.inputs.push_back({flag, stream, f->path});
    files_.push_back(f);
  }
  StatusOr<LiveBridgeSummary> Run() {
    LiveBridgeEnv env;
    env.clock = &clock_;
    env.new_link = [this] { return std::make_unique<FakeLink>(&daemon_); };
    env.stop = [this] { return stop_at_s_ >= 0 && clock_.seconds() >= stop_at_s_ ? SIGTERM : 0; };
    env.out = out_;
    env.log = log_;
    env.seed = 7;
    for (ScriptedFile* f : files_) f->WriteDue(0);
    LiveBridge bridge(options_, std::move(env));
    auto summary = bridge.Run();
    std::fflush(log_);
    std::fflush(out_);
    return summary;
  }
  std::string log() const { return std::string(log_text_, log_size_); }
  std::string out() const { return std::string(out_text_, out_size_); }

  std::string dir_;
  FakeClock clock_;
  FakeDaemon daemon_;
  LiveBridgeOptions options_;
  std::vector<ScriptedFile*> files_;
  double stop_at_s_ = -1;
  std::FILE* log_ = nullptr;
  std::FILE* out_ = nullptr;
  char* log_text_ = nullptr;
  char* out_text_ = nullptr;
  size_t log_size_ = 0, out_size_ = 0;
};

std::vector<double> Times(const std::vector<v1::Sample>& samples) {
  std::vector<double> t;
  for (const v1::Sample& s : samples) t.push_back(s.t());
  return t;
}

TEST_F(LiveBridgeTest, AtEofEveryRowIsSentNoneLateAndTheSessionIsEnded) {
  // The robot's logger runs 0.3 s behind the dialog manager, within the lateness.
  ScriptedFile robot = RobotFile(Path("robot.csv"), 0, 10);
  robot.start_s = 0.3;
  ScriptedFile dialog = DialogFile(Path("dialog.csv"), 0.05, 10);
  Follow("robot", v1::STREAM_ROBOT, &robot);
  Follow("dialog", v1::STREAM_DIALOG, &dialog);
  options_.csv_path = Path("decisions.csv");
  auto summary = Run();
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();
  EXPECT_TRUE(summary->ended_cleanly);
  EXPECT_EQ(summary->sessions, 1);
  ASSERT_EQ(daemon_.received.size(), 1u);
  const std::vector<double> t = Times(daemon_.received[0]);
  EXPECT_EQ(t.size(), robot.rows.size() + dialog.rows.size());
  // Not in time order (the rule lets a sample leave up to the lateness ahead of the slowest
  // stream), but none is late: nothing before it reached its block's end + lateness.
  double max_t = -INFINITY;
  for (double x : t) {
    EXPECT_LT(max_t, (std::floor(x / 0.5) + 1) * 0.5 + 0.5) << "t=" << x;
    max_t = std::max(max_t, x);
  }
  EXPECT_EQ(daemon_.ends, 1);
  EXPECT_EQ(summary->decisions, daemon_.decisions_sent);
  EXPECT_GT(summary->decisions, 15);
  // Ends --idle-ms after the last row (10.3 s), in no real time.
  EXPECT_NEAR(clock_.seconds(), 9.9 + 0.3 + 1.0, 0.1);
  std::ifstream csv(Path("decisions.csv"));
  int lines = 0;
  for (std::string line; std::getline(csv, line);) ++lines;
  EXPECT_EQ(lines, 1 + summary->decisions);
  EXPECT_THAT(log(), HasSubstr("goodbye (session live): end of session"));
  EXPECT_THAT(log(), HasSubstr("robot " + robot.path + ": 100 rows, 100 samples, 0 bad rows"));
}

TEST_F(LiveBridgeTest, AStalledStreamIsNoLongerWaitedForAndResumes) {
  // The robot's logger stops at t=3 and comes back at t=8; the dialog goes on.
  ScriptedFile robot = RobotFile(Path("robot.csv"), 0, 3);
  ScriptedFile dialog = DialogFile(Path("dialog.csv"), 0.05, 12);
  Follow("robot", v1::STREAM_ROBOT, &robot);
  Follow("dialog", v1::STREAM_DIALOG, &dialog);
  ScriptedFile later = RobotFile(robot.path, 8, 12);
  clock_.on_move = [&](double now_s) {
    dialog.WriteDue(now_s);
    robot.WriteDue(now_s);
    if (now_s >= 8) {
      std::ofstream f(robot.path, std::ios::app);
      for (; later.next < later.rows.size() && later.rows[later.next].first <= now_s;
           ++later.next) {
        f << later.rows[later.next].second << "\n";
      }
    }
  };
  options_.stall_ms = 1000;
  auto summary = Run();
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();
  EXPECT_THAT(log(), HasSubstr("stream robot stalled (nothing new for 1000 ms): not waited for"));
  EXPECT_THAT(log(), HasSubstr("stream robot resumed: waited for again"));
  // Dialog samples of t=5 left about when written (held back, they would leave at t=8).
  const auto& got = daemon_.received[0];
  for (size_t i = 0; i < got.size(); ++i) {
    if (got[i].stream() == v1::STREAM_DIALOG && std::abs(got[i].t() - 5.05) < 1e-6) {
      EXPECT_LT(daemon_.received_when[0][i], 5.2);
    }
  }
}

TEST_F(LiveBridgeTest, ReconnectDelaysDoubleWithJitterUpToTheCap) {
  ScriptedFile robot = RobotFile(Path("robot.csv"), 0, 2);
  Follow("robot", v1::STREAM_ROBOT, &robot);
  daemon_.unreachable = 8;
  auto summary = Run();
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();
  ASSERT_GE(clock_.sleeps_ms.size(), 8u);
  for (int k = 1; k <= 8; ++k) {
    const double cap = std::min(kReconnectMaxMs, kReconnectFirstMs << (k - 1));
    EXPECT_GE(clock_.sleeps_ms[k - 1], cap / 2) << "attempt " << k;
    EXPECT_LE(clock_.sleeps_ms[k - 1], cap) << "attempt " << k;
  }
  EXPECT_EQ(daemon_.connects, 9);
  EXPECT_THAT(log(), HasSubstr("failed (attempt 8): connection refused; next in"));
  EXPECT_THAT(log(), HasSubstr("session live: model fake"));
  EXPECT_THAT(log(), HasSubstr("after 9 attempts"));
  EXPECT_TRUE(summary->ended_cleanly);
}

std::vector<double> CsvTimes(const std::string& path, std::set<std::string>* sessions = nullptr,
                             int* headers = nullptr) {
  std::ifstream csv(path);
  std::vector<double> t;
  for (std::string line; std::getline(csv, line);) {
    if (line.rfind("session,", 0) == 0) {
      if (headers) ++*headers;
      continue;
    }
    const size_t comma = line.find(',');
    if (sessions) sessions->insert(line.substr(0, comma));
    t.push_back(std::stod(line.substr(comma + 1)));
  }
  return t;
}

// The daemon closes after its fifth decision (t=2) and is unreachable twice: the new session, under
// the same id, is sent the window of the next decision again; the decisions it makes again are not
// reported, and every block's decision is reported once.
TEST_F(LiveBridgeTest, ALostDaemonIsSentTheWindowAgainAndNoDecisionIsLost) {
  ScriptedFile robot = RobotFile(Path("robot.csv"), 0, 20);
  Follow("robot", v1::STREAM_ROBOT, &robot);
  options_.csv_path = Path("decisions.csv");
  daemon_.close_after_decisions = 5;
  daemon_.unreachable_after_close = 2;
  auto summary = Run();
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();
  EXPECT_EQ(daemon_.sessions, (std::vector<std::string>{"live", "live"}));
  EXPECT_EQ(summary->gaps, 0);
  EXPECT_EQ(summary->reconnects, 1);
  EXPECT_EQ(summary->sessions, 1);
  EXPECT_THAT(log(), HasSubstr("lost session live: "));
  // The next decision is t=2.5's: its window (tau 2 s, 5 blocks) starts at t=0.5.
  ASSERT_EQ(daemon_.received.size(), 2u);
  ASSERT_FALSE(daemon_.received[1].empty());
  EXPECT_DOUBLE_EQ(daemon_.received[1].front().t(), 0.5);
  EXPECT_THAT(log(), HasSubstr("sending again"));
  EXPECT_THAT(log(), HasSubstr("no decision lost: t=2.5 follows t=2;"));
  // The fake daemon decides from its first block on: 0.5 .. 2 came again, not reported.
  EXPECT_EQ(summary->repeated, 4);
  const std::vector<double> t = CsvTimes(Path("decisions.csv"));
  ASSERT_FALSE(t.empty());
  for (size_t i = 0; i < t.size(); ++i) EXPECT_DOUBLE_EQ(t[i], 0.5 * i);
  EXPECT_EQ(static_cast<int64_t>(t.size()), summary->decisions);
  EXPECT_EQ(summary->decisions + summary->repeated, daemon_.decisions_sent);
  EXPECT_EQ(daemon_.heartbeats, 0);  // the fake's Welcome does not take them
}

// Every tool pauses 10 s, over three idle timeouts of 3 s: heartbeats every second keep the
// session; no reconnect.
TEST_F(LiveBridgeTest, HeartbeatsWhileEveryFileIsIdleToADaemonThatTakesThem) {
  ScriptedFile robot = RobotFile(Path("robot.csv"), 0, 2);
  for (int i = 0; i < 10; ++i) {  // t=2.0 .. 2.9, written from 12 s on
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.3f,1.0,0.5", 2.0 + 0.1 * i);
    robot.rows.emplace_back(12.0 + 0.1 * i, buf);
  }
  Follow("robot", v1::STREAM_ROBOT, &robot);
  daemon_.welcome.set_takes_heartbeat(true);
  daemon_.welcome.mutable_limits()->set_idle_timeout_ms(3000);
  options_.idle_ms = 20000;  // the pause is not the end of the files
  auto summary = Run();
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();
  EXPECT_GE(daemon_.heartbeats, 8);
  EXPECT_EQ(summary->heartbeats, daemon_.heartbeats);
  EXPECT_EQ(daemon_.sessions.size(), 1u);
  EXPECT_EQ(summary->reconnects, 0);
  // Never more than a third of the idle timeout (and a poll) without a frame.
  std::vector<double> frames = daemon_.heartbeat_at;
  frames.insert(frames.end(), daemon_.received_when[0].begin(), daemon_.received_when[0].end());
  std::sort(frames.begin(), frames.end());
  for (size_t i = 1; i < frames.size(); ++i) EXPECT_LE(frames[i] - frames[i - 1], 1.0 + 0.05);
}

TEST_F(LiveBridgeTest, AnExistingCsvIsNeverTruncatedWithoutResume) {
  ScriptedFile robot = RobotFile(Path("robot.csv"), 0, 2);
  Follow("robot", v1::STREAM_ROBOT, &robot);
  options_.csv_path = Path("decisions.csv");
  std::ofstream(options_.csv_path) << "session,t,t_label,label,p_sed\nold,1,1,0,0.5\n";
  auto summary = Run();
  ASSERT_FALSE(summary.ok());
  EXPECT_THAT(summary.status().message(), HasSubstr("--resume continues it"));
  EXPECT_EQ(daemon_.connects, 0);
  std::set<std::string> sessions;
  EXPECT_EQ(CsvTimes(options_.csv_path, &sessions), (std::vector<double>{1.0}));
}

// --resume: the CSV's session id, no sample of a block its decisions read but the next one's
// window, only decisions after its last t, one header; a half-written last line is dropped.
TEST_F(LiveBridgeTest, ResumeContinuesTheCsvsSessionAfterItsLastDecision) {
  ScriptedFile robot = RobotFile(Path("robot.csv"), 0, 8);
  Follow("robot", v1::STREAM_ROBOT, &robot);
  options_.csv_path = Path("decisions.csv");
  options_.resume = true;
  options_.session_prefix = "live-new";
  std::ofstream(options_.csv_path) << "session,t,t_label,label,p_sed\n"
                                   << "run1,0,0,0,0.25\nrun1,0.5,0.5,0,0.25\nrun1,1,1,0,0.25\n"
                                   << "run1,1.5,1.5,0,0.25\nrun1,2,2,0,0.25\nrun1,2.5,2.";
  auto summary = Run();
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();
  EXPECT_EQ(daemon_.sessions, (std::vector<std::string>{"run1"}));
  EXPECT_THAT(log(), HasSubstr("a half-written last line dropped"));
  EXPECT_THAT(log(), HasSubstr("5 decisions, the last of session run1 at t=2"));
  ASSERT_EQ(daemon_.received.size(), 1u);
  ASSERT_FALSE(daemon_.received[0].empty());
  EXPECT_DOUBLE_EQ(daemon_.received[0].front().t(), 0.5);  // t=2.5's window
  std::set<std::string> sessions;
  int headers = 0;
  const std::vector<double> t = CsvTimes(options_.csv_path, &sessions, &headers);
  EXPECT_EQ(headers, 1);
  EXPECT_EQ(sessions, (std::set<std::string>{"run1"}));
  ASSERT_GT(t.size(), 6u);
  for (size_t i = 0; i < t.size(); ++i) EXPECT_DOUBLE_EQ(t[i], 0.5 * i);
}

TEST_F(LiveBridgeTest, ARefusedHelloIsAnErrorAndNotRetried) {
  ScriptedFile robot = RobotFile(Path("robot.csv"), 0, 2);
  Follow("robot", v1::STREAM_ROBOT, &robot);
  daemon_.refuse = true;
  auto summary = Run();
  ASSERT_FALSE(summary.ok());
  EXPECT_EQ(summary.status().code(), StatusCode::kFailedPrecondition);
  EXPECT_THAT(summary.status().message(), HasSubstr("the daemon refused: UNAUTHENTICATED"));
  EXPECT_EQ(daemon_.connects, 1);
}

TEST_F(LiveBridgeTest, AHeaderWithoutAModelColumnIsAnErrorNamingTheFileAndLine) {
  ScriptedFile robot = RobotFile(Path("robot.csv"), 0, 2);
  robot.header = "timestamp,sonar_front";
  Follow("robot", v1::STREAM_ROBOT, &robot);
  auto summary = Run();
  ASSERT_FALSE(summary.ok());
  EXPECT_THAT(summary.status().message(),
              HasSubstr(robot.path + ":1: missing column 'head_x' in the header (2 columns"));
}

TEST_F(LiveBridgeTest, ABadRowIsDroppedAndCountedOrUnderStrictAnError) {
  ScriptedFile robot = RobotFile(Path("robot.csv"), 0, 2);
  robot.rows[3].second = "0.300,x,0.5";
  Follow("robot", v1::STREAM_ROBOT, &robot);
  auto summary = Run();
  ASSERT_TRUE(summary.ok());
  EXPECT_THAT(log(), HasSubstr("bad row dropped (1 in robot so far): " + robot.path +
                               ":5: column 'sonar_front'"));
  EXPECT_EQ(daemon_.received[0].size(), robot.rows.size() - 1);

  ScriptedFile again = RobotFile(Path("robot2.csv"), 0, 2);
  again.rows[3].second = "0.300,x,0.5";
  options_.inputs.clear();
  files_.clear();
  Follow("robot", v1::STREAM_ROBOT, &again);
  options_.strict = true;
  summary = Run();
  ASSERT_FALSE(summary.ok());
  EXPECT_THAT(summary.status().message(), HasSubstr(again.path + ":5: column 'sonar_front'"));
}

TEST_F(LiveBridgeTest, ARewrittenFileEndsTheSessionAndItsRowsGoToTheNextOne) {
  // The logger restarts at t=5.5: the file is truncated and written again from t=0.
  ScriptedFile robot = RobotFile(Path("robot.csv"), 0, 5);
  ScriptedFile second = RobotFile(robot.path, 0, 4, 0.1);
  second.start_s = 5.5;
  Follow("robot", v1::STREAM_ROBOT, &robot);
  files_.push_back(&second);
  auto summary = Run();
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();
  EXPECT_THAT(log(), HasSubstr(robot.path +
                               " was truncated or replaced (the tool restarted): a new session"));
  EXPECT_EQ(daemon_.sessions, (std::vector<std::string>{"live", "live.2"}));
  EXPECT_EQ(daemon_.ends, 2);
  ASSERT_EQ(daemon_.received.size(), 2u);
  EXPECT_EQ(daemon_.received[0].size(), robot.rows.size());
  // Every row of the new file, from its first, in the new session.
  std::vector<double> want;
  for (const auto& r : second.rows)
    want.push_back(std::round(r.first * 1000) / 1000);  // as written
  EXPECT_EQ(Times(daemon_.received[1]), want);
  EXPECT_TRUE(summary->ended_cleanly);
}

TEST_F(LiveBridgeTest, ToolsRestartedTogetherGiveOneNewSession) {
  // Both tools restart at t=5.5, the dialog's file a poll later than the robot's: one new session,
  // which waits for both new files (the robot's first rows are not sent ahead of the dialog's).
  ScriptedFile robot = RobotFile(Path("robot.csv"), 0, 5);
  ScriptedFile dialog = DialogFile(Path("dialog.csv"), 0.05, 5);
  ScriptedFile robot2 = RobotFile(robot.path, 0, 4);
  ScriptedFile dialog2 = DialogFile(dialog.path, 0.05, 4);
  robot2.start_s = 5.5;
  dialog2.start_s = 5.55;
  Follow("robot", v1::STREAM_ROBOT, &robot);
  Follow("dialog", v1::STREAM_DIALOG, &dialog);
  files_.push_back(&robot2);
  files_.push_back(&dialog2);
  auto summary = Run();
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();
  EXPECT_THAT(log(), HasSubstr(dialog.path + " was truncated or replaced before giving a row to "
                                             "this session (restarted with the others)"));
  EXPECT_EQ(daemon_.sessions, (std::vector<std::string>{"live", "live.2"}));
  ASSERT_EQ(daemon_.received.size(), 2u);
  EXPECT_EQ(daemon_.received[0].size(), robot.rows.size() + dialog.rows.size());
  EXPECT_EQ(daemon_.received[1].size(), robot2.rows.size() + dialog2.rows.size());
  // The new session's first sample is the robot's t=0, sent once the dialog's file began again.
  ASSERT_FALSE(daemon_.received[1].empty());
  EXPECT_EQ(daemon_.received[1][0].t(), 0.0);
  EXPECT_GE(daemon_.received_when[1][0], 5.55 + 0.05);
}

TEST_F(LiveBridgeTest, AStopRequestSendsWhatIsHeldAndEndsTheSession) {
  ScriptedFile robot = RobotFile(Path("robot.csv"), 0, 20);
  ScriptedFile dialog = DialogFile(Path("dialog.csv"), 0, 20);
  dialog.start_s = 1.0;  // more than the lateness behind: robot rows are held back
  Follow("robot", v1::STREAM_ROBOT, &robot);
  Follow("dialog", v1::STREAM_DIALOG, &dialog);
  options_.exit_at_eof = false;
  stop_at_s_ = 5;
  auto summary = Run();
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();
  EXPECT_THAT(log(), HasSubstr("SIGTERM: ending the session"));
  EXPECT_THAT(log(), HasSubstr("goodbye (session live): end of session"));
  EXPECT_TRUE(summary->ended_cleanly);
  EXPECT_EQ(daemon_.ends, 1);
  // What was held was sent: robot rows after dialog's t=4 + the lateness.
  EXPECT_NEAR(Times(daemon_.received[0]).back(), 5.0, 0.15);
  EXPECT_GE(daemon_.received[0].size() + 2, robot.next + dialog.next);
}

// A file given that does not exist: waited for (said once), then an error naming the flag and the
// path after --wait-s; a file that appears within it is read like the others, and not idle before.
TEST_F(LiveBridgeTest, AFileThatNeverAppearsIsAnErrorNamingItAfterWaitS) {
  ScriptedFile robot = RobotFile(Path("robot.csv"), 0, 20);
  Follow("robot", v1::STREAM_ROBOT, &robot);
  options_.inputs.push_back({"openface", v1::STREAM_OPENFACE, Path("typo/openface.csv")});
  options_.wait_s = 3;
  auto summary = Run();
  ASSERT_FALSE(summary.ok());
  EXPECT_EQ(summary.status().code(), StatusCode::kNotFound);
  EXPECT_THAT(summary.status().message(), HasSubstr("--openface " + Path("typo/openface.csv") +
                                                    " does not exist after waiting 3 s"));
  EXPECT_GE(clock_.seconds(), 3.0);
  EXPECT_LT(clock_.seconds(), 3.5);
  const std::string l = log();
  const std::string waiting = "waiting for " + Path("typo/openface.csv") + " (--openface)";
  ASSERT_NE(l.find(waiting), std::string::npos) << l;
  EXPECT_EQ(l.find(waiting), l.rfind(waiting)) << "said more than once:\n" << l;
}

TEST_F(LiveBridgeTest, AFileThatAppearsWithinWaitSIsWaitedForAndRead) {
  ScriptedFile robot = RobotFile(Path("robot.csv"), 0, 4);
  ScriptedFile dialog = DialogFile(Path("dialog.csv"), 0, 4);
  dialog.start_s = 2.5;  // the robot file is idle (1 s) long before the dialog file exists
  Follow("robot", v1::STREAM_ROBOT, &robot);
  Follow("dialog", v1::STREAM_DIALOG, &dialog);
  options_.wait_s = 10;
  auto summary = Run();
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();
  EXPECT_TRUE(summary->ended_cleanly);
  size_t dialog_samples = 0;
  for (const v1::Sample& s : daemon_.received[0]) dialog_samples += s.stream() == v1::STREAM_DIALOG;
  EXPECT_EQ(dialog_samples, dialog.rows.size());
  EXPECT_THAT(log(),
              HasSubstr("waiting for " + Path("dialog.csv") + " (--dialog) to appear (up to 10 s"));
  EXPECT_THAT(log(), HasSubstr(Path("dialog.csv") + " (--dialog) appeared after"));
}

// The daemon's StreamNotice is printed with the session; with --require-streams naming its stream
// it ends the run with an error naming it.
TEST_F(LiveBridgeTest, ANoticeIsPrintedAndFatalForARequiredStream) {
  daemon_.notice_after_decisions = 3;
  daemon_.notice.set_kind(v1::StreamNotice::ABSENT);
  daemon_.notice.set_stream(v1::STREAM_DIALOG);
  daemon_.notice.set_message("stream dialog: no sample for 5 s of robot time");
  ScriptedFile robot = RobotFile(Path("robot.csv"), 0, 8);
  Follow("robot", v1::STREAM_ROBOT, &robot);
  auto summary = Run();
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();
  EXPECT_TRUE(summary->ended_cleanly);
  const std::string line =
      "sed_stream: session live: stream dialog absent: stream dialog: no sample for 5 s";
  EXPECT_THAT(log(), HasSubstr(line));

  // The same run with DIALOG required and its file given but empty (the dialog manager writes
  // nothing): an error, without waiting for the files' end.
  ScriptedFile robot2 = RobotFile(Path("robot2.csv"), 0, 8);
  ScriptedFile dialog = DialogFile(Path("dialog.csv"), 0, 0);
  files_.clear();
  options_.inputs.clear();
  Follow("robot", v1::STREAM_ROBOT, &robot2);
  Follow("dialog", v1::STREAM_DIALOG, &dialog);
  ASSERT_OK(ParseRequiredStreams("robot,dialog", &options_));
  const double started = clock_.seconds();
  summary = Run();
  ASSERT_FALSE(summary.ok());
  EXPECT_THAT(summary.status().message(),
              HasSubstr("session live: stream dialog absent: stream dialog: no sample"));
  EXPECT_THAT(summary.status().message(), HasSubstr("--require-streams"));
  EXPECT_LT(clock_.seconds() - started, 6.0);
}

TEST_F(LiveBridgeTest, RequireStreamsAllNeedsAFileForEveryStreamTheModelReads) {
  daemon_.welcome.add_reads_streams(v1::STREAM_ROBOT);
  daemon_.welcome.add_reads_streams(v1::STREAM_DIALOG);
  daemon_.welcome.set_stream_grace_s(5);
  ScriptedFile robot = RobotFile(Path("robot.csv"), 0, 4);
  Follow("robot", v1::STREAM_ROBOT, &robot);
  ASSERT_OK(ParseRequiredStreams("all", &options_));
  auto summary = Run();
  ASSERT_FALSE(summary.ok());
  EXPECT_THAT(summary.status().message(),
              HasSubstr("reads stream dialog and it is required, but no --dialog file is given"));
  EXPECT_TRUE(daemon_.received[0].empty());  // refused before reading anything
  // Every stream it reads followed: the run goes as usual.
  ScriptedFile dialog = DialogFile(Path("dialog.csv"), 0, 4);
  Follow("dialog", v1::STREAM_DIALOG, &dialog);
  summary = Run();
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();
  EXPECT_TRUE(summary->ended_cleanly);
  LiveBridgeOptions o;
  Status bad = ParseRequiredStreams("dialog,camera", &o);
  EXPECT_EQ(bad.code(), StatusCode::kInvalidArgument);
  EXPECT_THAT(bad.message(), HasSubstr("'camera' is not a stream"));
}

// sed_stream --per-face's bridge of face 1 (tools/live/session_fanout.h): of a two-face OpenFace
// file it sends face 1's rows only, and every row of the other streams; its printed decisions say
// their session (label_decisions: several bridges share stdout).
TEST_F(LiveBridgeTest, AFacesBridgeSendsThatFacesRowsAndEveryOtherStreamsRows) {
  *daemon_.welcome.add_schema() = Schema(v1::STREAM_OPENFACE, {"AU01_r"});
  ScriptedFile face;
  face.path = Path("openface.csv");
  face.header = "frame, face_id, timestamp, success, AU01_r";
  for (int i = 0; i < 60; ++i) {
    const double t = i * 0.1;
    char buf[96];
    std::snprintf(buf, sizeof buf, "%d, 0, %.3f, 1, 1.0", i, t);
    face.rows.emplace_back(t, buf);
    if (i % 2 == 0) {  // face 1 is seen on every other frame
      std::snprintf(buf, sizeof buf, "%d, 1, %.3f, 1, 4.0", i, t);
      face.rows.emplace_back(t, buf);
    }
  }
  ScriptedFile robot = RobotFile(Path("robot.csv"), 0, 6);
  Follow("openface", v1::STREAM_OPENFACE, &face);
  Follow("robot", v1::STREAM_ROBOT, &robot);
  options_.face = 1;
  options_.session_prefix = "lab-face1";
  options_.label_decisions = true;
  options_.quiet = false;
  auto summary = Run();
  ASSERT_TRUE(summary.ok()) << summary.status().ToString();
  ASSERT_EQ(daemon_.received.size(), 1u);
  int openface = 0, robots = 0;
  for (const v1::Sample& s : daemon_.received[0]) {
    if (s.stream() == v1::STREAM_OPENFACE) {
      ++openface;
      EXPECT_FLOAT_EQ(s.values(0), 4.0f) << "t=" << s.t();  // face 1's value, never face 0's
    } else if (s.stream() == v1::STREAM_ROBOT) {
      ++robots;
    }
  }
  EXPECT_EQ(openface, 30);
  EXPECT_EQ(robots, static_cast<int>(robot.rows.size()));
  EXPECT_GT(summary->decisions, 0);
  EXPECT_EQ(out().rfind("lab-face1 t=", 0), 0u) << out();
  EXPECT_THAT(log(),
              HasSubstr("session lab-face1: openface " + face.path + ": 90 rows, 30 samples"));
}

}  // namespace
}  // namespace sed
