// sed_bench part (soak), issue 7 (tools/soak.sh): N robots at real rate for many minutes against
// one daemon (bench_fleet.h RunSoak). Fails when decisions were lost (received against expected,
// against the robots' Goodbyes in total and per robot, and against the daemon's /metrics counts of
// sessions and decisions), when the daemon's RSS grew after the warm-up beyond the tolerance, when
// its open fds with no session open grew, or when it did not exit 0 on SIGTERM.
#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include "bench_observers.h"
#include "bench_part.h"

namespace sed::bench {
namespace {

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

class SoakPart : public BenchPart {
 public:
  const char* name() const override { return "soak"; }
  bool streams_to_daemon() const override { return true; }
  StatusOr<PartResult> Run(const BenchContext& c) override;
};

StatusOr<PartResult> SoakPart::Run(const BenchContext& c) {
  const SoakFlags& f = c.soak;
  // --http for /metrics, the daemon's own counts.
  SED_ASSIGN_OR_RETURN(auto d, c.StartDaemon("soak", {"--http", "127.0.0.1:0"}));
  SoakOptions so;
  so.robots = f.sessions;
  so.seconds = f.minutes * 60;
  so.round_seconds = f.round_s;
  so.sample_seconds = f.sample_s;
  so.window_blocks = c.window_blocks;
  so.threads = c.bench_threads;
  so.port = d->port();
  so.daemon_pid = d->pid();
  std::printf(
      "\nsoak: %d sessions at real rate for %g min, a new session per robot every %g s; "
      "daemon pid %d, log %s; load average %s\n%8s %9s %6s %8s\n",
      f.sessions, f.minutes, f.round_s, static_cast<int>(d->pid()), d->log_path().c_str(),
      LoadAverage().c_str(), "t_s", "rss_mb", "fds", "cpu_s");
  std::fflush(stdout);
  so.on_sample = [](const SoakSample& s) {
    std::printf("%8.1f %9.1f %6d %8.1f\n", s.t_s, s.rss_kib / 1024.0, s.fds, s.cpu_s);
    std::fflush(stdout);
  };
  auto r = RunSoak(so);
  if (!r.ok()) {
    return Status(r.status().code(),
                  "soak: " + r.status().message() + " (daemon log " + d->log_path() + ")");
  }
  auto last = ReadProcStats(d->pid());
  // Every session is closed (RunSoak waits after each round): the counters are final.
  auto metrics = ScrapeMetrics(d->http_port());
  const int stop_rc = d->Stop();
  if (!metrics.ok()) return Status(metrics.status().code(), "soak: " + metrics.status().message());
  SED_ASSIGN_OR_RETURN(const double sessions_total, Metric(*metrics, "sedmon_sessions_total"));
  SED_ASSIGN_OR_RETURN(const double sessions_rejected,
                       Metric(*metrics, "sedmon_sessions_rejected_total"));
  SED_ASSIGN_OR_RETURN(const double decisions_total, Metric(*metrics, "sedmon_decisions_total"));
  const auto daemon_sessions = static_cast<int64_t>(sessions_total - sessions_rejected);
  const auto daemon_decisions = static_cast<int64_t>(decisions_total);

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

  PartResult out;
  std::vector<std::string>& why = out.failures;
  auto check = [&](bool holds, const std::string& what) {
    if (!holds) why.push_back(what);
  };
  check(r->failed_sessions == 0,
        std::to_string(r->failed_sessions) + " sessions failed (" + r->first_failure + ")");
  check(r->decisions == r->expected_decisions, "decisions received != expected");
  check(r->goodbye_decisions == r->decisions, "Goodbye.decisions_sent != received");
  check(daemon_sessions == r->sessions, "the daemon's sessions (/metrics) != sessions");
  check(daemon_decisions == r->decisions, "the daemon's decisions (/metrics) != received");
  // Per robot, the daemon's own count is what its Goodbyes said.
  int robots_differing = 0;
  for (const auto& [robot, n] : r->decisions_by_robot) {
    auto it = r->goodbye_decisions_by_robot.find(robot);
    if (it == r->goodbye_decisions_by_robot.end() || it->second != n) ++robots_differing;
  }
  check(robots_differing == 0, std::to_string(robots_differing) + " robots' counts differ");
  check(rss_growth <= f.rss_tolerance_mb, "RSS grew by more than the tolerance after warm-up");
  check(idle_max - idle_first <= f.fd_tolerance, "open fds with no session grew");
  check(fds_max <= idle_first + f.sessions + f.fd_tolerance, "open fds above sessions + idle");
  check(stop_rc == 0, "the daemon's exit code after SIGTERM was " + std::to_string(stop_rc));

  std::printf(
      "soak: %d rounds, %lld sessions, %.1f s; decisions received %lld, expected %lld, in "
      "goodbyes %lld, in the daemon's /metrics %lld (%lld sessions); %d robots' received and "
      "goodbye counts differ; errors %lld\n",
      r->rounds, static_cast<long long>(r->sessions), r->seconds,
      static_cast<long long>(r->decisions), static_cast<long long>(r->expected_decisions),
      static_cast<long long>(r->goodbye_decisions), static_cast<long long>(daemon_decisions),
      static_cast<long long>(daemon_sessions), robots_differing, static_cast<long long>(r->errors));
  std::printf(
      "soak: RSS %.1f MiB at %g s, max after %.1f (+%.1f, tolerance %.1f), %.1f at the end, "
      "slope %+.3f MiB/min; fds with no session %d -> max %d (tolerance +%d), max %d with "
      "sessions; daemon CPU %.1f%% of a core (%.1f s); last RSS %.1f MiB\n",
      rss_warm, f.warmup_s, rss_max_after, rss_growth, f.rss_tolerance_mb, rss_end, slope,
      idle_first, idle_max, f.fd_tolerance, fds_max, cpu_pct, cpu_s,
      last.ok() ? last->rss_kib / 1024.0 : 0.0);
  for (const std::string& w : why) std::printf("soak: FAILED: %s\n", w.c_str());
  const bool ok = why.empty();
  if (ok) std::printf("soak: ok\n");
  std::fflush(stdout);
  nlohmann::json samples = nlohmann::json::array(), idle = nlohmann::json::array();
  for (const auto& s : r->samples) samples.push_back({s.t_s, s.rss_kib, s.fds, s.cpu_s});
  for (const auto& s : r->idle_samples) idle.push_back({s.t_s, s.rss_kib, s.fds, s.cpu_s});
  // logged_*: the daemon's own counts, from its /metrics (the keys tools and docs/results read).
  out.figures["soak"] = {{"sessions", f.sessions},
                         {"minutes", f.minutes},
                         {"round_s", f.round_s},
                         {"rounds", r->rounds},
                         {"sessions_total", r->sessions},
                         {"seconds", r->seconds},
                         {"decisions", r->decisions},
                         {"expected_decisions", r->expected_decisions},
                         {"goodbye_decisions", r->goodbye_decisions},
                         {"logged_decisions", daemon_decisions},
                         {"logged_sessions", daemon_sessions},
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
  return out;
}

}  // namespace

std::unique_ptr<BenchPart> MakeSoakPart() { return std::make_unique<SoakPart>(); }

}  // namespace sed::bench
