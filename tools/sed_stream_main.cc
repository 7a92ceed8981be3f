// sed_stream: the live bridge between a robot's tools and sed_daemon. Follows the files OpenFace,
// openSMILE, the robot's topic logger and its dialog manager are writing (or stdin), reads their
// raw values by the column names of Welcome.schema, merges the streams in time order within the
// session's lateness (tools/stream_merger.h) and streams them to the daemon; prints each decision
// as sed_replay does, or writes them as CSV. Survives tools restarting (a new session) and the
// daemon restarting (reconnects with backoff, reports the gap, invents nothing); SIGINT / SIGTERM
// end the session with EndSession. docs/daemon.md, "Live: sed_stream". Links the client only.
#include <signal.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "infer/client.h"
#include "infer/token_file.h"
#include "tools/csv_rows.h"
#include "tools/follow_file.h"
#include "tools/stream_merger.h"

namespace {

using Clock = std::chrono::steady_clock;

// Bad rows of a file: the first in full, then one line per this interval with the count so far.
constexpr int kBadRowLogIntervalMs = 10000;
// Reconnect backoff: first delay, cap (each delay is drawn in [d/2, d], full jitter's upper half).
constexpr int kReconnectFirstMs = 100;
constexpr int kReconnectMaxMs = 5000;
constexpr int kConnectTimeoutMs = 1000;
constexpr int kHelloTimeoutMs = 5000;
constexpr int kGoodbyeTimeoutMs = 10000;
// Samples per message: ~130 bytes each, far below kMaxFrameBytes.
constexpr size_t kMaxSamplesPerMessage = 1000;

volatile sig_atomic_t g_stop = 0;
void OnSignal(int signal) { g_stop = signal; }

double Seconds(Clock::duration d) { return std::chrono::duration<double>(d).count(); }
int64_t Millis(Clock::duration d) {
  return std::chrono::duration_cast<std::chrono::milliseconds>(d).count();
}

[[noreturn]] void Die(const std::string& message) {
  std::fprintf(stderr, "sed_stream: error: %s\n", message.c_str());
  std::exit(1);
}

struct Input {
  std::string flag;  // "openface", ...
  sed::v1::Stream stream;
  std::unique_ptr<sed::FileFollower> follower;
  std::optional<std::string> header;
  int64_t header_line = 0;
  std::optional<sed::RowParser> parser;
  double prev_t = -INFINITY;
  Clock::time_point last_growth;
  bool ended = false;  // stdin closed
  int64_t rows = 0, samples = 0, bad = 0, bad_logged = 0;
  Clock::time_point last_bad_log{};
  std::string last_bad;
};

struct Decision {
  std::string session;
  double t, t_label;
  float p_sed;
  uint32_t label;
};

class Bridge {
 public:
  Bridge(std::vector<Input> inputs, sed::ClientOptions options, std::string host, uint16_t port)
      : inputs_(std::move(inputs)),
        options_(std::move(options)),
        host_(std::move(host)),
        port_(port),
        merger_(static_cast<int>(inputs_.size()), 0.5),
        random_(std::random_device{}()) {}

  std::string robot_id = "sed_stream", session_prefix = "live", csv_path;
  double lateness_s = -1;
  int poll_ms = 25, stall_ms = 1000, idle_ms = 2000;
  bool exit_at_eof = false, strict = false, quiet = false;

  int Run();

 private:
  bool Connect();  // one attempt: connect, hello, welcome; false (logged) when it fails
  void Lost(const std::string& why);
  void ApplySchema();
  void PollInputs(bool* restart);
  void HandleLine(Input& in, int index, const sed::Line& line);
  void BadRow(Input& in, const sed::Line& line, const std::string& what);
  void UpdateWaited();
  bool AllIdle() const;
  void SendPending();
  void ReadReplies(int timeout_ms);
  void Handle(const sed::v1::ServerMessage& m);
  void EndSession();
  std::string SessionId() const {
    return sessions_ <= 1 ? session_prefix : session_prefix + "." + std::to_string(sessions_);
  }

