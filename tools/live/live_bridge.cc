#include "live_bridge.h"

#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <csignal>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <optional>
#include <thread>

#include "csv_rows.h"
#include "sedmon/bad_rows.h"
#include "sedmon/csv_lexer.h"

namespace sed {

namespace {

double Seconds(std::chrono::steady_clock::duration d) {
  return std::chrono::duration<double>(d).count();
}
std::string Num(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", x);
  return buf;
}
int64_t Millis(std::chrono::steady_clock::duration d) {
  return std::chrono::duration_cast<std::chrono::milliseconds>(d).count();
}

class SteadyClock : public BridgeClock {
 public:
  TimePoint Now() override { return std::chrono::steady_clock::now(); }
  void SleepUntil(TimePoint t) override { std::this_thread::sleep_until(t); }
};

class ClientLink : public DaemonLink {
 public:
  explicit ClientLink(const ClientOptions& options) : client_(options) {}
  Status Connect(const std::string& host, uint16_t port, int timeout_ms) override {
    return client_.Connect(host, port, timeout_ms);
  }
  Status Hello(const v1::Hello& hello, int timeout_ms) override {
    return client_.Hello(hello, timeout_ms);
  }
  const v1::Welcome& welcome() const override { return client_.welcome(); }
  Status SendSamples(const v1::Samples& samples) override { return client_.SendSamples(samples); }
  Status SendEnd() override { return client_.SendEnd(); }
  Status SendHeartbeat() override {
    v1::ClientMessage m;
    m.mutable_heartbeat();
    return client_.Send(m);
  }
  StatusOr<Client::ReadResult> Read(v1::ServerMessage* message, int timeout_ms) override {
    return client_.Read(message, timeout_ms);
  }
  void Close() override { client_.Close(); }

