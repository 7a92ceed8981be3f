// sed_stream: the live bridge between a robot's tools and sed_daemon. Follows the files OpenFace,
// openSMILE, the robot's topic logger and its dialog manager are writing (or stdin) and streams
// them to the daemon; the loop is sed::LiveBridge (tools/live/live_bridge.h), this file its flags.
// docs/daemon.md, "Live: sed_stream". Links the client and sed_live only.
#include <signal.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <map>
#include <string>
#include <vector>

#include "live_bridge.h"
#include "sedmon/cli_main.h"
#include "sedmon/client.h"
#include "sedmon/token_file.h"
#include "session_fanout.h"

namespace {

volatile sig_atomic_t g_stop = 0;
void OnSignal(int signal) { g_stop = signal; }

[[noreturn]] void Die(const std::string& message) {
  std::fprintf(stderr, "sed_stream: error: %s\n", message.c_str());
  std::exit(sed::cli::kExitRuntimeError);
}

[[noreturn]] void Usage(const std::string& message) {
  std::fprintf(stderr, "sed_stream: error: %s\n", message.c_str());
  std::exit(sed::cli::kExitUsage);
}

// "PREFIX-20261220T212500.123Z": the run's start in UTC, so that each run is a session of its own.
std::string RunSessionId(const std::string& prefix) {
  const auto now = std::chrono::system_clock::now();
  const std::time_t secs = std::chrono::system_clock::to_time_t(now);
  const auto ms =
      std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()) % 1000;
  std::tm utc{};
  gmtime_r(&secs, &utc);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y%m%dT%H%M%S", &utc);
  char full[48];
  std::snprintf(full, sizeof full, "%s.%03dZ", buf, static_cast<int>(ms.count()));
  return prefix + "-" + full;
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
  // The defaults are LiveBridgeOptions'.
  sed::LiveBridgeOptions bridge;
  std::string daemon = "127.0.0.1:7450", token_file;
  sed::ClientOptions options;
  app.add_option("--daemon", daemon, "Daemon address host:port")->capture_default_str();
  app.add_option("--token-file,--auth-token-file", token_file,
                 "Send this file's token in Hello (the daemon's --auth-token-file)");
  app.add_option("--tls-ca", options.tls_ca_file,
                 "TLS: verify the daemon's certificate against this CA (PEM) and the host name");
  app.add_option("--tls-server-name", options.tls_server_name,
                 "TLS: the name the daemon's certificate must have (default: the --daemon host)");
  app.add_option("--tls-cert", options.tls_cert_file, "Mutual TLS: this client's certificate");
  app.add_option("--tls-key", options.tls_key_file, "Mutual TLS: the key of --tls-cert (PEM)");
  app.add_option("--robot-id", bridge.robot_id, "Hello.robot_id")->capture_default_str();
  auto* session = app.add_option(
      "--session", bridge.session_prefix,
      "Session id, used as given; without it each run gets live-<its UTC start time> (and "
      "--resume the --csv's). A tool restart begins ID.2, .3, ...; a reconnect keeps the id");
  app.add_option("--lateness-s", bridge.lateness_s,
                 "Ask for this lateness (default: the daemon's)");
  app.add_option(
      "--csv", bridge.csv_path,
      "Write the decisions as CSV: session,t,t_label,decision,p_sed and the provenance columns "
      "(docs/daemon.md). An existing non-empty "
      "file is an error (never truncated) unless --resume");
  app.add_flag("--resume", bridge.resume,
               "Continue the --csv of an earlier run: append to it, under its last session id, "
               "with only the decisions after its last t (the daemon makes none twice); a --csv "
               "that is absent or empty starts a new run");
  app.add_option("--poll-ms", bridge.poll_ms, "How often the files are read")
      ->check(CLI::Range(1, 1000))
      ->capture_default_str();
  app.add_option("--stall-ms", bridge.stall_ms,
                 "A file that has not grown for this long is not waited for in the merge")
      ->check(CLI::Range(1, 3600000))
      ->capture_default_str();
  app.add_flag("--exit-at-eof", bridge.exit_at_eof,
               "End (EndSession) when every file has been idle for --idle-ms");
  app.add_option("--idle-ms", bridge.idle_ms, "With --exit-at-eof: idle time that ends a file")
      ->check(CLI::Range(1, 3600000))
      ->capture_default_str();
  app.add_option("--wait-s", bridge.wait_s,
                 "A file that does not exist this long after the first session began is an error "
                 "naming it (exit 1); 0: wait for ever")
      ->check(CLI::Range(0.0, 86400.0))
      ->capture_default_str();
  std::string require_streams;
  app.add_option("--require-streams", require_streams,
                 "all (every stream the model reads) or a list of openface,opensmile,robot,dialog: "
                 "the daemon's notice that one of them is absent (no sample for its "
                 "--stream-grace-s) is fatal: exit 1 naming it; so is a model that reads one "
                 "without its file given");
  app.add_flag("--strict", bridge.strict, "A bad row is fatal (default: dropped, counted, logged)");
  app.add_flag("--quiet", bridge.quiet, "Do not print each decision");
  sed::FanoutOptions fanout;
  app.add_flag("--per-face", fanout.per_face,
               "OpenFace's multi-face output: one session per face_id (ID-face<N>), opened at its "
               "first row, each with that face's rows and all of the other files (train_sed "
               "predict --face-id N gives its decisions); --csv PATH: one file per face, "
               "PATH's name with .face<N> before its extension");
  app.add_option("--watch", fanout.watch_dir,
                 "Follow each recording folder that appears under DIR (openface.csv, "
                 "opensmile.csv, robot.csv, dialog.csv: corpus synth's layout) as a session named "
                 "after the folder, ended by the --idle-ms rule (--exit-at-eof is implied); "
                 "folders already there are not followed; --csv PATH: PATH.<folder>.csv; runs "
                 "until SIGINT/SIGTERM");
  std::string watch_files;
  app.add_option("--watch-files", watch_files,
                 "With --watch: the files a folder has, a list of openface,opensmile,robot,dialog "
                 "(default all four); each is waited for by --wait-s");
  app.add_option("--max-sessions", fanout.max_sessions,
                 "With --per-face or --watch: sessions open at once (a folder beyond waits, a "
                 "face beyond is not followed and the exit code is 1)")
      ->check(CLI::Range(1, sed::kMaxFanoutSessions))
      ->capture_default_str();
  sed::cli::AddVersionFlag(app, "sed_stream");
  SED_PARSE_FLAGS(app, argc, argv);

