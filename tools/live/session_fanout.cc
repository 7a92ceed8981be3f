#include "session_fanout.h"

#include <algorithm>
#include <csignal>
#include <filesystem>
#include <set>
#include <system_error>
#include <thread>

#include "csv_rows.h"
#include "follow_file.h"
#include "sedmon/csv_lexer.h"

namespace sed {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

int64_t Millis(Clock::duration d) {
  return std::chrono::duration_cast<std::chrono::milliseconds>(d).count();
}
std::string Num(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", x);
  return buf;
}

}  // namespace

struct SessionFanout::Worker {
  std::string name;
  std::thread thread;
  std::atomic<bool> done{false};
  StatusOr<LiveBridgeSummary> result = Status::Internal("running");
  FaceSource* source = nullptr;  // per face: the file whose face it reads
};

// One OpenFace file whose faces are sessions (--per-face): followed on its own, only for the
// face_id of each row; the bridges read it again, each for its face.
struct SessionFanout::FaceSource {
  std::string base;        // the sessions' ids: BASE-face<N>
  std::string csv_prefix;  // the CSV names: [PREFIX-]face<N>
  LiveBridgeOptions bridge;
  std::unique_ptr<FileFollower> follower;
  bool header_read = false;
  int face_field = -1;
  std::set<int> faces;
  int running = 0;  // its workers not reaped yet
  Clock::time_point since, last_growth;
  bool finished = false;
};

std::string SessionCsvPath(const std::string& path, const std::string& name) {
  const fs::path p(path);
  if (!p.has_extension()) return path + "." + name;
  fs::path out = p;
  out.replace_extension();
  return out.string() + "." + name + p.extension().string();
}

Status ParseWatchFiles(const std::string& text, FanoutOptions* options) {
  options->watch_files.clear();
  for (size_t at = 0; at <= text.size();) {
    const size_t comma = std::min(text.find(',', at), text.size());
    const std::string word = text.substr(at, comma - at);
    const auto f = std::find_if(std::begin(kWatchedFiles), std::end(kWatchedFiles),
                                [&](const WatchedFile& w) { return word == w.flag; });
    if (f == std::end(kWatchedFiles)) {
      return Status::InvalidArgument("'" + word +
                                     "' is not a file of a recording folder: expected a "
                                     "comma-separated list of openface, opensmile, robot, dialog");
    }
    if (std::none_of(options->watch_files.begin(), options->watch_files.end(),
                     [&](const WatchedFile& w) { return w.stream == f->stream; })) {
      options->watch_files.push_back(*f);
    }
    at = comma + 1;
  }
  return Status::Ok();
}

SessionFanout::SessionFanout(FanoutOptions options, LiveBridgeEnv env)
    : options_(std::move(options)), env_(std::move(env)) {}

SessionFanout::~SessionFanout() {
  group_stop_ = SIGTERM;
  for (auto& w : workers_) {
    if (w->thread.joinable()) w->thread.join();
  }
}

int SessionFanout::Active() const {
  int n = 0;
  for (const auto& w : workers_) n += w->thread.joinable();
  // A folder's face file before its first face: a session to come.
  for (const auto& s : sources_) n += !s->finished && s->faces.empty();
  return n;
}

void SessionFanout::StartWorker(const std::string& name, LiveBridgeOptions bridge) {
  bridge.session_prefix = name;
  bridge.label_decisions = true;
  ++summary_.sessions;
  std::fprintf(env_.log, "sed_stream: session %s: begins (%d open)%s%s\n", name.c_str(),
               Active() + 1, bridge.csv_path.empty() ? "" : ", decisions to ",
               bridge.csv_path.c_str());
  auto w = std::make_unique<Worker>();
  w->name = name;
  Worker* raw = w.get();
  LiveBridgeEnv env = env_;
  env.stop = [this, outer = env_.stop] {
    const int s = outer();
    return s ? s : group_stop_.load();
  };
  w->thread = std::thread([raw, bridge = std::move(bridge), env = std::move(env)]() mutable {
    LiveBridge live(std::move(bridge), std::move(env));
    raw->result = live.Run();
    raw->done = true;
  });
  workers_.push_back(std::move(w));
}

