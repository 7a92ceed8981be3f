// sed_bench part (o): what observers and the HTTP side cost the robots (bench_observers.h): the
// same fleet four times, each against a fresh daemon: plain; with --http, `observers` reading
// observers and /healthz polled every 100 ms; the same plus one stalled observer (never reads);
// plain again (the run-to-run noise). Fails when a fleet lost robots or decisions, a reading
// observer was dropped or /healthz failed, or the stalled observer was not dropped: closed on its
// socket and counted by the daemon (/metrics: sedmon_observers_dropped_total for falling behind,
// sedmon_slow_readers_total for a connection that did not read).
#include <cstdio>
#include <string>
#include <vector>

#include "bench_observers.h"
#include "bench_part.h"

namespace sed::bench {
namespace {

class ObserversPart : public BenchPart {
 public:
  const char* name() const override { return "o"; }
  bool streams_to_daemon() const override { return true; }
  StatusOr<PartResult> Run(const BenchContext& ctx) override;
};

StatusOr<PartResult> ObserversPart::Run(const BenchContext& ctx) {
  const int robots = ctx.obs_robots, observers = ctx.observers;
  const double seconds = ctx.seconds;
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
  PartResult out;
  for (const Config& c : configs) {
    std::vector<std::string> more;
    if (c.http) more = {"--http", "127.0.0.1:0", "--max-observers", "64"};
    SED_ASSIGN_OR_RETURN(auto d, ctx.StartDaemon(std::string("observers_") + c.name, more));
    std::unique_ptr<ObserverLoad> load;
    if (c.observers + c.stalled > 0) {
      ObserverLoadOptions lo;
      lo.port = d->port();
      lo.http_port = d->http_port();
      lo.observers = c.observers;
      lo.stalled = c.stalled;
      auto l = ObserverLoad::Start(lo);
      if (!l.ok()) return Status(l.status().code(), "observers: " + l.status().message());
      load = std::move(*l);
    }
    FleetOptions fo;
    fo.robots = robots;
    fo.seconds = seconds;
    fo.window_blocks = ctx.window_blocks;
    fo.threads = ctx.bench_threads;
    fo.port = d->port();
    fo.daemon_pid = d->pid();
    auto r = RunFleet(fo);
    if (!r.ok()) {
      return Status(r.status().code(), "observers fleet: " + r.status().message() +
                                           " (daemon log " + d->log_path() + ")");
    }
    ObserverLoadResult lr;
    if (load) lr = load->Stop();
    // The daemon's own counts (with --http only): observers it dropped for falling behind, and
    // connections it closed for not reading (a stalled observer may go either way, or both).
    int64_t daemon_dropped = 0, daemon_slow_readers = 0;
    if (c.http) {
      auto metrics = ScrapeMetrics(d->http_port());
      if (!metrics.ok()) {
        return Status(metrics.status().code(), "observers: " + metrics.status().message());
      }
      SED_ASSIGN_OR_RETURN(const double dropped,
                           Metric(*metrics, "sedmon_observers_dropped_total"));
      SED_ASSIGN_OR_RETURN(const double slow, Metric(*metrics, "sedmon_slow_readers_total"));
      daemon_dropped = static_cast<int64_t>(dropped);
      daemon_slow_readers = static_cast<int64_t>(slow);
    }
    const int stop_rc = d->Stop();
    // Readers and robots are checked apart: a drop the daemon counted is the stalled one's.
    const bool drop_counted = daemon_dropped + daemon_slow_readers >= c.stalled;
    const bool complete = r->failed_robots == 0 && r->decisions == r->expected_decisions &&
                          r->goodbye_decisions == r->decisions;
    const bool stalled_ok = c.stalled == 0 || (lr.stalled_dropped == c.stalled && drop_counted);
    const bool readers_ok = lr.readers_dropped == 0 && lr.healthz_failed == 0;
    std::printf("%-24s %10lld %9.0f %9.0f %9.0f %9.0f %7.1f %11lld %8s %8.2f %8.2f %8.2f\n", c.name,
                static_cast<long long>(r->decisions), r->p50_us, r->p99_us, r->p999_us,
                r->server_p99_us, r->daemon_cpu_pct, static_cast<long long>(lr.events),
                c.stalled == 0 ? "-" : (stalled_ok ? "dropped" : "KEPT"), lr.healthz_p50_ms,
                lr.healthz_p99_ms, lr.healthz_max_ms);
    if (!complete || !stalled_ok || !readers_ok) {
      char why[512];
      std::snprintf(
          why, sizeof why,
          "%d robots failed (%s); %lld decisions, %lld expected; %d readers dropped, "
          "%lld healthz failed; stalled dropped %d, the daemon's observers dropped %lld, "
          "slow readers %lld",
          r->failed_robots, r->first_failure.c_str(), static_cast<long long>(r->decisions),
          static_cast<long long>(r->expected_decisions), lr.readers_dropped,
          static_cast<long long>(lr.healthz_failed), lr.stalled_dropped,
          static_cast<long long>(daemon_dropped), static_cast<long long>(daemon_slow_readers));
      std::printf("  ^ %s\n", why);
      out.failures.push_back(std::string("observers ") + c.name + ": " + why);
    }
    std::fflush(stdout);
    // stalled_drop_logged: the daemon counted the drop (/metrics), under the key tools read.
    out.figures["observers"][c.name] = {{"robots", robots},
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
                                        {"stalled_drop_logged", c.stalled > 0 && drop_counted},
                                        {"observers_dropped_total", daemon_dropped},
                                        {"slow_readers_total", daemon_slow_readers},
                                        {"healthz", lr.healthz},
                                        {"healthz_failed", lr.healthz_failed},
                                        {"healthz_p50_ms", lr.healthz_p50_ms},
                                        {"healthz_p99_ms", lr.healthz_p99_ms},
                                        {"healthz_max_ms", lr.healthz_max_ms},
                                        {"daemon_exit", stop_rc}};
  }
  return out;
}

}  // namespace

std::unique_ptr<BenchPart> MakeObserversPart() { return std::make_unique<ObserversPart>(); }

}  // namespace sed::bench
