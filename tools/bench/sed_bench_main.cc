// sed_bench: what the daemon's decisions cost (issue 6).
//   (a) the model: TorchScript on a single window (what the daemon did before the fast path),
//       TorchScript on a batch of 64 (per window: the bound a cross-session batcher could reach),
//       the Eigen fast path stateless and sliding (one session's consecutive windows through one
//       state, as the daemon runs it), all in the same run on the same windows; median over
//       repeats of the mean time per decision. The fast path's |dp| to TorchScript on those
//       windows is printed with them.
//   (b) fleet: a real sed_daemon child process and N simulated robots at real rates, one
//       connection each (tools/bench/bench_fleet.h): latency p50/p99/p99.9, decisions/s, the
//       daemon's CPU and RSS, memory per session, the bench's own CPU.
//   (c) saturation: a few connections streaming as fast as possible: decisions/s sustained, and
//       per second of the daemon's CPU (the figure that does not depend on what else runs).
//   (d) training: LSTM epoch time, ours against Python PyTorch (tools/bench/bench_train.h); opt-in.
//   (soak) issue 7, opt-in: N robots at real rate for many minutes (tools/soak.sh); decisions
//       counted by the robots and by the daemon's connection_close logs must agree, and the
//       daemon's RSS and open fds must stay flat after a warm-up.
//   (o) opt-in: what observers and the HTTP side cost the robots (tools/bench/bench_observers.h):
//   one
//       fleet of --obs-robots against a plain daemon, one with --http, --observers reading
//       observers and /healthz polled (its latency), one with a stalled observer too (it must be
//       dropped, with the reason logged), and a plain one again for the noise.
//   (s) opt-in: one fleet against daemons that are not the bench's (--connect, e.g. HAProxy in
//       front of several, tools/scaleout.sh), robots spread over the targets, reconnecting with
//       --reconnect-attempts: latency per target, reconnects, the gap until the first decision
//       again, and the decisions missing on robots that never lost their connection.
//   sed_bench [--model FILE.pt | --kind lstm --tau 5] [--parts a,b,c,d,o,soak] [--repeats 15]
//             [--calls 300] [--robots 1,100,1000] [--seconds 20] [--daemon PATH] [--quick]
//             [--soak-minutes 10] [--soak-sessions 1000] [--json FILE]
#include <torch/torch.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "bench_fleet.h"
#include "bench_observers.h"
#include "bench_train.h"
#include "sedmon/cli_main.h"
#include "sedmon/client.h"
#include "sedmon/dataset.h"
#include "sedmon/fast_scorer.h"
#include "sedmon/features.h"
#include "sedmon/model.h"
#include "sedmon/model_file.h"
#include "sedmon/model_loader.h"
#include "sedmon/scorer.h"
#include "sedmon/torchscript_export.h"
#include "sedmon/torchscript_scorer.h"