  int stdin_users = 0;
  for (const auto& [flag, stream] : kStreams) {
    const std::string& path = paths[flag];
    if (path.empty()) continue;
    stdin_users += path == "-";
    bridge.inputs.push_back({flag, stream, path});
  }
  const bool watch = !fanout.watch_dir.empty();
  if (watch && !bridge.inputs.empty()) {
    Usage("--watch takes each folder's files: no --openface, --opensmile, --robot or --dialog");
  }
  if (watch && session->count() > 0)
    Usage("--watch names each session after its folder: no --session");
  if (bridge.inputs.empty() && !watch)
    Usage("nothing to follow: give --openface, --opensmile, --robot or --dialog (or --watch DIR)");
  if (fanout.per_face && !watch && (paths["openface"].empty() || paths["openface"] == "-")) {
    Usage("--per-face reads the faces of an --openface file (not stdin): give --openface PATH");
  }
  if ((fanout.per_face || watch) && bridge.csv_path == "-") {
    Usage(
        "--csv - with --per-face or --watch: several sessions write one file each, give --csv "
        "PATH");
  }
  if (!watch_files.empty()) {
    if (!watch) Usage("--watch-files goes with --watch DIR");
    if (sed::Status s = sed::ParseWatchFiles(watch_files, &fanout); !s.ok()) {
      Usage("--watch-files " + s.message());
    }
  }
  if (watch && fanout.per_face &&
      std::none_of(
          fanout.watch_files.begin(), fanout.watch_files.end(),
          [](const sed::WatchedFile& f) { return f.stream == sed::v1::STREAM_OPENFACE; })) {
    Usage("--per-face reads each folder's openface.csv: --watch-files must name openface");
  }
  if (watch) bridge.exit_at_eof = true;
  if (stdin_users > 1) Usage("'-' (stdin) can be given to one file only");
  if (bridge.resume && (bridge.csv_path.empty() || bridge.csv_path == "-")) {
    Usage("--resume continues a --csv file: give --csv PATH");
  }
  if (session->count() == 0) bridge.session_prefix = RunSessionId("live");
  if (!require_streams.empty()) {
    if (sed::Status s = sed::ParseRequiredStreams(require_streams, &bridge); !s.ok()) {
      Usage("--require-streams " + s.message());
    }
  }
  if (sed::Status s = sed::ParseHostPort(daemon, &bridge.host, &bridge.port); !s.ok()) {
    Usage("--daemon " + s.message());
  }
  if (options.tls_ca_file.empty() &&
      !(options.tls_server_name.empty() && options.tls_cert_file.empty() &&
        options.tls_key_file.empty())) {
    Usage("--tls-server-name, --tls-cert and --tls-key need --tls-ca");
  }
  if (options.tls_cert_file.empty() != options.tls_key_file.empty()) {
    Usage("--tls-cert and --tls-key go together");
  }
  // The decisions' file before any connection (its folder exists and is writable).
  if (sed::Status s = sed::cli::CheckOutputs({{"--csv", bridge.csv_path}}); !s.ok()) {
    Die(s.ToString());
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

  sed::LiveBridgeEnv env;
  env.new_link = [options] { return sed::NewClientLink(options); };
  env.stop = [] { return static_cast<int>(g_stop); };
  if (fanout.per_face || watch) {
    fanout.bridge = std::move(bridge);
    sed::SessionFanout sessions(std::move(fanout), std::move(env));
    auto summary = sessions.Run();
    if (!summary.ok()) Die(summary.status().message());
    return summary->ok() ? 0 : 1;
  }
  sed::LiveBridge live(std::move(bridge), std::move(env));
  auto summary = live.Run();
  if (!summary.ok()) Die(summary.status().message());
  return summary->ended_cleanly ? 0 : 1;
}