  std::vector<Input> inputs_;
  sed::ClientOptions options_;
  std::string host_;
  uint16_t port_;
  sed::StreamMerger merger_;
  std::mt19937 random_;
  std::unique_ptr<sed::Client> client_;
  bool in_session_ = false;
  bool ever_connected_ = false;
  int sessions_ = 0;
  std::string schema_key_;
  std::map<int, sed::v1::StreamSchema> schema_;
  std::vector<sed::v1::Sample> pending_;  // released by the merger, not sent yet
  int64_t pending_dropped_ = 0;
  std::vector<std::pair<double, Clock::time_point>> sent_;  // this session: max t, when sent
  Clock::time_point start_;
  // Reconnecting.
  int attempts_ = 0;
  Clock::time_point next_attempt_{};
  Clock::time_point lost_at_{};
  bool gap_open_ = false;
  std::optional<Decision> last_decision_;
  std::string gap_from_session_;
  int gap_attempts_ = 0;
  // Totals.
  int64_t decisions_ = 0, errors_ = 0, gaps_ = 0;
  std::FILE* csv_ = nullptr;
};

bool Bridge::Connect() {
  auto client = std::make_unique<sed::Client>(options_);
  ++attempts_;
  sed::Status s = client->Connect(host_, port_, kConnectTimeoutMs);
  if (s.ok()) {
    sed::v1::Hello hello;
    hello.set_protocol_version(1);
    hello.set_robot_id(robot_id);
    ++sessions_;
    hello.set_session_id(SessionId());
    if (lateness_s >= 0) hello.set_lateness_s(lateness_s);
    s = client->Hello(hello, kHelloTimeoutMs);
    if (!s.ok()) --sessions_;
    // A refusal by the daemon itself (bad token, bad lateness) will not change by retrying.
    if (s.code() == sed::StatusCode::kFailedPrecondition) Die("the daemon refused: " + s.message());
  }
  if (!s.ok()) {
    const int cap = std::min(kReconnectMaxMs, kReconnectFirstMs << std::min(attempts_ - 1, 10));
    const int delay = std::uniform_int_distribution<int>(cap / 2, cap)(random_);
    std::fprintf(stderr, "sed_stream: connect to %s:%u failed (attempt %d): %s; next in %d ms\n",
                 host_.c_str(), port_, attempts_, s.message().c_str(), delay);
    next_attempt_ = Clock::now() + std::chrono::milliseconds(delay);
    return false;
  }
  client_ = std::move(client);
  in_session_ = true;
  sent_.clear();
  const sed::v1::Welcome& w = client_->welcome();
  std::fprintf(stderr,
               "sed_stream: session %s: model %s (tau %g s, eta %g s, threshold %.4f, lateness %g "
               "s, dialog %s)%s\n",
               SessionId().c_str(), w.model_id().c_str(), w.tau(), w.eta(), w.threshold(),
               w.lateness_s(), w.dialog_features().empty() ? "?" : w.dialog_features().c_str(),
               attempts_ > 1 ? (" after " + std::to_string(attempts_) + " attempts").c_str() : "");
  gap_attempts_ = attempts_;
  attempts_ = 0;
  merger_.set_lateness(w.lateness_s());
  ApplySchema();
  ever_connected_ = true;
  return true;
}

void Bridge::ApplySchema() {
  std::string key;
  for (const auto& s : client_->welcome().schema()) key += s.SerializeAsString();
  if (key == schema_key_) return;
  schema_key_ = key;
  schema_.clear();
  for (const auto& s : client_->welcome().schema()) schema_[s.stream()] = s;
  // Parsers follow the schema: a model with other columns (a reload) asks for other columns.
  for (Input& in : inputs_) {
    in.parser.reset();
    if (!in.header) continue;
    auto it = schema_.find(in.stream);
    if (it == schema_.end()) Die("the daemon's Welcome has no schema for stream " + in.flag);
    auto format = sed::FormatFor(it->second);
    if (!format.ok()) Die(format.status().message());
    auto parser = sed::RowParser::FromHeader(*format, *in.header);
    if (!parser.ok()) {
      Die(in.follower->path() + ":" + std::to_string(in.header_line) + ": " +
          parser.status().message());
    }
    in.parser = std::move(*parser);
  }
}

void Bridge::Lost(const std::string& why) {
  std::fprintf(stderr, "sed_stream: lost session %s: %s; reconnecting\n", SessionId().c_str(),
               why.c_str());
  if (client_) client_->Close();
  client_.reset();
  in_session_ = false;
  lost_at_ = Clock::now();
  if (!gap_open_) {
    gap_open_ = true;
    gap_from_session_ = SessionId();
  }
  next_attempt_ = Clock::now();
}

void Bridge::BadRow(Input& in, const sed::Line& line, const std::string& what) {
  const std::string where = in.follower->path() + ":" + std::to_string(line.number) + ": " + what;
  if (strict) Die(where);
  ++in.bad;
  in.last_bad = where;
  const auto now = Clock::now();
  if (in.bad == 1 || Millis(now - in.last_bad_log) >= kBadRowLogIntervalMs) {
    std::fprintf(stderr, "sed_stream: bad row dropped (%lld in %s so far): %s\n",
                 static_cast<long long>(in.bad), in.flag.c_str(), where.c_str());
    in.last_bad_log = now;
    in.bad_logged = in.bad;
  }
}

void Bridge::HandleLine(Input& in, int index, const sed::Line& line) {
  const bool blank = line.text.find_first_not_of(" \t") == std::string::npos;
  if (blank) return;
  if (!in.header) {
    in.header = line.text;
    in.header_line = line.number;
    auto it = schema_.find(in.stream);
    if (it == schema_.end()) Die("the daemon's Welcome has no schema for stream " + in.flag);
    auto format = sed::FormatFor(it->second);
    if (!format.ok()) Die(format.status().message());
    auto parser = sed::RowParser::FromHeader(*format, line.text);
    // A header without a column the model needs will not mend itself: fatal, named.
    if (!parser.ok()) {
      Die(in.follower->path() + ":" + std::to_string(line.number) + ": " +
          parser.status().message());
    }
    in.parser = std::move(*parser);
    return;
  }
  sed::RowParser::Row row;
  if (sed::Status s = in.parser->Parse(line.text, &row); !s.ok()) {
    BadRow(in, line, s.message());
    return;
  }
  if (row.t < in.prev_t) {
    char buf[128];
    std::snprintf(buf, sizeof buf, "timestamp %.6f is before the previous row's %.6f", row.t,
                  in.prev_t);
    BadRow(in, line, buf);
    return;
  }
  in.prev_t = row.t;
  ++in.rows;
  merger_.Advance(index, row.t);
  if (row.sample) {
    ++in.samples;
    merger_.Push(index, std::move(row.value));
  }
}

void Bridge::PollInputs(bool* restart) {
  std::vector<sed::Line> lines;
  for (size_t i = 0; i < inputs_.size(); ++i) {
    Input& in = inputs_[i];
    lines.clear();
    auto poll = in.follower->Read(&lines);
    if (!poll.ok()) Die(poll.status().message());
    if (poll->restarted) {
      std::fprintf(stderr,
                   "sed_stream: %s was truncated or replaced (the tool restarted): a new session "
                   "begins\n",
                   in.follower->path().c_str());
      in.header.reset();
      in.parser.reset();
      in.prev_t = -INFINITY;
      merger_.Restart(static_cast<int>(i));
      *restart = true;
    }
    if (poll->grew || poll->restarted) in.last_growth = Clock::now();
    if (poll->eof) in.ended = true;
    for (const sed::Line& line : lines) HandleLine(in, static_cast<int>(i), line);
  }
}

void Bridge::UpdateWaited() {
  const auto now = Clock::now();
  for (size_t i = 0; i < inputs_.size(); ++i) {
    Input& in = inputs_[i];
    const bool waited = !in.ended && Millis(now - in.last_growth) < stall_ms;
    if (waited == merger_.waited(static_cast<int>(i))) continue;
    merger_.SetWaited(static_cast<int>(i), waited);
    std::fprintf(
        stderr, "sed_stream: stream %s %s\n", in.flag.c_str(),
        waited ? "resumed: waited for again"
               : ("stalled (nothing new for " + std::to_string(stall_ms) + " ms): not waited for")
                     .c_str());
  }
}

bool Bridge::AllIdle() const {
  const auto now = Clock::now();
  for (const Input& in : inputs_) {
    if (!in.ended && Millis(now - in.last_growth) < idle_ms) return false;
  }
  return true;
}

void Bridge::SendPending() {
  if (!in_session_) {
    // Bounded while the daemon is away: the oldest go first, counted.
    if (pending_.size() > sed::kMaxQueuedSamples) {
      const size_t drop = pending_.size() - sed::kMaxQueuedSamples;
      pending_.erase(pending_.begin(), pending_.begin() + static_cast<std::ptrdiff_t>(drop));
      pending_dropped_ += static_cast<int64_t>(drop);
    }
    return;
  }
  size_t i = 0;
  while (i < pending_.size()) {
    sed::v1::Samples msg;
    double max_t = -INFINITY;
    for (; i < pending_.size() && static_cast<size_t>(msg.samples_size()) < kMaxSamplesPerMessage;
         ++i) {
      max_t = std::max(max_t, pending_[i].t());
      *msg.add_samples() = std::move(pending_[i]);
    }
    sent_.emplace_back(max_t, Clock::now());
    if (sed::Status s = client_->SendSamples(msg); !s.ok()) {
      // What was in that message may or may not have reached the daemon: not sent again.
      pending_.erase(pending_.begin(), pending_.begin() + static_cast<std::ptrdiff_t>(i));
      Lost("send failed: " + s.message());
      return;
    }
  }
  pending_.clear();
}

void Bridge::Handle(const sed::v1::ServerMessage& m) {
  if (m.has_decision()) {
    const sed::v1::Decision& d = m.decision();
    const auto now = Clock::now();
    const double closes = d.t() + 0.5 + client_->welcome().lateness_s();
    auto it = std::lower_bound(sent_.begin(), sent_.end(), closes,
                               [](const auto& s, double x) { return s.first < x; });
    const int64_t latency_us =
        it == sent_.end()
            ? -1
            : std::chrono::duration_cast<std::chrono::microseconds>(now - it->second).count();
    Decision r{SessionId(), d.t(), d.t_label(), d.p_sed(), d.label()};
    if (gap_open_) {
      gap_open_ = false;
      ++gaps_;
      if (last_decision_) {
        std::fprintf(stderr,
                     "sed_stream: gap: no decisions from t=%.1f (last of session %s) to t=%.1f "
                     "(first of session %s): %.1f s of stream time; daemon away %.1f s, %d "
                     "connect attempts\n",
                     last_decision_->t, gap_from_session_.c_str(), r.t, r.session.c_str(),
                     r.t - last_decision_->t, Seconds(now - lost_at_), gap_attempts_);
      } else {
        std::fprintf(stderr,
                     "sed_stream: gap: no decisions before t=%.1f (first of session %s); daemon "
                     "away %.1f s, %d connect attempts\n",
                     r.t, r.session.c_str(), Seconds(now - lost_at_), gap_attempts_);
      }
    }
    last_decision_ = r;
    ++decisions_;
    if (csv_) {
      std::fprintf(csv_, "%s,%.9g,%.9g,%u,%.9g\n", r.session.c_str(), r.t, r.t_label, r.label,
                   static_cast<double>(r.p_sed));
      std::fflush(csv_);
    }
    if (!quiet) {
      std::printf("t=%8.1f t_label=%8.1f p_sed=%.4f label=%u  latency=%6lld us\n", r.t, r.t_label,
                  r.p_sed, r.label, static_cast<long long>(latency_us));
      std::fflush(stdout);
    }
  } else if (m.has_error()) {
    ++errors_;
    std::fprintf(stderr, "sed_stream: daemon %s error %s: %s\n",
                 m.error().fatal() ? "fatal" : "non-fatal",
                 sed::v1::Error::Code_Name(m.error().code()).c_str(), m.error().message().c_str());
  } else if (m.has_goodbye()) {
    const sed::v1::Goodbye& g = m.goodbye();
    std::fprintf(stderr,
                 "sed_stream: goodbye (session %s): %s (%llu decisions, %llu samples, %llu "
                 "rejected, %llu of them late)\n",
                 SessionId().c_str(), g.reason().c_str(),
                 static_cast<unsigned long long>(g.decisions_sent()),
                 static_cast<unsigned long long>(g.samples_received()),
                 static_cast<unsigned long long>(g.samples_rejected()),
                 static_cast<unsigned long long>(g.samples_late()));
    in_session_ = false;
  }
}

void Bridge::ReadReplies(int timeout_ms) {
  sed::v1::ServerMessage m;
  while (in_session_) {
    auto r = client_->Read(&m, timeout_ms);
    if (!r.ok()) return Lost(r.status().message());
    if (*r == sed::Client::ReadResult::kTimeout) return;
    if (*r == sed::Client::ReadResult::kClosed) return Lost("the daemon closed the connection");
    Handle(m);
    timeout_ms = 0;
    // A Goodbye we did not ask for (the daemon is stopping): reconnect.
    if (!in_session_) return Lost("the daemon ended the session");
  }
}

void Bridge::EndSession() {
  if (!in_session_) return;
  if (sed::Status s = client_->SendEnd(); !s.ok()) return Lost(s.message());
  const auto deadline = Clock::now() + std::chrono::milliseconds(kGoodbyeTimeoutMs);
  sed::v1::ServerMessage m;
  while (in_session_ && Clock::now() < deadline) {
    auto r = client_->Read(&m, static_cast<int>(Millis(deadline - Clock::now())));
    if (!r.ok() || *r != sed::Client::ReadResult::kMessage) break;
    Handle(m);
  }
  if (in_session_) std::fprintf(stderr, "sed_stream: the daemon closed without goodbye\n");
  in_session_ = false;
  client_->Close();
  client_.reset();
}

int Bridge::Run() {
  start_ = Clock::now();
  if (!csv_path.empty()) {
    csv_ = csv_path == "-" ? stdout : std::fopen(csv_path.c_str(), "w");
    if (!csv_) Die("cannot write " + csv_path);
    std::fprintf(csv_, "session,t,t_label,label,p_sed\n");
  }
  // The columns come from the Welcome: nothing is read before the first session.
  while (!g_stop && !Connect()) {
    std::this_thread::sleep_until(next_attempt_);
  }
  if (g_stop) return 1;
  for (Input& in : inputs_) in.last_growth = Clock::now();
  bool finished = false;
  while (!g_stop && !finished) {
    bool restart = false;
    PollInputs(&restart);
    if (restart) {
      // The old files' rows all belong to the old session.
      merger_.ReleaseAll(&pending_);
      SendPending();
      EndSession();
      gap_open_ = false;
      next_attempt_ = Clock::now();
    }
    UpdateWaited();
    if (exit_at_eof && AllIdle()) {
      for (size_t i = 0; i < inputs_.size(); ++i) {
        sed::Line last;
        if (inputs_[i].follower->Finish(&last)) HandleLine(inputs_[i], static_cast<int>(i), last);
      }
      merger_.ReleaseAll(&pending_);
      finished = true;
    } else {
      merger_.Release(&pending_);
    }
    if (!in_session_ && Clock::now() >= next_attempt_) Connect();
    SendPending();
    if (in_session_ && !finished) {
      ReadReplies(poll_ms);
    } else if (!finished) {
      std::this_thread::sleep_for(std::chrono::milliseconds(poll_ms));
    }
  }
  if (g_stop) {
    std::fprintf(stderr, "sed_stream: %s: ending the session\n",
                 g_stop == SIGINT ? "SIGINT" : "SIGTERM");
    merger_.ReleaseAll(&pending_);
    SendPending();
  }
  // At the end of the files with the daemon away: one last try within the backoff.
  for (int i = 0; finished && !in_session_ && !g_stop && i < 20; ++i) {
    std::this_thread::sleep_until(next_attempt_);
    if (Connect()) SendPending();
  }
  const bool ended_cleanly = in_session_;
  EndSession();
  for (const Input& in : inputs_) {
    std::fprintf(stderr, "sed_stream: %s %s: %lld rows, %lld samples, %lld bad rows dropped%s%s\n",
                 in.flag.c_str(), in.follower->path().c_str(), static_cast<long long>(in.rows),
                 static_cast<long long>(in.samples), static_cast<long long>(in.bad),
                 in.bad ? "; last: " : "", in.last_bad.c_str());
  }
  std::fprintf(stderr,
               "sed_stream: summary: %lld decisions in %d sessions, %lld gaps, %lld daemon errors, "
               "%lld samples released over the queue bound, %lld dropped while the daemon was "
               "away, %.1f s\n",
               static_cast<long long>(decisions_), sessions_, static_cast<long long>(gaps_),
               static_cast<long long>(errors_), static_cast<long long>(merger_.forced()),
               static_cast<long long>(pending_dropped_ + static_cast<int64_t>(pending_.size())),
               Seconds(Clock::now() - start_));
  if (csv_ && csv_ != stdout) std::fclose(csv_);
  return ended_cleanly ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "sed_stream: follows the files a robot's tools are writing and streams them to sed_daemon"};
  std::map<std::string, std::string> paths;
  const std::pair<const char*, sed::v1::Stream> kStreams[] = {
      {"openface", sed::v1::STREAM_OPENFACE},
      {"opensmile", sed::v1::STREAM_OPENSMILE},
      {"robot", sed::v1::STREAM_ROBOT},
      {"dialog", sed::v1::STREAM_DIALOG}};
  app.add_option("--openface", paths["openface"],
                 "OpenFace FeatureExtraction CSV being written ('-' = stdin)");
  app.add_option("--opensmile", paths["opensmile"], "openSMILE LLD CSV (';', frameTime in s)");
  app.add_option("--robot", paths["robot"], "The robot's topics as robot.csv lines");
  app.add_option("--dialog", paths["dialog"],
                 "Dialog state CSV: timestamp and the DIALOG source columns of Welcome.schema "
                 "(robot_speaking,robot_speech_duration,user_speech_duration)");
  std::string daemon = "127.0.0.1:7450", token_file, csv_path, robot_id = "sed_stream",
              session = "live";
  sed::ClientOptions options;
  double lateness_s = -1;
  int poll_ms = 25, stall_ms = 1000, idle_ms = 2000;
  bool exit_at_eof = false, strict = false, quiet = false;
  app.add_option("--daemon", daemon, "Daemon address host:port")->capture_default_str();
  app.add_option("--token-file,--auth-token-file", token_file,
                 "Send this file's token in Hello (the daemon's --auth-token-file)");
  app.add_option("--tls-ca", options.tls_ca_file,
                 "TLS: verify the daemon's certificate against this CA (PEM) and the host name");
  app.add_option("--tls-server-name", options.tls_server_name,
                 "TLS: the name the daemon's certificate must have (default: the --daemon host)");
  app.add_option("--tls-cert", options.tls_cert_file, "Mutual TLS: this client's certificate");
  app.add_option("--tls-key", options.tls_key_file, "Mutual TLS: the key of --tls-cert (PEM)");
  app.add_option("--robot-id", robot_id, "Hello.robot_id")->capture_default_str();
  app.add_option("--session", session, "Session id; later sessions get .2, .3, ...")
      ->capture_default_str();
  app.add_option("--lateness-s", lateness_s, "Ask for this lateness (default: the daemon's)");
  app.add_option("--csv", csv_path, "Write the decisions as CSV: session,t,t_label,label,p_sed");
  app.add_option("--poll-ms", poll_ms, "How often the files are read")
      ->check(CLI::Range(1, 1000))
      ->capture_default_str();
  app.add_option("--stall-ms", stall_ms,
                 "A file that has not grown for this long is not waited for in the merge")
      ->check(CLI::Range(1, 3600000))
      ->capture_default_str();
  app.add_flag("--exit-at-eof", exit_at_eof,
               "End (EndSession) when every file has been idle for --idle-ms");
  app.add_option("--idle-ms", idle_ms, "With --exit-at-eof: idle time that ends a file")
      ->check(CLI::Range(1, 3600000))
      ->capture_default_str();
  app.add_flag("--strict", strict, "A bad row is fatal (default: dropped, counted, logged)");
  app.add_flag("--quiet", quiet, "Do not print each decision");
  CLI11_PARSE(app, argc, argv);