namespace {

using Clock = std::chrono::steady_clock;

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// Median over `repeats` of the mean microseconds per unit of `run` (which does `units` units).
template <typename F>
double MedianUs(int repeats, int units, F run) {
  std::vector<double> us;
  for (int r = 0; r < repeats; ++r) {
    const auto t0 = Clock::now();
    run(r);
    const std::chrono::duration<double, std::micro> d = Clock::now() - t0;
    us.push_back(d.count() / units);
  }
  return Median(us);
}

// A model with the paper's sizes trained for one epoch on random windows (so that its biases and
// calibration are not the initial ones), exported like `train_sed fit` does.
sed::Status MakeRandomModel(const std::string& kind_name, double tau, const std::string& path) {
  SED_ASSIGN_OR_RETURN(sed::models::ModelKind kind, sed::models::ParseModelKind(kind_name));
  const int blocks = static_cast<int>(std::lround(tau / sed::kBlockSeconds)) + 1;
  torch::manual_seed(5);
  sed::models::HyperParams hp;
  hp.max_epochs = 1;
  hp.threads = 1;
  hp.lbfgs_max_iter = 20;
  auto data = [&](int64_t n) {
    return sed::models::Dataset{torch::randn({n, blocks, sed::kNumBlockFeatures}),
                                (torch::rand({n}) < 0.2).to(torch::kInt64)};
  };
  SED_ASSIGN_OR_RETURN(sed::models::TrainedModel m,
                       sed::models::Train(kind, hp, data(256), data(64)));
  m.set_platt(1.2, -0.5);
  sed::models::Normalizer norm{torch::randn({sed::kNumBlockFeatures}),
                               torch::rand({sed::kNumBlockFeatures}) + 0.5};
  sed::ModelInfo info;
  info.spec = sed::WindowSpec{tau, 0.0};
  return sed::models::ExportTorchScript(m, norm, info, path);
}

// Part (a). Fills (*out)["model"]; returns the process exit code.
int RunModelPart(const std::string& model_path, bool random, int repeats, int calls,
                 nlohmann::json* out) {
  auto serving = sed::LoadModelFile(model_path);
  if (!serving.ok()) {
    std::fprintf(stderr, "sed_bench: error: %s\n", serving.status().ToString().c_str());
    return 1;
  }
  auto fast = sed::CreateFastScorer(*serving);
  if (!fast.ok()) {
    std::fprintf(stderr, "sed_bench: error: %s\n", fast.status().ToString().c_str());
    return 1;
  }
  sed::TorchScriptScorer torchscript(*serving);
  sed::FastScorer& f = **fast;
  const int T = serving->info.spec.blocks(), F = sed::kNumBlockFeatures, kBatch = 64;

  // One session's stream of raw blocks around the model's normalisation, ~10% NaN; window k
  // starts at block k.
  std::mt19937 rng(9);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  const int stream_blocks = std::max(calls, kBatch) + T - 1;
  std::vector<float> stream(static_cast<size_t>(stream_blocks) * F);
  for (int b = 0; b < stream_blocks; ++b) {
    for (int i = 0; i < F; ++i) {
      stream[b * F + i] = u(rng) < 0.1f ? std::numeric_limits<float>::quiet_NaN()
                                        : f.norm_mean()[i] + f.norm_std()[i] * normal(rng);
    }
  }
  auto window = [&](int k) { return stream.data() + static_cast<size_t>(k) * F; };
  torch::Tensor batch = torch::empty({kBatch, T, F});
  for (int k = 0; k < kBatch; ++k) {
    std::copy(window(k), window(k) + T * F, batch[k].data_ptr<float>());
  }

  // Equality on the benchmark's own windows, and warm-up of both (TorchScript's profiling executor
  // optimises over its first calls).
  double dp = 0.0;
  {
    auto state = f.NewState();
    for (int k = 0; k < calls; ++k) {
      auto a = f.Score(window(k), k, state.get());
      auto b = torchscript.Score(window(k));
      if (!a.ok() || !b.ok()) {
        std::fprintf(stderr, "sed_bench: error: %s\n",
                     (!a.ok() ? a.status() : b.status()).ToString().c_str());
        return 1;
      }
      dp = std::max(dp, std::fabs(static_cast<double>(*a) - *b));
    }
    for (int i = 0; i < 3; ++i) (void)serving->Predict(batch);
  }

  float sink = 0;  // keeps the calls from being optimised away
  const double ts_us = MedianUs(repeats, calls, [&](int) {
    for (int k = 0; k < calls; ++k) sink += *torchscript.Score(window(k));
  });
  const int batches = std::max(1, calls / kBatch);
  const double ts_batched_us = MedianUs(repeats, batches * kBatch, [&](int) {
    for (int i = 0; i < batches; ++i) sink += (*serving->Predict(batch))[0].item<float>();
  });
  const double fast_us = MedianUs(repeats, calls, [&](int) {
    for (int k = 0; k < calls; ++k) sink += *f.Score(window(k));
  });
  // A fresh state per repeat: its first window projects all T blocks, the others one each.
  const double sliding_us = MedianUs(repeats, calls, [&](int) {
    auto state = f.NewState();
    for (int k = 0; k < calls; ++k) sink += *f.Score(window(k), k, state.get());
  });

  const sed::Architecture& arch = serving->info.architecture;
  std::printf("model %s (%s), %d blocks, hidden %d/%d %s; %d repeats x %d decisions, median\n",
              serving->info.Id().c_str(), random ? "random, 1 epoch" : model_path.c_str(), T,
              static_cast<int>(arch.hidden1), static_cast<int>(arch.hidden2),
              arch.activation.c_str(), repeats, calls);
  std::printf("%-34s %12s %18s\n", "path", "us/decision", "torchscript/this");
  auto row = [&](const char* name, double us) {
    std::printf("%-34s %12.2f %18.1f\n", name, us, ts_us / us);
  };
  row("torchscript, single window", ts_us);
  row("torchscript, batch 64 (per window)", ts_batched_us);
  row("fast, stateless", fast_us);
  row(f.NewState() ? "fast, sliding (one state)" : "fast, sliding (stateless kind)", sliding_us);
  std::printf("max |p_fast - p_torchscript| on these windows: %.3g\n", dp);
  if (sink == 12345.678f) std::printf(" \n");

  (*out)["model"] = {{"id", serving->info.Id()},
                     {"kind", serving->info.kind},
                     {"blocks", T},
                     {"repeats", repeats},
                     {"calls", calls},
                     {"torchscript_us", ts_us},
                     {"torchscript_batched_us", ts_batched_us},
                     {"fast_us", fast_us},
                     {"fast_sliding_us", sliding_us},
                     {"max_abs_dp", dp}};
  return 0;
}

}  // namespace

namespace {

std::vector<int> ParseIntList(const std::string& text) {
  std::vector<int> out;
  std::stringstream ss(text);
  for (std::string item; std::getline(ss, item, ',');) {
    try {
      size_t used = 0;
      const int v = std::stoi(item, &used);
      if (used != item.size() || v <= 0) return {};
      out.push_back(v);
    } catch (...) {
      return {};
    }
  }
  return out;
}

// The machine is shared: the figures mean little without the load they were taken under.
std::string LoadAverage() {
  std::ifstream f("/proc/loadavg");
  double a = 0, b = 0, c = 0;
  f >> a >> b >> c;
  char text[64];
  std::snprintf(text, sizeof text, "%.2f %.2f %.2f", a, b, c);
  return text;
}

// The daemon beside sed_bench: /usr/bin installed, build/bin in the build tree.
std::string DefaultDaemonPath() {
  std::error_code ec;
  const std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec) return "build/bin/sed_daemon";
  return (self.parent_path() / "sed_daemon").string();
}

struct SoakFlags {
  double minutes = 10, round_s = 120, sample_s = 10, warmup_s = 60;
  int sessions = 1000;
  double rss_tolerance_mb = 20;
  int fd_tolerance = 2;
};

// Least-squares slope of y over t.
double Slope(const std::vector<double>& t, const std::vector<double>& y) {
  const size_t n = t.size();
  if (n < 2) return 0;
  double mt = 0, my = 0;
  for (size_t i = 0; i < n; ++i) mt += t[i] / n, my += y[i] / n;
  double num = 0, den = 0;
  for (size_t i = 0; i < n; ++i) num += (t[i] - mt) * (y[i] - my), den += (t[i] - mt) * (t[i] - mt);
  return den > 0 ? num / den : 0;
}

