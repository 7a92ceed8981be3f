#pragma once
// SessionFanout: several daemon sessions from one sed_stream (docs/daemon.md, "Several people,
// several recordings"). --per-face: OpenFace's multi-face output is one session per face_id, each a
// LiveBridge (tools/live/live_bridge.h) that reads that face's rows and every other stream in full,
// so each equals `train_sed predict --face-id N` on the same files; a face opens its session when
// its first row arrives. --watch DIR: each recording folder appearing under DIR (corpus synth's
// layout, docs/corpus.md) is a session named after the folder, ended by the --exit-at-eof idle
// rule. Every session runs on a thread of its own with its own connection, under one robot id (the
// live page shows them as rows of one robot). Bounded: at most max_sessions at once; a folder
// beyond it waits, a face beyond it is not followed (said, and the exit status says it). Ownership:
// the fanout owns its bridges and threads; the env is shared by them (its clock, new_link, stop,
// out and log must be callable from several threads: sed_stream's are). Thread-safety: Run on one
// thread.
#include <atomic>
#include <iterator>
#include <memory>
#include <string>
#include <vector>

#include "live_bridge.h"
#include "sedmon/status.h"

namespace sed {

// --max-sessions: the default and the largest allowed (the daemon takes 64 sessions per peer by
// default, sedmon/limits.h kDefaultMaxSessionsPerPeer, and every session here is from one peer).
constexpr int kDefaultFanoutSessions = 8;
constexpr int kMaxFanoutSessions = 64;
// --watch: how often DIR is listed (a folder is a session of minutes: no need to be faster).
constexpr int kWatchPollMs = 200;
// The files of a recording folder, as corpus synth writes them (docs/corpus.md).
struct WatchedFile {
  const char* flag;
  v1::Stream stream;
  const char* file;
};
constexpr WatchedFile kWatchedFiles[] = {{"openface", v1::STREAM_OPENFACE, "openface.csv"},
                                         {"opensmile", v1::STREAM_OPENSMILE, "opensmile.csv"},
                                         {"robot", v1::STREAM_ROBOT, "robot.csv"},
                                         {"dialog", v1::STREAM_DIALOG, "dialog.csv"}};

struct FanoutOptions {
  // sed_stream's flags, the template of every session: its inputs (without watch_dir), robot id,
  // session prefix (per face: PREFIX-face<N>), --csv (one file per session: SessionCsvPath).
  LiveBridgeOptions bridge;
  bool per_face = false;
  // Set: the inputs are each new folder's kWatchedFiles; folders present at the start are not
  // followed (they were recorded before: a restarted sed_stream must not send them again).
  std::string watch_dir;
  // --watch-files: which of kWatchedFiles a folder has (a robot without a dialog manager writes no
  // dialog.csv); each is waited for by --wait-s, and a folder's end needs all of them idle.
  std::vector<WatchedFile> watch_files{std::begin(kWatchedFiles), std::end(kWatchedFiles)};
  int max_sessions = kDefaultFanoutSessions;
};

// --watch-files: a comma-separated list of openface, opensmile, robot, dialog. InvalidArgument
// naming the word and the choices.
Status ParseWatchFiles(const std::string& text, FanoutOptions* options);

// The --csv of one of several sessions: `path` with ".<name>" before its extension
// ("out/d.csv", "face1" -> "out/d.face1.csv"; "d" -> "d.face1").
std::string SessionCsvPath(const std::string& path, const std::string& name);

struct FanoutSummary {
  int sessions = 0;       // bridges run
  int failed = 0;         // bridges that returned an error (each printed, naming its session)
  int unclean = 0;        // bridges that ended without the daemon's goodbye
  int faces_refused = 0;  // faces not followed: max_sessions reached
  int faceless = 0;       // --per-face: OpenFace files that ended without a face (nothing sent)
  bool ok() const { return failed == 0 && unclean == 0 && faces_refused == 0 && faceless == 0; }
};

class SessionFanout {
 public:
  // REQUIRES: per_face or watch_dir set; per_face: one input is OpenFace and not "-"; watch_dir:
  // bridge.inputs empty and bridge.exit_at_eof (a folder's end ends its session).
  SessionFanout(FanoutOptions options, LiveBridgeEnv env);
  ~SessionFanout();
  SessionFanout(const SessionFanout&) = delete;
  SessionFanout& operator=(const SessionFanout&) = delete;

  // Until a stop request; with per_face and exit_at_eof (no watch), until the OpenFace file has
  // been idle for idle_ms and every face's session has ended. An error is one of the fanout's own
  // (watch_dir not a directory); a session's error is printed and counted, and with per_face (one
  // recording) it stops the other faces' sessions too.
  StatusOr<FanoutSummary> Run();

 private:
  struct Worker;
  struct FaceSource;

  void StartWorker(const std::string& name, LiveBridgeOptions bridge);
  Status StartFolder(const std::string& folder);
  Status PollFaces(FaceSource& source);
  void Reap(bool wait);
  int Active() const;
  Status ListWatchDir(std::vector<std::string>* folders) const;

  FanoutOptions options_;
  LiveBridgeEnv env_;
  std::atomic<int> group_stop_{0};
  std::vector<std::unique_ptr<Worker>> workers_;
  std::vector<std::unique_ptr<FaceSource>> sources_;
  std::vector<std::string> seen_, queued_;
  FanoutSummary summary_;
};

}  // namespace sed