Status SessionFanout::StartFolder(const std::string& folder) {
  LiveBridgeOptions b = options_.bridge;
  b.inputs.clear();
  const std::string dir = (fs::path(options_.watch_dir) / folder).string();
  for (const WatchedFile& f : options_.watch_files) {
    b.inputs.push_back({f.flag, f.stream, (fs::path(dir) / f.file).string()});
  }
  if (!options_.per_face) {
    if (!b.csv_path.empty()) b.csv_path = SessionCsvPath(options_.bridge.csv_path, folder);
    StartWorker(folder, std::move(b));
    return Status::Ok();
  }
  auto source = std::make_unique<FaceSource>();
  source->base = folder;
  source->csv_prefix = folder + "-";
  source->follower = std::make_unique<FileFollower>((fs::path(dir) / "openface.csv").string());
  source->bridge = std::move(b);
  source->since = source->last_growth = env_.clock->Now();
  sources_.push_back(std::move(source));
  return Status::Ok();
}

Status SessionFanout::PollFaces(FaceSource& source) {
  std::vector<Line> lines;
  auto poll = source.follower->Read(&lines);
  if (!poll.ok()) return poll.status();
  const auto now = env_.clock->Now();
  if (poll->restarted) source.header_read = false;  // its bridges begin their own new sessions
  if (poll->grew || poll->restarted) source.last_growth = now;
  if (!source.follower->exists() && options_.bridge.wait_s > 0 &&
      Millis(now - source.since) >= options_.bridge.wait_s * 1000) {
    return Status::NotFound("--per-face: " + source.follower->path() + " does not exist after " +
                            "waiting " + Num(options_.bridge.wait_s) +
                            " s (--wait-s): no face, no session");
  }
  for (const Line& line : lines) {
    const std::string_view text =
        line.number == 1 ? StripUtf8Bom(line.text) : std::string_view(line.text);
    if (IsBlankCsvLine(text)) continue;
    if (!source.header_read) {
      source.header_read = true;
      source.face_field = FaceIdField(text);
      continue;
    }
    int face = 0;
    // A row without a face id is a bad row to every face's bridge, which counts it.
    if (!RowFaceId(text, source.face_field, &face) || !source.faces.insert(face).second) continue;
    const std::string name = source.base + "-face" + std::to_string(face);
    if (Active() >= options_.max_sessions) {
      ++summary_.faces_refused;
      std::fprintf(env_.log,
                   "sed_stream: %s:%lld: face %d is not followed: %d sessions are open "
                   "(--max-sessions); its rows are in no session\n",
                   source.follower->path().c_str(), static_cast<long long>(line.number), face,
                   Active());
      continue;
    }
    LiveBridgeOptions b = source.bridge;
    b.face = face;
    if (!b.csv_path.empty()) {
      b.csv_path = SessionCsvPath(options_.bridge.csv_path,
                                  source.csv_prefix + "face" + std::to_string(face));
    }
    StartWorker(name, std::move(b));
    workers_.back()->source = &source;
    ++source.running;
  }
  // The file's end (the --exit-at-eof idle rule) with every face's session ended: done.
  if (options_.bridge.exit_at_eof && source.follower->exists() && source.running == 0 &&
      Millis(now - source.last_growth) >= options_.bridge.idle_ms) {
    source.finished = true;
    if (source.faces.empty()) {
      // Nothing of this recording reached the daemon, not even its other files: said, and exit 1.
      ++summary_.faceless;
      std::fprintf(env_.log,
                   "sed_stream: %s: ended without a face row: no session, nothing of its "
                   "recording sent\n",
                   source.follower->path().c_str());
    }
  }
  return Status::Ok();
}

void SessionFanout::Reap(bool wait) {
  for (auto& w : workers_) {
    if (!w->thread.joinable() || (!wait && !w->done)) continue;
    w->thread.join();
    if (w->source) --w->source->running;
    if (!w->result.ok()) {
      ++summary_.failed;
      std::fprintf(env_.log, "sed_stream: session %s: error: %s\n", w->name.c_str(),
                   w->result.status().message().c_str());
      // One recording's faces: the others' sessions read the same files, which failed.
      if (options_.watch_dir.empty() && !group_stop_) {
        std::fprintf(env_.log, "sed_stream: ending the other faces' sessions\n");
        group_stop_ = SIGTERM;
      }
      continue;
    }
    if (!w->result->ended_cleanly) ++summary_.unclean;
    std::fprintf(env_.log, "sed_stream: session %s: ended%s (%lld decisions)\n", w->name.c_str(),
                 w->result->ended_cleanly ? "" : " without the daemon's goodbye",
                 static_cast<long long>(w->result->decisions));
  }
}