 private:
  Client client_;
};

}  // namespace

BridgeClock* BridgeClock::Steady() {
  static BridgeClock* clock = new SteadyClock;
  return clock;
}

std::unique_ptr<DaemonLink> NewClientLink(const ClientOptions& options) {
  return std::make_unique<ClientLink>(options);
}

struct LiveBridge::Input {
  std::string flag;
  v1::Stream stream;
  std::unique_ptr<FileFollower> follower;
  std::optional<std::string> header;
  int64_t header_line = 0;
  std::optional<RowParser> parser;
  double prev_t = -INFINITY;
  Clock::time_point last_growth;
  bool ended = false;                           // stdin closed
  bool appeared = false, waiting_said = false;  // the file existed once; "waiting" was printed
  // Rows read since the last restart that began a session: a file rewritten before giving one
  // was restarted together with the one that began it, and joins that session.
  int64_t timeline_rows = 0;
  int64_t rows = 0, samples = 0, bad = 0, bad_logged = 0;
  Clock::time_point last_bad_log{};
  std::string last_bad;
};

Status ParseRequiredStreams(const std::string& text, LiveBridgeOptions* options) {
  options->required_streams.clear();
  options->require_all = false;
  if (text == "all") {
    options->require_all = true;
    return Status::Ok();
  }
  const std::pair<const char*, v1::Stream> kNames[] = {{"openface", v1::STREAM_OPENFACE},
                                                       {"opensmile", v1::STREAM_OPENSMILE},
                                                       {"robot", v1::STREAM_ROBOT},
                                                       {"dialog", v1::STREAM_DIALOG}};
  size_t at = 0;
  while (at <= text.size()) {
    const size_t comma = std::min(text.find(',', at), text.size());
    const std::string word = text.substr(at, comma - at);
    bool known = false;
    for (const auto& [name, stream] : kNames) {
      if (word == name) {
        known = true;
        options->required_streams.push_back(stream);
      }
    }
    if (!known) {
      return Status::InvalidArgument("'" + word +
                                     "' is not a stream: expected all, or a comma-separated list "
                                     "of openface, opensmile, robot, dialog");
    }
    at = comma + 1;
  }
  return Status::Ok();
}

LiveBridge::LiveBridge(LiveBridgeOptions options, LiveBridgeEnv env)
    : options_(std::move(options)),
      env_(std::move(env)),
      merger_(static_cast<int>(options_.inputs.size()), 0.5),
      random_(env_.seed ? *env_.seed : std::random_device{}()) {
  for (const LiveInput& li : options_.inputs) {
    Input in;
    in.flag = li.flag;
    in.stream = li.stream;
    in.follower = std::make_unique<FileFollower>(li.path);
    inputs_.push_back(std::move(in));
  }
}

LiveBridge::~LiveBridge() {
  if (csv_ && csv_ != env_.out) std::fclose(csv_);
}

std::string LiveBridge::SessionId() const {
  return sessions_ <= 1 ? options_.session_prefix
                        : options_.session_prefix + "." + std::to_string(sessions_);
}

Status LiveBridge::Connect(bool* connected) {
  *connected = false;
  std::unique_ptr<DaemonLink> client = env_.new_link();
  ++attempts_;
  Status s = client->Connect(options_.host, options_.port, kConnectTimeoutMs);
  if (s.ok()) {
    v1::Hello hello;
    hello.set_protocol_version(1);
    hello.set_robot_id(options_.robot_id);
    // A reconnect goes on with the session's id: the replay makes it the same timeline.
    if (new_timeline_) ++sessions_;
    hello.set_session_id(SessionId());
    if (options_.lateness_s >= 0) hello.set_lateness_s(options_.lateness_s);
    // After a reconnect the replay resends whole blocks: the daemon then flags partial only the
    // windows that hold a block from before them (Decision.partial).
    if (!new_timeline_) {
      if (std::optional<double> from = replay_.complete_from_t()) hello.set_complete_from_t(*from);
    }
    s = client->Hello(hello, kHelloTimeoutMs);
    if (!s.ok() && new_timeline_) --sessions_;
    // A refusal by the daemon itself (bad token, bad lateness) will not change by retrying.
    if (s.code() == StatusCode::kFailedPrecondition) {
      return Status::FailedPrecondition("the daemon refused: " + s.message());
    }
  }
  if (!s.ok()) {
    const int cap = std::min(kReconnectMaxMs, kReconnectFirstMs << std::min(attempts_ - 1, 10));
    const int delay = std::uniform_int_distribution<int>(cap / 2, cap)(random_);
    std::fprintf(env_.log, "sed_stream: connect to %s:%u failed (attempt %d): %s; next in %d ms\n",
                 options_.host.c_str(), options_.port, attempts_, s.message().c_str(), delay);
    next_attempt_ = Now() + std::chrono::milliseconds(delay);
    return Status::Ok();
  }
  client_ = std::move(client);
  in_session_ = true;
  sent_.clear();
  last_sent_ = Now();
  const bool reconnect = !new_timeline_;
  new_timeline_ = false;
  const v1::Welcome& w = client_->welcome();
  std::fprintf(env_.log,
               "sed_stream: session %s: model %s (tau %g s, eta %g s, threshold %.4f, lateness %g "
               "s, dialog %s)%s\n",
               SessionId().c_str(), w.model_id().c_str(), w.tau(), w.eta(), w.threshold(),
               w.lateness_s(), w.dialog_features().empty() ? "?" : w.dialog_features().c_str(),
               attempts_ > 1 ? (" after " + std::to_string(attempts_) + " attempts").c_str() : "");
  gap_attempts_ = attempts_;
  attempts_ = 0;
  merger_.set_lateness(w.lateness_s());
  *connected = true;
  replay_.Configure(w);
  if (resume_t_ && !replay_.last_decision_t()) {
    replay_.Decided(*resume_t_);  // the CSV's decisions: their blocks are not sent again
    std::fprintf(env_.log,
                 "sed_stream: --resume: session %s goes on after t=%.1f, the last decision of %s "
                 "(samples of blocks before t=%.1f are not sent)\n",
                 SessionId().c_str(), *resume_t_, options_.csv_path.c_str(),
                 static_cast<double>(replay_.keep_from_block()) * w.block_seconds());
  }
  SED_RETURN_IF_ERROR(CheckRequiredInputs());
  SED_RETURN_IF_ERROR(ApplySchema());
  if (reconnect) {
    reconnected_at_ = Now();
    ++reconnects_;
    // The window of the next decision not received, in the order first sent: the new session
    // makes the decisions the lost one had not delivered, equal to its own (replay_buffer.h).
    const std::vector<v1::Sample> again(replay_.samples().begin(), replay_.samples().end());
    std::fprintf(env_.log,
                 "sed_stream: session %s: sending again %zu samples%s (the window of the next "
                 "decision and the samples since)\n",
                 SessionId().c_str(), again.size(),
                 again.empty() ? "" : (" from t=" + Num(again.front().t())).c_str());
    resent_ += static_cast<int64_t>(again.size());
    SendAll(again);
  }
  return Status::Ok();
}

bool LiveBridge::Required(v1::Stream stream) const {
  if (options_.require_all) {
    const auto& reads = client_->welcome().reads_streams();
    // A daemon before notices names no streams: all four, then.
    return reads.empty() || std::find(reads.begin(), reads.end(), stream) != reads.end();
  }
  const auto& r = options_.required_streams;
  return std::find(r.begin(), r.end(), stream) != r.end();
}

Status LiveBridge::CheckRequiredInputs() {
  if (!options_.require_all && options_.required_streams.empty()) return Status::Ok();
  for (v1::Stream stream :
       {v1::STREAM_ROBOT, v1::STREAM_OPENFACE, v1::STREAM_OPENSMILE, v1::STREAM_DIALOG}) {
    if (!Required(stream)) continue;
    const bool followed = std::any_of(inputs_.begin(), inputs_.end(),
                                      [stream](const Input& in) { return in.stream == stream; });
    if (followed) continue;
    std::string name = v1::Stream_Name(stream).substr(7);
    for (char& c : name) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return Status::FailedPrecondition("--require-streams: the model " +
                                      client_->welcome().model_id() + " reads stream " + name +
                                      " and it is required, but no --" + name + " file is given");
  }
  if (client_->welcome().stream_grace_s() <= 0) {
    std::fprintf(env_.log,
                 "sed_stream: warning: the daemon sends no stream notices (its --stream-grace-s is "
                 "0 or it predates them): --require-streams cannot see a stream go absent\n");
  }
  return Status::Ok();
}

Status LiveBridge::CheckFilesAppeared() {
  const auto now = Now();
  for (Input& in : inputs_) {
    if (in.appeared || in.follower->path() == "-") continue;
    if (in.follower->exists()) {
      in.appeared = true;
      if (in.waiting_said) {
        std::fprintf(env_.log, "sed_stream: %s (--%s) appeared after %.1f s\n",
                     in.follower->path().c_str(), in.flag.c_str(), Seconds(now - reading_since_));
      }
      continue;
    }
    if (options_.wait_s > 0 && Seconds(now - reading_since_) >= options_.wait_s) {
      return Status::NotFound("--" + in.flag + " " + in.follower->path() + " does not exist " +
                              "after waiting " + Num(options_.wait_s) +
                              " s (--wait-s): check the path, or start the tool that writes it");
    }
    if (!in.waiting_said) {
      in.waiting_said = true;
      std::fprintf(env_.log, "sed_stream: waiting for %s (--%s) to appear (%s)\n",
                   in.follower->path().c_str(), in.flag.c_str(),
                   options_.wait_s > 0 ? ("up to " + Num(options_.wait_s) + " s, --wait-s").c_str()
                                       : "for ever, --wait-s 0");
    }
  }
  return Status::Ok();
}

Status LiveBridge::ParserFor(Input& in, int64_t header_line) {
  auto it = schema_.find(in.stream);
  if (it == schema_.end()) {
    return Status::FailedPrecondition("the daemon's Welcome has no schema for stream " + in.flag);
  }
  auto format = FormatFor(it->second);
  if (!format.ok()) return format.status();
  format->face = options_.face;
  auto parser = RowParser::FromHeader(*format, *in.header);
  // A header without a column the model needs will not mend itself: fatal, named.
  if (!parser.ok()) {
    return Status::InvalidArgument(in.follower->path() + ":" + std::to_string(header_line) + ": " +
                                   parser.status().message());
  }
  in.parser = std::move(*parser);
  return Status::Ok();
}

Status LiveBridge::ApplySchema() {
  std::string key;
  for (const auto& s : client_->welcome().schema()) key += s.SerializeAsString();
  if (key == schema_key_) return Status::Ok();
  schema_key_ = key;
  schema_.clear();
  for (const auto& s : client_->welcome().schema()) schema_[s.stream()] = s;
  // Parsers follow the schema: a model with other columns (a reload) asks for other columns.
  for (Input& in : inputs_) {
    in.parser.reset();
    if (in.header) SED_RETURN_IF_ERROR(ParserFor(in, in.header_line));
  }
  return Status::Ok();
}

void LiveBridge::Lost(const std::string& why) {
  std::fprintf(env_.log, "sed_stream: lost session %s: %s; reconnecting\n", SessionId().c_str(),
               why.c_str());
  if (client_) client_->Close();
  client_.reset();
  in_session_ = false;
  lost_at_ = Now();
  if (!gap_open_) {
    gap_open_ = true;
    gap_from_session_ = SessionId();
  }
  next_attempt_ = Now();
}

Status LiveBridge::BadRow(Input& in, const Line& line, const std::string& what) {
  const std::string where = in.follower->path() + ":" + std::to_string(line.number) + ": " + what;
  if (options_.strict) return Status::InvalidArgument(where);
  ++in.bad;
  in.last_bad = where;
  const auto now = Now();
  if (in.bad == 1 || Millis(now - in.last_bad_log) >= kBadRowLogIntervalMs) {
    std::fprintf(env_.log, "sed_stream: bad row dropped (%lld in %s so far): %s\n",
                 static_cast<long long>(in.bad), in.flag.c_str(), where.c_str());
    in.last_bad_log = now;
    in.bad_logged = in.bad;
  }
  return Status::Ok();
}

Status LiveBridge::HandleLine(Input& in, int index, const Line& line) {
  // The corpus reader's rules (sedmon/csv_lexer.h): a BOM before the first line is dropped, and a
  // blank line is skipped wherever it is.
  const std::string_view text =
      line.number == 1 ? StripUtf8Bom(line.text) : std::string_view(line.text);
  if (IsBlankCsvLine(text)) return Status::Ok();
  if (!in.header) {
    in.header = std::string(text);
    in.header_line = line.number;
    return ParserFor(in, line.number);
  }
  RowParser::Row row;
  if (Status s = in.parser->Parse(line.text, &row); !s.ok()) return BadRow(in, line, s.message());
  // The one bad-row rule (sedmon/bad_rows.h), which predict --skip-bad-rows applies too.
  if (Status order = CheckRowTime(in.parser->format().time_column, row.t, in.prev_t); !order.ok())
    return BadRow(in, line, order.message());
  in.prev_t = row.t;
  ++in.rows;
  ++in.timeline_rows;
  merger_.Advance(index, row.t);
  if (row.sample) {
    ++in.samples;
    merger_.Push(index, std::move(row.value));
  }
  return Status::Ok();
}

Status LiveBridge::PollInputs(bool* restart) {
  std::vector<Line> lines;
  for (size_t i = 0; i < inputs_.size(); ++i) {
    Input& in = inputs_[i];
    lines.clear();
    auto poll = in.follower->Read(&lines);
    if (!poll.ok()) return poll.status();
    if (poll->restarted && in.timeline_rows == 0) {
      std::fprintf(env_.log,
                   "sed_stream: %s was truncated or replaced before giving a row to this session "
                   "(restarted with the others): read again from its header\n",
                   in.follower->path().c_str());
      merger_.Restart(static_cast<int>(i));
    } else if (poll->restarted) {
      std::fprintf(env_.log,
                   "sed_stream: %s was truncated or replaced (the tool restarted): a new session "
                   "begins\n",
                   in.follower->path().c_str());
      // Released before the new file's lines below are read: what is queued now, of every
      // stream, is the old session's. Every stream's position starts again, so the new session
      // waits for each stream's first row on the new timeline (or its stall).
      merger_.ReleaseAll(&pending_);
      for (size_t j = 0; j < inputs_.size(); ++j) {
        merger_.Restart(static_cast<int>(j));
        inputs_[j].timeline_rows = 0;
      }
      *restart = true;
    }
    if (poll->restarted) {
      in.header.reset();
      in.parser.reset();
      in.prev_t = -INFINITY;
    }
    if (poll->grew || poll->restarted) in.last_growth = Now();
    if (poll->eof) in.ended = true;
    for (const Line& line : lines) SED_RETURN_IF_ERROR(HandleLine(in, static_cast<int>(i), line));
  }
  return Status::Ok();
}

void LiveBridge::UpdateWaited() {
  const auto now = Now();
  for (size_t i = 0; i < inputs_.size(); ++i) {
    Input& in = inputs_[i];
    const bool waited = !in.ended && Millis(now - in.last_growth) < options_.stall_ms;
    if (waited == merger_.waited(static_cast<int>(i))) continue;
    merger_.SetWaited(static_cast<int>(i), waited);
    std::fprintf(env_.log, "sed_stream: stream %s %s\n", in.flag.c_str(),
                 waited ? "resumed: waited for again"
                        : ("stalled (nothing new for " + std::to_string(options_.stall_ms) +
                           " ms): not waited for")
                              .c_str());
  }
}

bool LiveBridge::AllIdle() const {
  const auto now = Now();
  for (const Input& in : inputs_) {
    // A file still waited for (CheckFilesAppeared) is not at its end.
    if (!in.appeared && in.follower->path() != "-") return false;
    if (!in.ended && Millis(now - in.last_growth) < options_.idle_ms) return false;
  }
  return true;
}

void LiveBridge::SendPending() {
  // Every sample released goes to the replay buffer, sent or not: while the daemon is away the
  // buffer is the queue (bounded, the oldest whole blocks dropped first), sent on reconnect.
  std::vector<v1::Sample> send;
  send.reserve(pending_.size());
  for (v1::Sample& sample : pending_) {
    if (replay_.Add(sample) && in_session_) send.push_back(std::move(sample));
  }
  pending_.clear();
  if (in_session_) SendAll(send);
}

bool LiveBridge::SendAll(const std::vector<v1::Sample>& samples) {
  size_t i = 0;
  while (in_session_ && i < samples.size()) {
    v1::Samples msg;
    double max_t = -INFINITY;
    for (; i < samples.size() && static_cast<size_t>(msg.samples_size()) < kMaxSamplesPerMessage;
         ++i) {
      max_t = std::max(max_t, samples[i].t());
      *msg.add_samples() = samples[i];
    }
    sent_.emplace_back(max_t, Now());
    last_sent_ = Now();
    // What was in that message may or may not have reached the daemon: the replay buffer has it
    // for the next session.
    if (Status s = client_->SendSamples(msg); !s.ok()) {
      Lost("send failed: " + s.message());
      return false;
    }
  }
  return in_session_;
}

void LiveBridge::Heartbeat() {
  if (!in_session_ || !client_->welcome().takes_heartbeat()) return;
  const uint32_t idle_ms = client_->welcome().limits().idle_timeout_ms();
  if (idle_ms == 0) return;
  const auto every = std::chrono::milliseconds(
      std::max<uint32_t>(idle_ms / kHeartbeatsPerIdleTimeout, static_cast<uint32_t>(1)));
  if (Now() - last_sent_ < every) return;
  last_sent_ = Now();
  ++heartbeats_;
  if (Status s = client_->SendHeartbeat(); !s.ok()) Lost("heartbeat failed: " + s.message());
}

void LiveBridge::Handle(const v1::ServerMessage& m) {
  if (m.has_decision()) {
    const v1::Decision& d = m.decision();
    const auto now = Now();
    const double closes = d.t() + 0.5 + client_->welcome().lateness_s();
    auto it = std::lower_bound(sent_.begin(), sent_.end(), closes,
                               [](const auto& s, double x) { return s.first < x; });
    const int64_t latency_us =
        it == sent_.end()
            ? -1
            : std::chrono::duration_cast<std::chrono::microseconds>(now - it->second).count();
    // A decision the session made again after a replay (or one a --resume's CSV has): reported
    // once.
    if (!replay_.Decided(d.t())) {
      ++repeated_;
      return;
    }
    Decision r{SessionId(), d.t(), d.t_label(), d.p_sed(), d.label()};
    const double block =
        client_->welcome().block_seconds() > 0 ? client_->welcome().block_seconds() : 0.5;
    // None lost: the next block's decision after the last one, or the timeline's first with every
    // sample since its start kept.
    const bool none_lost =
        last_decision_ ? r.t - last_decision_->t < 1.5 * block : replay_.dropped() == 0;
    if (gap_open_ && none_lost) {
      gap_open_ = false;
      std::fprintf(env_.log,
                   "sed_stream: session %s: no decision lost: t=%.1f follows t=%s; the daemon was "
                   "unreachable %.1f s (%d connect attempts)\n",
                   r.session.c_str(), r.t,
                   last_decision_ ? Num(last_decision_->t).c_str() : "(none before)",
                   Seconds(reconnected_at_ - lost_at_), gap_attempts_);
    } else if (gap_open_) {
      gap_open_ = false;
      ++gaps_;
      // "Unreachable": from the loss to the reconnect's Welcome, not to this decision (which
      // waits for the tools: a pause of theirs is not the daemon's absence).
      if (last_decision_) {
        std::fprintf(env_.log,
                     "sed_stream: gap: no decisions from t=%.1f (last of session %s) to t=%.1f "
                     "(first of session %s): %.1f s of stream time; the daemon was unreachable "
                     "%.1f s, %d connect attempts; %llu samples dropped while it was\n",
                     last_decision_->t, gap_from_session_.c_str(), r.t, r.session.c_str(),
                     r.t - last_decision_->t, Seconds(reconnected_at_ - lost_at_), gap_attempts_,
                     static_cast<unsigned long long>(replay_.dropped()));
      } else {
        std::fprintf(env_.log,
                     "sed_stream: gap: no decisions before t=%.1f (first of session %s); the "
                     "daemon was unreachable %.1f s, %d connect attempts\n",
                     r.t, r.session.c_str(), Seconds(reconnected_at_ - lost_at_), gap_attempts_);
      }
    }
    last_decision_ = r;
    ++decisions_;
    if (csv_) {
      std::fprintf(csv_, "%s,%.9g,%.9g,%u,%.9g", r.session.c_str(), r.t, r.t_label, r.label,
                   static_cast<double>(r.p_sed));
      std::fprintf(csv_, "%s\n", ProvenanceCsvFields(d).c_str());
      std::fflush(csv_);
    }
    if (!options_.quiet) {
      // One call per line: bridges on other threads print to the same stream.
      const std::string label = options_.label_decisions ? r.session + " " : "";
      std::fprintf(env_.out, "%st=%8.1f t_label=%8.1f p_sed=%.4f label=%u  latency=%6lld us\n",
                   label.c_str(), r.t, r.t_label, r.p_sed, r.label,
                   static_cast<long long>(latency_us));
      std::fflush(env_.out);
    }
  } else if (m.has_error()) {
    ++errors_;
    std::fprintf(env_.log, "sed_stream: daemon %s error %s: %s\n",
                 m.error().fatal() ? "fatal" : "non-fatal",
                 v1::Error::Code_Name(m.error().code()).c_str(), m.error().message().c_str());
  } else if (m.has_notice()) {
    const v1::StreamNotice& n = m.notice();
    std::fprintf(env_.log, "sed_stream: session %s: %s\n", SessionId().c_str(),
                 DescribeNotice(n).c_str());
    if (n.kind() == v1::StreamNotice::ABSENT && Required(n.stream()) && fatal_.ok()) {
      fatal_ = Status::FailedPrecondition("session " + SessionId() + ": " + DescribeNotice(n) +
                                          " (--require-streams makes it fatal)");
    }
  } else if (m.has_goodbye()) {
    const v1::Goodbye& g = m.goodbye();
    std::fprintf(env_.log,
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

void LiveBridge::ReadReplies(int timeout_ms) {
  v1::ServerMessage m;
  while (in_session_) {
    auto r = client_->Read(&m, timeout_ms);
    if (!r.ok()) return Lost(r.status().message());
    if (*r == Client::ReadResult::kTimeout) return;
    if (*r == Client::ReadResult::kClosed) return Lost("the daemon closed the connection");
    Handle(m);
    timeout_ms = 0;
    // A Goodbye we did not ask for (the daemon is stopping): reconnect.
    if (!in_session_) return Lost("the daemon ended the session");
  }
}

void LiveBridge::EndSession() {
  if (!in_session_) return;
  if (Status s = client_->SendEnd(); !s.ok()) return Lost(s.message());
  const auto deadline = Now() + std::chrono::milliseconds(kGoodbyeTimeoutMs);
  v1::ServerMessage m;
  while (in_session_ && Now() < deadline) {
    auto r = client_->Read(&m, static_cast<int>(Millis(deadline - Now())));
    if (!r.ok() || *r != Client::ReadResult::kMessage) break;
    Handle(m);
  }
  if (in_session_) std::fprintf(env_.log, "sed_stream: the daemon closed without goodbye\n");
  in_session_ = false;
  client_->Close();
  client_.reset();
}

void LiveBridge::PrintTotals() {
  // Several bridges share the log (tools/live/session_fanout.h): each total says whose it is.
  const std::string whose = options_.label_decisions ? "session " + SessionId() + ": " : "";
  for (const Input& in : inputs_) {
    std::fprintf(env_.log,
                 "sed_stream: %s%s %s: %lld rows, %lld samples, %lld bad rows dropped%s%s\n",
                 whose.c_str(), in.flag.c_str(), in.follower->path().c_str(),
                 static_cast<long long>(in.rows), static_cast<long long>(in.samples),
                 static_cast<long long>(in.bad), in.bad ? "; last: " : "", in.last_bad.c_str());
  }
  std::fprintf(
      env_.log,
      "sed_stream: %ssummary: %lld decisions in %d sessions, %lld gaps, %lld daemon errors, "
      "%lld samples released over the queue bound, %lld dropped while the daemon was "
      "away; %lld reconnects, %lld samples sent again, %lld decisions made again not "
      "reported, %lld heartbeats; %.1f s\n",
      whose.c_str(), static_cast<long long>(decisions_), sessions_, static_cast<long long>(gaps_),
      static_cast<long long>(errors_), static_cast<long long>(merger_.forced()),
      static_cast<long long>(replay_.dropped()), static_cast<long long>(reconnects_),
      static_cast<long long>(resent_), static_cast<long long>(repeated_),
      static_cast<long long>(heartbeats_), Seconds(Now() - start_));
}

Status LiveBridge::OpenCsv() {
  const std::string& path = options_.csv_path;
  const std::string header_line =
      std::string("session,t,t_label,decision,p_sed") + kProvenanceCsvColumns + "\n";
  if (path == "-") {
    csv_ = env_.out;
    std::fputs(header_line.c_str(), csv_);
    return Status::Ok();
  }
  std::string text;
  if (std::ifstream in(path, std::ios::binary); in) {
    text.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  if (text.empty()) {
    if (options_.resume) {
      std::fprintf(env_.log, "sed_stream: --resume: %s is absent or empty: a new session, %s\n",
                   path.c_str(), options_.session_prefix.c_str());
    }
    csv_ = std::fopen(path.c_str(), "w");
    if (!csv_) return Status::IoError("cannot write " + path);
    std::fputs(header_line.c_str(), csv_);
    return Status::Ok();
  }
  if (!options_.resume) {
    return Status::FailedPrecondition(
        "--csv " + path +
        " exists and is not empty: --resume continues it (its session, after its last decision); "
        "sed_stream never truncates a --csv (remove it, or give another)");
  }
  // Whole lines only: a row cut by a kill is dropped from the file before appending.
  const size_t whole = text.rfind('\n') == std::string::npos ? 0 : text.rfind('\n') + 1;
  if (whole < text.size()) {
    std::fprintf(env_.log, "sed_stream: --resume: %s: a half-written last line dropped\n",
                 path.c_str());
    if (::truncate(path.c_str(), static_cast<off_t>(whole)) != 0) {
      return Status::IoError("--resume: cannot truncate the half-written last line of " + path);
    }
    text.resize(whole);
  }
  std::vector<std::string> lines;
  for (size_t at = 0; at < text.size();) {
    const size_t nl = text.find('\n', at);
    std::string line = text.substr(at, nl - at);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    lines.push_back(line);
    at = nl + 1;
  }
  auto split = [](const std::string& line) {
    std::vector<std::string> f;
    for (size_t at = 0;;) {
      const size_t c = line.find(',', at);
      f.push_back(line.substr(at, c == std::string::npos ? std::string::npos : c - at));
      if (c == std::string::npos) return f;
      at = c + 1;
    }
  };
  const std::vector<std::string> header =
      lines.empty() ? std::vector<std::string>{} : split(lines[0]);
  const auto column = [&](const char* name) {
    return std::find(header.begin(), header.end(), name) - header.begin();
  };
  const size_t si = static_cast<size_t>(column("session")), ti = static_cast<size_t>(column("t"));
  if (si >= header.size() || ti >= header.size()) {
    return Status::InvalidArgument("--resume: " + path +
                                   ":1: not a sed_stream CSV (expected columns session and t)");
  }
  std::string session;
  double last_t = -INFINITY;
  int64_t rows = 0;
  for (size_t i = 1; i < lines.size(); ++i) {
    if (lines[i].empty()) continue;
    const std::vector<std::string> f = split(lines[i]);
    char* end = nullptr;
    const double t = f.size() > ti ? std::strtod(f[ti].c_str(), &end) : NAN;
    if (f.size() <= si || end == f[ti].c_str() || !std::isfinite(t)) {
      return Status::InvalidArgument("--resume: " + path + ":" + std::to_string(i + 1) +
                                     ": column 't': expected a number");
    }
    if (f[si] != session) last_t = -INFINITY;  // the last session's decisions count
    session = f[si];
    last_t = std::max(last_t, t);
    ++rows;
  }
  if (rows > 0) {
    options_.session_prefix = session;
    resume_t_ = last_t;
  }
  std::fprintf(
      env_.log, "sed_stream: --resume: %s: %lld decisions%s\n", path.c_str(),
      static_cast<long long>(rows),
      rows > 0 ? (", the last of session " + session + " at t=" + Num(last_t)).c_str() : "");
  csv_ = std::fopen(path.c_str(), "a");
  if (!csv_) return Status::IoError("cannot append to " + path);
  return Status::Ok();
}

StatusOr<LiveBridgeSummary> LiveBridge::Run() {
  start_ = Now();
  if (!options_.csv_path.empty()) SED_RETURN_IF_ERROR(OpenCsv());
  // The columns come from the Welcome: nothing is read before the first session.
  bool connected = false;
  while (!env_.stop()) {
    SED_RETURN_IF_ERROR(Connect(&connected));
    if (connected) break;
    env_.clock->SleepUntil(next_attempt_);
  }
  LiveBridgeSummary summary;
  // Stopped before the first session: nothing was read, so there is nothing to end.
  if (!connected || env_.stop()) return summary;
  for (Input& in : inputs_) in.last_growth = Now();
  reading_since_ = Now();
  bool finished = false;
  int stop = 0;
  while (!(stop = env_.stop()) && !finished) {
    bool restart = false;
    SED_RETURN_IF_ERROR(PollInputs(&restart));
    SED_RETURN_IF_ERROR(CheckFilesAppeared());
    if (restart) {
      // pending_ holds the old files' rows (PollInputs released them): the old session's.
      SendPending();
      EndSession();
      gap_open_ = false;
      next_attempt_ = Now();
      // A new timeline: a new session id, nothing of the old one to send again or to skip.
      new_timeline_ = true;
      replay_.Clear();
      resume_t_.reset();
      last_decision_.reset();
    }
    UpdateWaited();
    if (options_.exit_at_eof && AllIdle()) {
      for (size_t i = 0; i < inputs_.size(); ++i) {
        Line last;
        if (inputs_[i].follower->Finish(&last)) {
          SED_RETURN_IF_ERROR(HandleLine(inputs_[i], static_cast<int>(i), last));
        }
      }
      merger_.ReleaseAll(&pending_);
      finished = true;
    } else {
      merger_.Release(&pending_);
    }
    if (!in_session_ && Now() >= next_attempt_) SED_RETURN_IF_ERROR(Connect(&connected));
    SendPending();
    Heartbeat();
    if (in_session_ && !finished) {
      ReadReplies(options_.poll_ms);
      SED_RETURN_IF_ERROR(fatal_);
    } else if (!finished) {
      env_.clock->SleepUntil(Now() + std::chrono::milliseconds(options_.poll_ms));
    }
  }
  if (stop) {
    std::fprintf(env_.log, "sed_stream: %s: ending the session\n",
                 stop == SIGINT ? "SIGINT" : "SIGTERM");
    merger_.ReleaseAll(&pending_);
    SendPending();
  }
  // At the end of the files with the daemon away: one last try within the backoff.
  for (int i = 0; finished && !in_session_ && !env_.stop() && i < kFinalConnectAttempts; ++i) {
    env_.clock->SleepUntil(next_attempt_);
    SED_RETURN_IF_ERROR(Connect(&connected));
    if (connected) SendPending();
  }
  summary.ended_cleanly = in_session_;
  EndSession();
  PrintTotals();
  SED_RETURN_IF_ERROR(fatal_);
  summary.sessions = sessions_;
  summary.decisions = decisions_;
  summary.daemon_errors = errors_;
  summary.gaps = gaps_;
  summary.reconnects = reconnects_;
  summary.repeated = repeated_;
  summary.resent = resent_;
  summary.heartbeats = heartbeats_;
  return summary;
}

}  // namespace sed