  std::vector<Input> inputs;
  int stdin_users = 0;
  for (const auto& [flag, stream] : kStreams) {
    const std::string& path = paths[flag];
    if (path.empty()) continue;
    stdin_users += path == "-";
    Input in;
    in.flag = flag;
    in.stream = stream;
    in.follower = std::make_unique<sed::FileFollower>(path);
    inputs.push_back(std::move(in));
  }
  if (inputs.empty()) Die("nothing to follow: give --openface, --opensmile, --robot or --dialog");
  if (stdin_users > 1) Die("'-' (stdin) can be given to one file only");
  std::string host;
  uint16_t port = 0;
  if (sed::Status s = sed::ParseHostPort(daemon, &host, &port); !s.ok()) {
    Die("--daemon " + s.message());
  }
  if (options.tls_ca_file.empty() &&
      !(options.tls_server_name.empty() && options.tls_cert_file.empty() &&
        options.tls_key_file.empty())) {
    Die("--tls-server-name, --tls-cert and --tls-key need --tls-ca");
  }
  if (options.tls_cert_file.empty() != options.tls_key_file.empty()) {
    Die("--tls-cert and --tls-key go together");
  }
  std::string error;
  if (!token_file.empty() && !sed::ReadTokenFile(token_file, &options.auth_token, &error)) {
    Die("--token-file: " + error);
  }
  struct sigaction sa {};
  sa.sa_handler = OnSignal;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGINT, &sa, nullptr);
  sigaction(SIGTERM, &sa, nullptr);
  signal(SIGPIPE, SIG_IGN);

  Bridge bridge(std::move(inputs), options, host, port);
  bridge.robot_id = robot_id;
  bridge.session_prefix = session;
  bridge.csv_path = csv_path;
  bridge.lateness_s = lateness_s;
  bridge.poll_ms = poll_ms;
  bridge.stall_ms = stall_ms;
  bridge.idle_ms = idle_ms;
  bridge.exit_at_eof = exit_at_eof;
  bridge.strict = strict;
  bridge.quiet = quiet;
  return bridge.Run();
}