Status SessionFanout::ListWatchDir(std::vector<std::string>* folders) const {
  folders->clear();
  std::error_code ec;
  if (!fs::is_directory(options_.watch_dir, ec)) {
    return Status::NotFound("--watch " + options_.watch_dir + " is not a directory");
  }
  for (fs::directory_iterator it(options_.watch_dir, ec), end; !ec && it != end; it.increment(ec)) {
    const std::string name = it->path().filename().string();
    if (name.empty() || name[0] == '.' || !it->is_directory(ec)) continue;
    folders->push_back(name);
  }
  if (ec) return Status::IoError("--watch " + options_.watch_dir + ": " + ec.message());
  std::sort(folders->begin(), folders->end());
  return Status::Ok();
}

StatusOr<FanoutSummary> SessionFanout::Run() {
  const bool watch = !options_.watch_dir.empty();
  if (watch) {
    SED_RETURN_IF_ERROR(ListWatchDir(&seen_));
    std::fprintf(env_.log,
                 "sed_stream: watching %s for new recording folders (%zu already there are not "
                 "followed; at most %d sessions at once)\n",
                 options_.watch_dir.c_str(), seen_.size(), options_.max_sessions);
  } else {
    const auto face =
        std::find_if(options_.bridge.inputs.begin(), options_.bridge.inputs.end(),
                     [](const LiveInput& in) { return in.stream == v1::STREAM_OPENFACE; });
    auto source = std::make_unique<FaceSource>();
    source->base = options_.bridge.session_prefix;
    source->bridge = options_.bridge;
    source->follower = std::make_unique<FileFollower>(face->path);
    source->since = source->last_growth = env_.clock->Now();
    sources_.push_back(std::move(source));
  }
  Status fatal;
  auto last_list = env_.clock->Now() - std::chrono::milliseconds(kWatchPollMs);
  while (!env_.stop() && !group_stop_) {
    const auto now = env_.clock->Now();
    if (watch && Millis(now - last_list) >= kWatchPollMs) {
      last_list = now;
      std::vector<std::string> folders;
      if (Status s = ListWatchDir(&folders); !s.ok()) {
        fatal = s;
        break;
      }
      for (const std::string& f : folders) {
        if (std::find(seen_.begin(), seen_.end(), f) != seen_.end()) continue;
        seen_.push_back(f);
        queued_.push_back(f);
        if (Active() + static_cast<int>(queued_.size()) > options_.max_sessions) {
          std::fprintf(env_.log,
                       "sed_stream: %s waits: %d sessions are open or begin before it "
                       "(--max-sessions %d)\n",
                       f.c_str(), Active() + static_cast<int>(queued_.size()) - 1,
                       options_.max_sessions);
        }
      }
    }
    while (!queued_.empty() && Active() < options_.max_sessions) {
      SED_RETURN_IF_ERROR(StartFolder(queued_.front()));
      queued_.erase(queued_.begin());
    }
    for (auto& s : sources_) {
      if (s->finished) continue;
      if (Status st = PollFaces(*s); !st.ok()) {
        if (!watch) {
          fatal = st;
          break;
        }
        ++summary_.failed;
        s->finished = true;
        std::fprintf(env_.log, "sed_stream: folder %s: error: %s\n", s->base.c_str(),
                     st.message().c_str());
      }
    }
    if (!fatal.ok()) break;
    Reap(/*wait=*/false);
    if (!watch && sources_.front()->finished) break;
    env_.clock->SleepUntil(env_.clock->Now() + std::chrono::milliseconds(options_.bridge.poll_ms));
  }
  if (!fatal.ok()) group_stop_ = SIGTERM;
  Reap(/*wait=*/true);
  SED_RETURN_IF_ERROR(fatal);
  std::fprintf(
      env_.log,
      "sed_stream: %d sessions: %d failed, %d ended without the daemon's goodbye, %d "
      "faces not followed (--max-sessions)%s%s\n",
      summary_.sessions, summary_.failed, summary_.unclean, summary_.faces_refused,
      summary_.faceless
          ? (", " + std::to_string(summary_.faceless) + " OpenFace files without a face").c_str()
          : "",
      queued_.empty() ? ""
                      : ("; " + std::to_string(queued_.size()) + " folders never begun").c_str());
  return summary_;
}

}  // namespace sed
