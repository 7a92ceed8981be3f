// sed_daemon: serves an exported SED model to robots over TCP (proto/sed.proto, docs/daemon.md).
#include <CLI/CLI.hpp>
#include <csignal>
#include <cstdio>
#include <memory>
#include <string>

#include "sedmon/cli_main.h"
#include "sedmon/client.h"
#include "sedmon/log.h"
#include "sedmon/model_loader.h"
#include "sedmon/readiness.h"
#include "sedmon/runtime_info.h"
#include "sedmon/scorer.h"
#include "sedmon/server.h"
#include "sedmon/token_file.h"
#include "sedmon/version.h"

int main(int argc, char** argv) {
  CLI::App app{"sed_daemon: streams decisions about signs of engagement decrease to robots"};
  sed::cli::AddVersionFlag(app, "sed_daemon");
  sed::cli::AddConfigFile(app);  // --config FILE (the systemd unit's), --print-config
  std::string model_path;
  std::string listen = "127.0.0.1:7450";
  int threads = 1;
  int max_sessions = sed::kDefaultMaxSessions;
  int max_sessions_per_peer = sed::kDefaultMaxSessionsPerPeer;
  std::string auth_token_file;
  sed::TlsServerFiles tls;
  double idle_timeout_s = sed::kDefaultIdleTimeoutMs / 1000.0;
  double frame_timeout_s = sed::kDefaultFrameTimeoutMs / 1000.0;
  double lateness_s = sed::kDefaultLatenessSeconds;
  double stream_grace_s = sed::kDefaultStreamGraceSeconds;
  bool info = false;
  std::string scorer = "auto";
  std::string http;
  int max_observers = sed::kDefaultMaxObservers;
  int keep_ended_sessions = sed::kDefaultKeepEndedSessions;
  int observer_batch_ms = sed::kObserverBatchMs;
  int ready_fd = -1;
  std::string proxy_protocol_from;
  app.add_option("--model", model_path, "Exported model (train_sed fit --out FILE.pt)");
  app.add_option("--listen", listen, "Address and port to listen on (loopback by default)")
      ->capture_default_str();
  app.add_option("--threads", threads, "Network and inference threads")
      ->check(CLI::Range(1, 64))
      ->capture_default_str();
  app.add_option("--max-sessions", max_sessions, "Concurrent sessions; more are refused")
      ->check(CLI::Range(1, 1 << 20))
      ->capture_default_str();
  app.add_option("--max-sessions-per-peer", max_sessions_per_peer,
                 "Concurrent sessions from one IP address; more are refused")
      ->check(CLI::Range(1, 1 << 20))
      ->capture_default_str();
  app.add_option(
      "--proxy-protocol-from", proxy_protocol_from,
      "Balancers (e.g. 127.0.0.1/32,10.0.0.0/8) whose connections may start with a "
      "PROXY protocol v2 header (HAProxy send-proxy-v2): the robot's address it names is "
      "the one limits, logs and observers see; a header from any other address is "
      "refused");
  app.add_option("--auth-token-file", auth_token_file,
                 "Sessions must send this file's token in Hello.auth_token (one line; the file "
                 "must not be readable by group or others); read again on SIGHUP");
  app.add_option("--tls-cert", tls.cert,
                 "TLS: the daemon's certificate chain (PEM); with --tls-key, every connection "
                 "is TLS 1.2 or newer; read again on SIGHUP");
  app.add_option("--tls-key", tls.key, "TLS: the private key of --tls-cert (PEM, unencrypted)");
  app.add_option("--tls-client-ca", tls.client_ca,
                 "Mutual TLS: clients must present a certificate signed by a CA of this PEM file");
  app.add_option("--idle-timeout-s", idle_timeout_s, "Close a session silent for this long")
      ->check(CLI::Range(0.05, 86400.0))
      ->capture_default_str();
  app.add_option("--frame-timeout-s", frame_timeout_s,
                 "Close a session whose frame, once begun, is not whole within this long (a "
                 "client trickling bytes, which each restart the idle timeout)")
      ->check(CLI::Range(0.05, 86400.0))
      ->capture_default_str();
  app.add_option("--http", http,
                 "Also serve HTTP on HOST:PORT (e.g. 127.0.0.1:7451): /healthz and /readyz, and "
                 "/metrics (Prometheus) and the live page / with its /events stream behind the "
                 "--auth-token-file token");
  app.add_option("--ready-fd", ready_fd,
                 "Once listening, write READY=1, PORT=N and HTTP_PORT=N lines to this open file "
                 "descriptor and close it (under systemd, Type=notify is used without it)");
  app.add_option("--max-observers", max_observers,
                 "Read-only observers (Observe over TCP, live pages) open at once; 0: none")
      ->check(CLI::Range(0, 1024))
      ->capture_default_str();
  app.add_option("--keep-ended-sessions", keep_ended_sessions,
                 "Ended sessions kept, with their totals, for observers and live pages that come "
                 "later (about 1 KiB each); 0: none")
      ->check(CLI::Range(0, sed::kMaxKeepEndedSessions))
      ->capture_default_str();
  app.add_option("--observer-batch-ms", observer_batch_ms,
                 "After writing events to an observer or a live page, wait this long before the "
                 "next write, so that a busy fleet's events go out together: what they see is at "
                 "most this late; fewer writes cost the daemon less")
      ->check(CLI::Range(0, sed::kMaxObserverBatchMs))
      ->capture_default_str();
  app.add_option("--lateness-s", lateness_s,
                 "How long a 500 ms block stays open for a lagging stream (OpenFace behind the "
                 "microphone); decisions come this much later; a later sample is dropped and "
                 "counted. A session's Hello.lateness_s may ask for 0 to " +
                     std::to_string(static_cast<int>(sed::kMaxLatenessSeconds)) + " s")
      ->check(CLI::Range(0.0, sed::kMaxLatenessSeconds))
      ->capture_default_str();
  app.add_option("--stream-grace-s", stream_grace_s,
                 "A stream the model reads with no sample for this many seconds of robot time is "
                 "announced to its session (a non-fatal StreamNotice, a stream_absent log line "
                 "once per session and stream, sedmon_stream_absent_total); 0: never")
      ->check(CLI::Range(0.0, sed::kMaxStreamGraceSeconds))
      ->capture_default_str();
  app.add_option("--scorer", scorer,
                 "auto: the Eigen fast path when it reads the model and equals TorchScript on test "
                 "windows, else TorchScript; fast: fast path or fail; torchscript")
      ->check(CLI::IsMember({"auto", "fast", "torchscript"}))
      ->capture_default_str();
  app.add_flag("--info", info, "Print the runtime (LibTorch, BLAS, threads) and exit")
      ->configurable(false);  // an action, not a setting
  SED_PARSE_FLAGS(app, argc, argv);

  if (info) {
    std::printf("sed_daemon %s\n%s\n", sed::Version(),
                sed::DescribeRuntime(sed::DetectRuntime()).c_str());
    return 0;
  }
  if (model_path.empty()) {
    std::fprintf(stderr, "sed_daemon: error: --model FILE.pt is required (see --help)\n");
    return 2;
  }
  sed::ServerOptions options;
  std::string error;
  if (sed::Status s = sed::ParseHostPort(listen, &options.host, &options.port); !s.ok()) {
    std::fprintf(stderr, "sed_daemon: error: %s %s\n",
                 sed::cli::FlagOrigin(app, "--listen").c_str(), s.message().c_str());
    return 2;
  }
  if (!http.empty()) {
    if (sed::Status s = sed::ParseHostPort(http, &options.http_host, &options.http_port); !s.ok()) {
      std::fprintf(stderr, "sed_daemon: error: %s %s\n",
                   sed::cli::FlagOrigin(app, "--http").c_str(), s.message().c_str());
      return 2;
    }
    options.http = true;
  }
  options.max_observers = max_observers;
  options.keep_ended_sessions = keep_ended_sessions;
  if (!proxy_protocol_from.empty()) {
    auto ranges = sed::ParseAddressRanges(proxy_protocol_from);
    if (!ranges.ok()) {
      std::fprintf(stderr, "sed_daemon: error: %s %s\n",
                   sed::cli::FlagOrigin(app, "--proxy-protocol-from").c_str(),
                   ranges.status().message().c_str());
      return 2;
    }
    options.proxy_protocol_from = std::move(ranges).value();
  }
  if (sed::Status s = sed::CheckReadyFd(ready_fd); !s.ok()) {
    std::fprintf(stderr, "sed_daemon: error: %s\n", s.message().c_str());
    return 2;
  }
  options.ready_fd = ready_fd;
  std::signal(SIGPIPE, SIG_IGN);  // a launcher that closed its end of --ready-fd must not kill us
  if (!auth_token_file.empty()) {
    if (!sed::ReadTokenFile(auth_token_file, &options.connection.session.auth_token, &error)) {
      std::fprintf(stderr, "sed_daemon: error: %s: %s\n",
                   sed::cli::FlagOrigin(app, "--auth-token-file").c_str(), error.c_str());
      return 2;
    }
    options.auth_token_file = auth_token_file;
  }
  if (tls.enabled() || !tls.client_ca.empty()) {
    if (tls.cert.empty() || tls.key.empty()) {
      std::fprintf(stderr, "sed_daemon: error: --tls-cert, --tls-key%s go together: give %s\n",
                   tls.client_ca.empty() ? "" : " and --tls-client-ca",
                   tls.client_ca.empty() ? "both or neither" : "a certificate and its key");
      return 2;
    }
    std::string warning;
    auto context = sed::MakeServerTlsContext(tls, &warning);
    if (!context.ok()) {
      std::fprintf(stderr, "sed_daemon: error: %s\n", context.status().message().c_str());
      return 2;
    }
    if (!warning.empty()) {
      sed::LogEvent(sed::LogLevel::kWarn, "tls_key_readable", {{"why", warning}});
    }
    options.connection.tls = std::move(context).value();
    options.tls_files = tls;
  }
  // One decision is a batch of one: intra-op threads only add overhead and contend with the
  // network threads on a small box.
  sed::SetTorchIntraOpThreads(1);
  sed::LogRuntime();
  const sed::StatusOr<sed::ScorerChoice> choice = sed::ParseScorerChoice(scorer);
  if (!choice.ok()) {
    std::fprintf(stderr, "sed_daemon: error: %s %s\n",
                 sed::cli::FlagOrigin(app, "--scorer").c_str(), choice.status().message().c_str());
    return 2;
  }
  auto model = sed::LoadServedModel(model_path, *choice);
  if (!model.ok()) {
    std::fprintf(stderr, "sed_daemon: error: %s\n", model.status().ToString().c_str());
    return 1;
  }
  sed::LogEvent(sed::LogLevel::kInfo, "model_loaded",
                {{"path", model_path},
                 {"model", (*model)->info.Id()},
                 {"scorer", (*model)->scorer_name},
                 {"tau", std::to_string((*model)->info.spec.tau)},
                 {"eta", std::to_string((*model)->info.spec.eta)},
                 {"threshold", std::to_string((*model)->info.threshold)}});
  options.threads = threads;
  options.max_sessions = max_sessions;
  options.max_sessions_per_peer = max_sessions_per_peer;
  options.model_path = model_path;
  // A reload (SIGHUP) uses the same scorer choice.
  options.loader = [c = *choice](const std::string& path) { return sed::LoadServedModel(path, c); };
  options.connection.session.idle_timeout_ms = static_cast<uint32_t>(idle_timeout_s * 1000);
  options.connection.frame_timeout_ms = static_cast<int>(frame_timeout_s * 1000);
  options.observer_batch_ms = observer_batch_ms;
  options.connection.session.lateness_seconds = lateness_s;
  options.connection.session.stream_grace_seconds = stream_grace_s;
  std::unique_ptr<sed::Server> server;
  sed::Status s = sed::Server::Create(options, *model, &server);
  if (!s.ok()) {
    std::fprintf(stderr, "sed_daemon: error: %s\n", s.ToString().c_str());
    return 1;
  }
  server->Run();
  return 0;
}