// The soak part: runs the robots, stops the daemon (so that every connection_close is logged),
// compares the counts and judges flatness. 0 when all holds, 1 when a check failed, 2 on an error.
int RunSoakPart(const SoakFlags& f, int window_blocks, int bench_threads, sed::DaemonProcess* d,
                nlohmann::json* out) {
  sed::bench::SoakOptions so;
  so.robots = f.sessions;
  so.seconds = f.minutes * 60;
  so.round_seconds = f.round_s;
  so.sample_seconds = f.sample_s;
  so.window_blocks = window_blocks;
  so.threads = bench_threads;
  so.port = d->port();
  so.daemon_pid = d->pid();
  std::printf(
      "\nsoak: %d sessions at real rate for %g min, a new session per robot every %g s; "
      "daemon pid %d, log %s; load average %s\n%8s %9s %6s %8s\n",
      f.sessions, f.minutes, f.round_s, static_cast<int>(d->pid()), d->log_path().c_str(),
      LoadAverage().c_str(), "t_s", "rss_mb", "fds", "cpu_s");
  std::fflush(stdout);
  so.on_sample = [](const sed::bench::SoakSample& s) {
    std::printf("%8.1f %9.1f %6d %8.1f\n", s.t_s, s.rss_kib / 1024.0, s.fds, s.cpu_s);
    std::fflush(stdout);
  };
  auto r = sed::bench::RunSoak(so);
  if (!r.ok()) {
    std::fprintf(stderr, "sed_bench: error: soak: %s (daemon log %s)\n",
                 r.status().ToString().c_str(), d->log_path().c_str());
    return 2;
  }
  auto last = sed::ReadProcStats(d->pid());
  const int stop_rc = d->Stop();
  const sed::bench::LoggedSessions logged = sed::bench::ParseConnectionCloses(d->Log());

  // Flatness after the warm-up: RSS growth over its value at the warm-up, and the slope; fds with
  // no session open (between rounds) against the first such count, and never above it + sessions.
  std::vector<double> t, rss;
  double rss_warm = -1, rss_max_after = 0;
  int fds_max = 0;
  for (const auto& s : r->samples) {
    fds_max = std::max(fds_max, s.fds);
    if (s.t_s + 1e-9 < f.warmup_s) continue;
    if (rss_warm < 0) rss_warm = s.rss_kib / 1024.0;
    rss_max_after = std::max(rss_max_after, s.rss_kib / 1024.0);
    t.push_back(s.t_s / 60.0);
    rss.push_back(s.rss_kib / 1024.0);
  }
  const double rss_end = r->samples.empty() ? 0 : r->samples.back().rss_kib / 1024.0;
  const double rss_growth = rss_warm < 0 ? 0 : rss_max_after - rss_warm;
  const double slope = Slope(t, rss);  // MiB per minute
  const int idle_first = r->idle_samples.empty() ? 0 : r->idle_samples.front().fds;
  int idle_max = idle_first;
  for (const auto& s : r->idle_samples) idle_max = std::max(idle_max, s.fds);
  const double cpu_s = r->samples.empty() ? 0 : r->samples.back().cpu_s - r->samples.front().cpu_s;
  const double cpu_span =
      r->samples.size() < 2 ? 0 : r->samples.back().t_s - r->samples.front().t_s;
  const double cpu_pct = cpu_span > 0 ? 100.0 * cpu_s / cpu_span : 0;

  bool ok = true;
  std::vector<std::string> why;
  auto check = [&](bool c, const std::string& what) {
    if (!c) {
      ok = false;
      why.push_back(what);
    }
  };
  check(r->failed_sessions == 0,
        std::to_string(r->failed_sessions) + " sessions failed (" + r->first_failure + ")");
  check(r->decisions == r->expected_decisions, "decisions received != expected");
  check(r->goodbye_decisions == r->decisions, "Goodbye.decisions_sent != received");
  check(logged.sessions == r->sessions, "connection_close events != sessions");
  check(logged.decisions == r->decisions, "decisions in the daemon's log != received");
  int robots_differing = 0;
  for (const auto& [robot, n] : r->decisions_by_robot) {
    auto it = logged.decisions_by_robot.find(robot);
    if (it == logged.decisions_by_robot.end() || it->second != n) ++robots_differing;
  }
  check(robots_differing == 0, std::to_string(robots_differing) + " robots' counts differ");
  check(rss_growth <= f.rss_tolerance_mb, "RSS grew by more than the tolerance after warm-up");
  check(idle_max - idle_first <= f.fd_tolerance, "open fds with no session grew");
  check(fds_max <= idle_first + f.sessions + f.fd_tolerance, "open fds above sessions + idle");
  check(stop_rc == 0, "the daemon's exit code after SIGTERM was " + std::to_string(stop_rc));

  std::printf(
      "soak: %d rounds, %lld sessions, %.1f s; decisions received %lld, expected %lld, in "
      "goodbyes %lld, in the daemon's connection_close logs %lld (%lld sessions logged); "
      "%d robots' counts differ; errors %lld\n",
      r->rounds, static_cast<long long>(r->sessions), r->seconds,
      static_cast<long long>(r->decisions), static_cast<long long>(r->expected_decisions),
      static_cast<long long>(r->goodbye_decisions), static_cast<long long>(logged.decisions),
      static_cast<long long>(logged.sessions), robots_differing, static_cast<long long>(r->errors));
  std::printf(
      "soak: RSS %.1f MiB at %g s, max after %.1f (+%.1f, tolerance %.1f), %.1f at the end, "
      "slope %+.3f MiB/min; fds with no session %d -> max %d (tolerance +%d), max %d with "
      "sessions; daemon CPU %.1f%% of a core (%.1f s); last RSS %.1f MiB\n",
      rss_warm, f.warmup_s, rss_max_after, rss_growth, f.rss_tolerance_mb, rss_end, slope,
      idle_first, idle_max, f.fd_tolerance, fds_max, cpu_pct, cpu_s,
      last.ok() ? last->rss_kib / 1024.0 : 0.0);
  for (const std::string& w : why) std::printf("soak: FAILED: %s\n", w.c_str());
  if (ok) std::printf("soak: ok\n");
  std::fflush(stdout);
  nlohmann::json samples = nlohmann::json::array(), idle = nlohmann::json::array();
  for (const auto& s : r->samples) samples.push_back({s.t_s, s.rss_kib, s.fds, s.cpu_s});
  for (const auto& s : r->idle_samples) idle.push_back({s.t_s, s.rss_kib, s.fds, s.cpu_s});
  (*out)["soak"] = {{"sessions", f.sessions},
                    {"minutes", f.minutes},
                    {"round_s", f.round_s},
                    {"rounds", r->rounds},
                    {"sessions_total", r->sessions},
                    {"seconds", r->seconds},
                    {"decisions", r->decisions},
                    {"expected_decisions", r->expected_decisions},
                    {"goodbye_decisions", r->goodbye_decisions},
                    {"logged_decisions", logged.decisions},
                    {"logged_sessions", logged.sessions},
                    {"robots_differing", robots_differing},
                    {"errors", r->errors},
                    {"failed_sessions", r->failed_sessions},
                    {"rss_mb_at_warmup", rss_warm},
                    {"rss_mb_max_after_warmup", rss_max_after},
                    {"rss_mb_end", rss_end},
                    {"rss_growth_mb", rss_growth},
                    {"rss_slope_mb_per_min", slope},
                    {"rss_tolerance_mb", f.rss_tolerance_mb},
                    {"idle_fds_first", idle_first},
                    {"idle_fds_max", idle_max},
                    {"fds_max", fds_max},
                    {"cpu_pct", cpu_pct},
                    {"samples_t_rss_kib_fds_cpu_s", samples},
                    {"idle_samples_t_rss_kib_fds_cpu_s", idle},
                    {"daemon_exit", stop_rc},
                    {"ok", ok}};
  return ok ? 0 : 1;
}

// (o): the same fleet four times, each against a fresh daemon: plain; with --http, `observers`
// reading observers and /healthz polled every 100 ms; the same plus one stalled observer (never
// reads); plain again (the run-to-run noise). 0: every fleet got all its decisions and the stalled
// observer was dropped with a logged reason; 1: not; 2: could not run.
using StartDaemonFn = std::function<std::unique_ptr<sed::DaemonProcess>(
    const std::string&, const std::vector<std::string>&)>;
int RunObserverPart(int robots, int observers, double seconds, int window_blocks, int bench_threads,
                    const StartDaemonFn& start_daemon, nlohmann::json* out) {
  struct Config {
    const char* name;
    bool http;
    int observers, stalled;
  };
  const Config configs[] = {{"plain", false, 0, 0},
                            {"http_observers", true, observers, 0},
                            {"http_observers_stalled", true, observers, 1},
                            {"plain_again", false, 0, 0}};
  std::printf(
      "\nobservers (o): %d robots for %g s per run, a fresh daemon each; %d reading observers, "
      "/healthz every 100 ms; load average %s\n",
      robots, seconds, observers, LoadAverage().c_str());
  std::printf("%-24s %10s %9s %9s %9s %9s %7s %11s %8s %8s %8s %8s\n", "run", "decisions", "p50_us",
              "p99_us", "p999_us", "srv_p99", "cpu_%", "obs_events", "stalled", "hz_p50ms",
              "hz_p99ms", "hz_max");
  bool ok = true;
  for (const Config& c : configs) {
    std::vector<std::string> more;
    if (c.http) more = {"--http", "127.0.0.1:0", "--max-observers", "64"};
    auto d = start_daemon(std::string("observers_") + c.name, more);
    if (!d) return 2;
    std::unique_ptr<sed::bench::ObserverLoad> load;
    if (c.observers + c.stalled > 0) {
      sed::bench::ObserverLoadOptions lo;
      lo.port = d->port();
      lo.http_port = d->http_port();
      lo.observers = c.observers;
      lo.stalled = c.stalled;
      auto l = sed::bench::ObserverLoad::Start(lo);
      if (!l.ok()) {
        std::fprintf(stderr, "sed_bench: error: observers: %s\n", l.status().ToString().c_str());
        return 2;
      }
      load = std::move(*l);
    }
    sed::bench::FleetOptions fo;
    fo.robots = robots;
    fo.seconds = seconds;
    fo.window_blocks = window_blocks;
    fo.threads = bench_threads;
    fo.port = d->port();
    fo.daemon_pid = d->pid();
    auto r = sed::bench::RunFleet(fo);
    if (!r.ok()) {
      std::fprintf(stderr, "sed_bench: error: observers fleet: %s (daemon log %s)\n",
                   r.status().ToString().c_str(), d->log_path().c_str());
      return 2;
    }
    sed::bench::ObserverLoadResult lr;
    if (load) lr = load->Stop();
    const std::string log = d->Log();
    const int stop_rc = d->Stop();
    // The daemon says why it dropped the stalled observer (fell behind, or slow reader).
    const bool drop_logged = log.find("the observer fell behind") != std::string::npos ||
                             (log.find("role=observer") != std::string::npos &&
                              log.find("reason=\"slow reader\"") != std::string::npos);
    const bool complete = r->failed_robots == 0 && r->decisions == r->expected_decisions &&
                          r->goodbye_decisions == r->decisions;
    const bool stalled_ok = c.stalled == 0 || (lr.stalled_dropped == c.stalled && drop_logged);
    const bool readers_ok = lr.readers_dropped == 0 && lr.healthz_failed == 0;
    std::printf("%-24s %10lld %9.0f %9.0f %9.0f %9.0f %7.1f %11lld %8s %8.2f %8.2f %8.2f\n", c.name,
                static_cast<long long>(r->decisions), r->p50_us, r->p99_us, r->p999_us,
                r->server_p99_us, r->daemon_cpu_pct, static_cast<long long>(lr.events),
                c.stalled == 0 ? "-" : (stalled_ok ? "dropped" : "KEPT"), lr.healthz_p50_ms,
                lr.healthz_p99_ms, lr.healthz_max_ms);
    if (!complete || !stalled_ok || !readers_ok) {
      ok = false;
      std::printf(
          "  ^ %d robots failed (%s); %lld decisions, %lld expected; %d readers dropped, %lld "
          "healthz failed; stalled dropped %d, logged %d\n",
          r->failed_robots, r->first_failure.c_str(), static_cast<long long>(r->decisions),
          static_cast<long long>(r->expected_decisions), lr.readers_dropped,
          static_cast<long long>(lr.healthz_failed), lr.stalled_dropped, drop_logged ? 1 : 0);
    }
    std::fflush(stdout);
    (*out)["observers"][c.name] = {{"robots", robots},
                                   {"seconds", seconds},
                                   {"http", c.http},
                                   {"observers", c.observers},
                                   {"stalled_observers", c.stalled},
                                   {"decisions", r->decisions},
                                   {"expected_decisions", r->expected_decisions},
                                   {"failed_robots", r->failed_robots},
                                   {"p50_us", r->p50_us},
                                   {"p99_us", r->p99_us},
                                   {"p999_us", r->p999_us},
                                   {"server_p99_us", r->server_p99_us},
                                   {"cpu_pct", r->daemon_cpu_pct},
                                   {"observer_events", lr.events},
                                   {"readers_dropped", lr.readers_dropped},
                                   {"stalled_dropped", lr.stalled_dropped},
                                   {"stalled_drop_logged", drop_logged},
                                   {"healthz", lr.healthz},
                                   {"healthz_failed", lr.healthz_failed},
                                   {"healthz_p50_ms", lr.healthz_p50_ms},
                                   {"healthz_p99_ms", lr.healthz_p99_ms},
                                   {"healthz_max_ms", lr.healthz_max_ms},
                                   {"daemon_exit", stop_rc}};
  }
  return ok ? 0 : 1;
}

// "name=host:port,host:port" -> targets (a bare host:port is named after itself).
bool ParseTargets(const std::string& text, std::vector<sed::bench::FleetTarget>* targets) {
  std::stringstream ss(text);
  for (std::string item; std::getline(ss, item, ',');) {
    sed::bench::FleetTarget t;
    const size_t eq = item.find('=');
    if (eq != std::string::npos) {
      t.name = item.substr(0, eq);
      item = item.substr(eq + 1);
    }
    if (sed::Status s = sed::ParseHostPort(item, &t.host, &t.port); !s.ok()) {
      std::fprintf(stderr, "sed_bench: error: --connect '%s': %s\n", text.c_str(),
                   s.message().c_str());
      return false;
    }
    targets->push_back(t);
  }
  if (targets->empty()) {
    std::fprintf(stderr, "sed_bench: error: --connect: expected [name=]host:port,...\n");
    return false;
  }
  return true;
}

// Part s: 0 when every robot finished (reconnecting as it had to), 1 when some did not, 2 when the
// fleet could not run.
int RunScaleoutPart(const std::vector<sed::bench::FleetTarget>& targets, int robots, double seconds,
                    int window_blocks, int threads, int reconnect_attempts, nlohmann::json* out) {
  sed::bench::FleetOptions fo;
  fo.robots = robots;
  fo.seconds = seconds;
  fo.window_blocks = window_blocks;
  fo.threads = threads;
  fo.targets = targets;
  fo.reconnect.max_attempts = reconnect_attempts;
  fo.reconnect.initial_backoff_ms = 50;
  fo.reconnect.max_backoff_ms = 1000;
  std::printf(
      "\nscale-out fleet: %d robots for %g s over %zu target(s), reconnect attempts %d "
      "(backoff 50 ms doubling to 1 s, jitter 50 %%); load average %s\n",
      robots, seconds, targets.size(), reconnect_attempts, LoadAverage().c_str());
  std::fflush(stdout);
  auto r = sed::bench::RunFleet(fo);
  if (!r.ok()) {
    std::fprintf(stderr, "sed_bench: error: scale-out fleet: %s\n", r.status().ToString().c_str());
    return 2;
  }
  std::printf("%-12s %7s %9s %9s\n", "target", "robots", "p50_us", "p99_us");
  nlohmann::json by_target = nlohmann::json::array();
  for (const auto& t : r->by_target) {
    std::printf("%-12s %7d %9.0f %9.0f\n", t.name.c_str(), t.robots, t.p50_us, t.p99_us);
    by_target.push_back({{"name", t.name},
                         {"robots", t.robots},
                         {"latency_count", t.latency_count},
                         {"p50_us", t.p50_us},
                         {"p99_us", t.p99_us}});
  }
  std::printf(
      "decisions %lld; robots reconnected %d (%d reconnects), first decision again after "
      "p50 %.0f ms, p99 %.0f ms, max %.0f ms (%lld of them); messages dropped while away %lld\n"
      "robots that kept their connection %d: decisions missing %lld (of %lld each); errors %lld; "
      "robots failed %d%s%s\n",
      static_cast<long long>(r->decisions), r->reconnected_robots, r->reconnects, r->gap_p50_ms,
      r->gap_p99_ms, r->gap_max_ms, static_cast<long long>(r->gap_count),
      static_cast<long long>(r->dropped_messages), r->survivor_robots,
      static_cast<long long>(r->survivor_decisions_missing),
      static_cast<long long>(r->expected_per_robot), static_cast<long long>(r->errors),
      r->failed_robots, r->first_failure.empty() ? "" : ": ", r->first_failure.c_str());
  std::fflush(stdout);
  (*out)["scaleout"] = {{"robots", robots},
                        {"seconds", seconds},
                        {"reconnect_attempts", reconnect_attempts},
                        {"decisions", r->decisions},
                        {"goodbye_decisions", r->goodbye_decisions},
                        {"errors", r->errors},
                        {"failed_robots", r->failed_robots},
                        {"first_failure", r->first_failure},
                        {"reconnected_robots", r->reconnected_robots},
                        {"reconnects", r->reconnects},
                        {"gap_count", r->gap_count},
                        {"gap_p50_ms", r->gap_p50_ms},
                        {"gap_p99_ms", r->gap_p99_ms},
                        {"gap_max_ms", r->gap_max_ms},
                        {"dropped_messages", r->dropped_messages},
                        {"survivor_robots", r->survivor_robots},
                        {"expected_per_robot", r->expected_per_robot},
                        {"survivor_decisions_missing", r->survivor_decisions_missing},
                        {"send_late_p99_us", r->send_late_p99_us},
                        {"by_target", by_target}};
  return r->failed_robots > 0 ? 1 : 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "sed_bench: the daemon's cost: the model alone (a), a fleet of robots (b), "
      "saturation (c); training epoch time against Python PyTorch (d)"};
  std::string model_path, kind = "lstm", json, parts = "a,b,c", robots_text = "1,100,1000";
  std::string daemon = DefaultDaemonPath();
  double tau = 5.0, seconds = 20, sat_seconds = 5;
  int repeats = 15, calls = 300, daemon_threads = 1, bench_threads = 2, sat_connections = 4;
  int obs_robots = 1000, observers = 10;
  std::string connect, write_model;
  int reconnect_attempts = 0;
  bool quick = false;
  sed::bench::TrainingBenchOptions train;
  train.python_script = std::string(SED_SOURCE_ROOT) + "/tools/bench_train.py";
  SoakFlags soak;
  sed::cli::AddVersionFlag(app, "sed_bench");
  app.add_option("--model", model_path, "Exported model (default: a fresh random one)");
  app.add_option("--kind", kind, "Kind of the random model: lr, dnn, gru, lstm")
      ->capture_default_str();
  app.add_option("--tau", tau, "Observation window of the random model, seconds")
      ->capture_default_str();
  app.add_option("--parts", parts,
                 "Which parts, a comma list: a (model), b (fleet), c (saturation), o (observers "
                 "and HTTP), d (training vs "
                 "Python; minutes), soak (tools/soak.sh), s (--connect: running daemons)")
      ->capture_default_str();
  app.add_option("--repeats", repeats, "(a) repeats (the median is reported)")
      ->capture_default_str();
  app.add_option("--calls", calls, "(a) decisions per repeat")->capture_default_str();
  app.add_option("--robots", robots_text, "(b) fleet sizes, comma separated (up to 5000)")
      ->capture_default_str();
  app.add_option("--seconds", seconds, "(b) seconds each fleet streams")->capture_default_str();
  app.add_option("--sat-connections", sat_connections, "(c) connections")
      ->check(CLI::Range(1, 64))
      ->capture_default_str();
  app.add_option("--sat-seconds", sat_seconds, "(c) measured seconds")->capture_default_str();
  app.add_option("--daemon", daemon, "sed_daemon binary")->capture_default_str();
  app.add_option("--daemon-threads", daemon_threads, "sed_daemon --threads")
      ->check(CLI::Range(1, 64))
      ->capture_default_str();
  app.add_option("--bench-threads", bench_threads, "(b, c) the bench's I/O threads")
      ->check(CLI::Range(1, 64))
      ->capture_default_str();
  app.add_option("--train-windows", train.windows, "(d) training windows")->capture_default_str();
  app.add_option("--train-batch", train.batch, "(d) mini-batch size")->capture_default_str();
  app.add_option("--train-threads", train.threads, "(d) threads, for both")->capture_default_str();
  app.add_option("--train-epochs", train.epochs, "(d) epochs timed")->capture_default_str();
  app.add_option("--soak-minutes", soak.minutes, "(soak) minutes of streaming")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--soak-sessions", soak.sessions, "(soak) concurrent sessions (robots)")
      ->check(CLI::Range(1, 5000))
      ->capture_default_str();
  app.add_option("--soak-round-s", soak.round_s,
                 "(soak) seconds per session; then every robot reconnects")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--soak-sample-s", soak.sample_s, "(soak) seconds between RSS/fd samples")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--soak-warmup-s", soak.warmup_s, "(soak) warm-up before flatness is judged")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--soak-rss-tolerance-mb", soak.rss_tolerance_mb,
                 "(soak) allowed RSS growth after the warm-up, MiB")
      ->capture_default_str();
  app.add_option("--soak-fd-tolerance", soak.fd_tolerance,
                 "(soak) allowed growth of open fds with no session open")
      ->capture_default_str();
  app.add_option("--obs-robots", obs_robots, "(o) robots of the fleet beside the observers")
      ->check(CLI::Range(1, 5000))
      ->capture_default_str();
  app.add_option("--observers", observers, "(o) reading observers (and one stalled one)")
      ->check(CLI::Range(1, 64))
      ->capture_default_str();
  app.add_option("--connect", connect,
                 "(s) the daemons to drive, [name=]host:port,... (robot i takes target i mod N), "
                 "e.g. a balancer and one daemon directly; --model must be theirs");
  app.add_option("--reconnect-attempts", reconnect_attempts,
                 "(s) attempts per lost connection (0: a lost connection fails the robot)")
      ->check(CLI::Range(0, 1000))
      ->capture_default_str();
  app.add_option("--write-model", write_model,
                 "Write the random model (--kind, --tau) to this file and exit (for daemons "
                 "that part s drives)");
  app.add_flag("--quick", quick,
               "(a) 5 repeats of 100 decisions; (b) 10 and 100 robots for 8 s; (c) 2 s; (d) 5000 "
               "windows, 1 epoch");
  app.add_option("--json", json, "Write the figures as JSON to this file, or - for stdout");
  SED_PARSE_FLAGS(app, argc, argv);
  // --json -: the report alone on stdout; the tables, printed as they come, go to stderr.
  int json_fd = -1;
  if (json == "-") {
    std::fflush(stdout);
    json_fd = ::dup(STDOUT_FILENO);
    ::dup2(STDERR_FILENO, STDOUT_FILENO);
  }
  nlohmann::json out = nlohmann::json::object();
  auto write_report = [&]() -> bool {
    if (json.empty()) return true;
    if (json_fd < 0) {
      const sed::Status s = sed::cli::WriteJsonReport(json, out);
      if (!s.ok()) std::fprintf(stderr, "sed_bench: error: --json: %s\n", s.ToString().c_str());
      return s.ok();
    }
    nlohmann::json report = out;
    report["schema_version"] = sed::cli::kReportSchemaVersion;
    const std::string text = report.dump(2) + "\n";
    return ::write(json_fd, text.data(), text.size()) == static_cast<ssize_t>(text.size());
  };
  if (quick) {
    repeats = 5;
    calls = 100;
    if (app.count("--robots") == 0) robots_text = "10,100";
    if (app.count("--seconds") == 0) seconds = 8;
    if (app.count("--sat-seconds") == 0) sat_seconds = 2;
    if (app.count("--train-windows") == 0) train.windows = 5000;
    if (app.count("--train-epochs") == 0) train.epochs = 1;
    if (app.count("--obs-robots") == 0) obs_robots = 100;
  }
  bool part_a = false, part_b = false, part_c = false, part_d = false, part_soak = false,
       part_o = false, part_s = false;
  {
    std::stringstream ss(parts);
    for (std::string p; std::getline(ss, p, ',');) {
      bool* flag = p == "a"      ? &part_a
                   : p == "b"    ? &part_b
                   : p == "c"    ? &part_c
                   : p == "d"    ? &part_d
                   : p == "soak" ? &part_soak
                   : p == "o"    ? &part_o
                   : p == "s"    ? &part_s
                                 : nullptr;
      if (flag == nullptr) {
        std::fprintf(stderr,
                     "sed_bench: error: --parts '%s': expected a list of a, b, c, d, o, soak, s\n",
                     parts.c_str());
        return 2;
      }
      *flag = true;
    }
  }
  const std::vector<int> fleet_sizes = ParseIntList(robots_text);
  if (fleet_sizes.empty() || *std::max_element(fleet_sizes.begin(), fleet_sizes.end()) > 5000) {
    std::fprintf(stderr,
                 "sed_bench: error: --robots '%s': expected sizes 1..5000, e.g. 1,100,1000\n",
                 robots_text.c_str());
    return 2;
  }
  torch::set_num_threads(1);  // as sed_daemon: a decision is a batch of one
  if (!write_model.empty()) {
    if (sed::Status s = MakeRandomModel(kind, tau, write_model); !s.ok()) {
      std::fprintf(stderr, "sed_bench: error: --write-model: %s\n", s.ToString().c_str());
      return 1;
    }
    return 0;
  }
  std::vector<sed::bench::FleetTarget> targets;
  if (part_s != !connect.empty()) {
    std::fprintf(stderr, "sed_bench: error: --parts s and --connect go together\n");
    return 2;
  }
  if (part_s && !ParseTargets(connect, &targets)) return 2;

  std::string tmp;
  if (model_path.empty()) {
    tmp = (std::filesystem::temp_directory_path() /
           ("sed_bench_" + std::to_string(::getpid()) + ".pt"))
              .string();
    sed::Status s = MakeRandomModel(kind, tau, tmp);
    if (!s.ok()) {
      std::fprintf(stderr, "sed_bench: error: %s\n", s.ToString().c_str());
      return 1;
    }
    model_path = tmp;
  }
  struct RemoveTmp {
    std::string path;
    ~RemoveTmp() {
      if (!path.empty()) std::filesystem::remove(path);
    }
  } remove_tmp{tmp};

  out["load_average_start"] = LoadAverage();
  if (part_a) {
    const int rc = RunModelPart(model_path, !tmp.empty(), repeats, calls, &out);
    if (rc != 0) return rc;
  }

  if (part_b || part_c || part_soak || part_o || part_s) {
    auto serving = sed::LoadModelFile(model_path);
    if (!serving.ok()) {
      std::fprintf(stderr, "sed_bench: error: %s\n", serving.status().ToString().c_str());
      return 1;
    }
    const int window_blocks = serving->info.spec.blocks();
    const std::string log_dir = std::filesystem::temp_directory_path().string();
    const std::vector<std::string> daemon_args = {
        "--threads", std::to_string(daemon_threads), "--max-sessions", "8192",
        // every simulated robot is 127.0.0.1: the per-peer default (64) would refuse most of them
        "--max-sessions-per-peer", "8192"};
    // A fresh daemon per measurement: the RSS with 0 sessions must not hold an earlier fleet's
    // freed memory (glibc keeps it), and the fleets must not share a warm-up.
    auto start_daemon =
        [&](const std::string& what,
            const std::vector<std::string>& more = {}) -> std::unique_ptr<sed::DaemonProcess> {
      const std::string log =
          log_dir + "/sed_bench_" + std::to_string(::getpid()) + "_" + what + ".log";
      std::vector<std::string> args = daemon_args;
      args.insert(args.end(), more.begin(), more.end());
      auto d = sed::DaemonProcess::Start(daemon, model_path, args, log);
      if (!d.ok()) {
        std::fprintf(stderr, "sed_bench: error: %s\n", d.status().ToString().c_str());
        return nullptr;
      }
      return std::move(*d);
    };
    bool failed = false;
    if (part_b) {
      std::printf(
          "\nfleet: %s --threads %d, model %s (%d blocks); %g s per fleet, %d samples per "
          "100 ms message (OpenFace 30 Hz, openSMILE 100 Hz, robot 10 Hz); bench %d I/O "
          "threads; load average %s\n",
          daemon.c_str(), daemon_threads, serving->info.Id().c_str(), window_blocks, seconds,
          sed::bench::SamplesPerMessage(), bench_threads, LoadAverage().c_str());
      std::printf("%7s %10s %9s %9s %9s %9s %9s %9s %11s %9s %9s %8s %8s %10s\n", "robots",
                  "decisions", "p50_us", "p99_us", "p999_us", "max_us", "srv_p99", "late_p99",
                  "decisions/s", "cpu_%", "bench_%", "rss_mb", "idle_mb", "KiB/sess");
      for (int n : fleet_sizes) {
        auto d = start_daemon("fleet" + std::to_string(n));
        if (!d) return 1;
        sed::bench::FleetOptions fo;
        fo.robots = n;
        fo.seconds = seconds;
        fo.window_blocks = window_blocks;
        fo.threads = bench_threads;
        fo.port = d->port();
        fo.daemon_pid = d->pid();
        auto r = sed::bench::RunFleet(fo);
        if (!r.ok()) {
          std::fprintf(stderr, "sed_bench: error: fleet of %d: %s (daemon log %s)\n", n,
                       r.status().ToString().c_str(), d->log_path().c_str());
          return 1;
        }
        const int stop_rc = d->Stop();
        std::printf(
            "%7d %10lld %9.0f %9.0f %9.0f %9.0f %9.0f %9.0f %11.1f %9.1f %9.1f %8.1f "
            "%8.1f %10.1f\n",
            n, static_cast<long long>(r->decisions), r->p50_us, r->p99_us, r->p999_us, r->max_us,
            r->server_p99_us, r->send_late_p99_us, r->decisions_per_s, r->daemon_cpu_pct,
            r->bench_cpu_pct, r->rss_mb, r->rss_idle_mb, r->kib_per_session);
        if (r->failed_robots > 0 || r->decisions != r->expected_decisions ||
            r->goodbye_decisions != r->decisions) {
          failed = true;
          std::printf(
              "        ^ %d robots failed (%s); %lld decisions received, %lld expected, "
              "%lld in goodbyes\n",
              r->failed_robots, r->first_failure.c_str(), static_cast<long long>(r->decisions),
              static_cast<long long>(r->expected_decisions),
              static_cast<long long>(r->goodbye_decisions));
        }
        std::fflush(stdout);
        out["fleet"][std::to_string(n)] = {{"robots", n},
                                           {"seconds", seconds},
                                           {"decisions", r->decisions},
                                           {"expected_decisions", r->expected_decisions},
                                           {"goodbye_decisions", r->goodbye_decisions},
                                           {"errors", r->errors},
                                           {"failed_robots", r->failed_robots},
                                           {"latency_count", r->latency_count},
                                           {"p50_us", r->p50_us},
                                           {"p99_us", r->p99_us},
                                           {"p999_us", r->p999_us},
                                           {"max_us", r->max_us},
                                           {"server_p50_us", r->server_p50_us},
                                           {"server_p99_us", r->server_p99_us},
                                           {"send_late_p50_us", r->send_late_p50_us},
                                           {"send_late_p99_us", r->send_late_p99_us},
                                           {"measured_s", r->measured_s},
                                           {"decisions_per_s", r->decisions_per_s},
                                           {"cpu_pct", r->daemon_cpu_pct},
                                           {"bench_cpu_pct", r->bench_cpu_pct},
                                           {"rss_mb", r->rss_mb},
                                           {"rss_idle_mb", r->rss_idle_mb},
                                           {"kib_per_session", r->kib_per_session},
                                           {"daemon_exit", stop_rc}};
      }
    }
    if (part_c) {
      auto d = start_daemon("saturation");
      if (!d) return 1;
      sed::bench::SaturationOptions so;
      so.connections = sat_connections;
      so.seconds = sat_seconds;
      so.threads = bench_threads;
      so.port = d->port();
      so.daemon_pid = d->pid();
      auto r = sed::bench::RunSaturation(so);
      if (!r.ok()) {
        std::fprintf(stderr, "sed_bench: error: saturation: %s (daemon log %s)\n",
                     r.status().ToString().c_str(), d->log_path().c_str());
        return 1;
      }
      const int stop_rc = d->Stop();
      std::printf(
          "\nsaturation: %d connections as fast as possible, %.1f s measured, load average "
          "%s\n%11s %9s %13s %9s %8s\n%11.0f %9.1f %13.0f %9.1f %8lld\n",
          r->connections, r->measured_s, LoadAverage().c_str(), "decisions/s", "cpu_%", "per_cpu_s",
          "bench_%", "errors", r->decisions_per_s, r->daemon_cpu_pct,
          r->daemon_cpu_pct > 0 ? r->decisions_per_s * 100.0 / r->daemon_cpu_pct : 0.0,
          r->bench_cpu_pct, static_cast<long long>(r->errors));
      if (r->failed_connections > 0) {
        failed = true;
        std::printf("  ^ %d connections failed (%s)\n", r->failed_connections,
                    r->first_failure.c_str());
      }
      out["saturation"] = {
          {"connections", r->connections},
          {"measured_s", r->measured_s},
          {"decisions", r->decisions},
          {"decisions_per_s", r->decisions_per_s},
          {"cpu_pct", r->daemon_cpu_pct},
          {"decisions_per_cpu_s",
           r->daemon_cpu_pct > 0 ? r->decisions_per_s * 100.0 / r->daemon_cpu_pct : 0.0},
          {"bench_cpu_pct", r->bench_cpu_pct},
          {"errors", r->errors},
          {"failed_connections", r->failed_connections},
          {"daemon_exit", stop_rc}};
    }
    if (part_soak) {
      auto d = start_daemon("soak");
      if (!d) return 1;
      const int rc = RunSoakPart(soak, window_blocks, bench_threads, d.get(), &out);
      if (rc == 2) return 1;
      if (rc != 0) failed = true;
    }
    if (part_o) {
      const int rc = RunObserverPart(obs_robots, observers, seconds, window_blocks, bench_threads,
                                     start_daemon, &out);
      if (rc == 2) return 1;
      if (rc != 0) failed = true;
    }
    if (part_s) {
      const int rc = RunScaleoutPart(targets, fleet_sizes.front(), seconds, window_blocks,
                                     bench_threads, reconnect_attempts, &out);
      if (rc == 2) return 1;
      if (rc != 0) failed = true;
    }
    out["daemon_threads"] = daemon_threads;
    out["bench_threads"] = bench_threads;
    if (failed) {
      write_report();
      std::fprintf(stderr,
                   "sed_bench: error: a fleet, saturation or soak run lost robots or decisions, or "
                   "the soak's RSS or fds grew\n");
      return 1;
    }
  }
  if (part_d) {
    std::printf(
        "\ntraining (d): LSTM epoch, %lld windows of [%lld, 96], batch %d, %d thread(s), %d "
        "epoch(s), load average %s\n",
        static_cast<long long>(train.windows), static_cast<long long>(train.blocks), train.batch,
        train.threads, train.epochs, LoadAverage().c_str());
    std::fflush(stdout);
    auto r = sed::bench::RunTrainingBench(train);
    if (!r.ok()) {
      std::fprintf(stderr, "sed_bench: error: training: %s\n", r.status().ToString().c_str());
      return 1;
    }
    std::printf("%12s %12s %8s\n%12.2f %12.2f %8.2f   (python / ours; >= 1: ours no slower)\n",
                "ours_s/epoch", "python_s", "ratio", r->ours_mean_s, r->python_mean_s, r->ratio);
    out["training"] = {{"windows", train.windows},
                       {"blocks", train.blocks},
                       {"batch", train.batch},
                       {"threads", train.threads},
                       {"ours_s", r->ours_s},
                       {"python_s", r->python_s},
                       {"ours_s_per_epoch", r->ours_mean_s},
                       {"python_s_per_epoch", r->python_mean_s},
                       {"ratio", r->ratio}};
  }
  out["load_average_end"] = LoadAverage();
  if (!write_report()) return 1;
  return 0;
}
