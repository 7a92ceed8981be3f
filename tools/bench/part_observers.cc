// sed_bench part (o): what observers and the HTTP side cost the robots (bench_observers.h). The
// same fleet against a fresh daemon each time: `obs_pairs` pairs of a plain daemon and one with
// `observers` reading observers (and --http, read once after the fleet for the daemon's counts),
// in alternating order (plain first, then observers first, ...) so that a drift of the machine
// favours neither; then once more with /healthz polled every 100 ms and `obs_stalled` stalled
// observers (never read) as well. The cost is each pair's daemon CPU with observers over its CPU
// without, reported as the median and range over the pairs: one pair is within the run-to-run
// noise of this machine (docs/performance.md). Fails when a fleet lost robots or decisions, a
// reading observer was dropped or /healthz failed, or the stalled observer was not dropped: closed
// on its socket and counted by the daemon (/metrics: sedmon_observers_dropped_total for falling
// behind, sedmon_slow_readers_total for a connection that did not read).
#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include "bench_observers.h"
#include "bench_part.h"

namespace sed::bench {
namespace {

// Issue 23: 10 observers cost at most this many times the daemon's CPU without them.
constexpr double kObserverCostGoal = 1.2;

class ObserversPart : public BenchPart {
 public:
  const char* name() const override { return "o"; }
  bool streams_to_daemon() const override { return true; }
  StatusOr<PartResult> Run(const BenchContext& ctx) override;
};

StatusOr<PartResult> ObserversPart::Run(const BenchContext& ctx) {
  const int robots = ctx.obs_robots, observers = ctx.observers, pairs = ctx.obs_pairs;
  const double seconds = ctx.seconds;
  // The observed fleets' daemons serve --http for the /metrics read after the fleet; /healthz is
  // polled only in the stalled run, so that a pair's difference is the observers'.
  struct Config {
    const char* name;
    bool http, poll_healthz;
    int observers, stalled;
  };
  const Config plain{"plain", false, false, 0, 0}, observed{"observers", true, false, observers, 0},
      stalled{"http_observers_stalled", true, true, observers, ctx.obs_stalled};
  struct Run {
    const Config* config;
    int pair;  // 1..pairs; 0: the stalled run
  };
  std::vector<Run> runs;
  for (int i = 1; i <= pairs; ++i) {
    const bool plain_first = i % 2 == 1;
    runs.push_back({plain_first ? &plain : &observed, i});
    runs.push_back({plain_first ? &observed : &plain, i});
  }
  if (ctx.obs_stalled > 0) runs.push_back({&stalled, 0});
  // The daemons' batching window: their default unless --observer-batch-ms was given.
  std::vector<std::string> batch_args;
  if (ctx.observer_batch_ms >= 0) {
    batch_args = {"--observer-batch-ms", std::to_string(ctx.observer_batch_ms)};
  }
  std::printf(
      "\nobservers (o): %d robots for %g s per run, a fresh daemon each; %d pairs (plain, %d "
      "reading observers), then the observers, /healthz every 100 ms and %d stalled observer(s); "
      "observer batching window %s; load average %s\n",
      robots, seconds, pairs, observers, ctx.obs_stalled,
      ctx.observer_batch_ms >= 0 ? (std::to_string(ctx.observer_batch_ms) + " ms").c_str()
                                 : "the daemon's default",
      LoadAverage().c_str());
  std::printf("%-24s %4s %10s %9s %9s %9s %9s %7s %11s %9s %8s %8s %8s %8s\n", "run", "pair",
              "decisions", "p50_us", "p99_us", "p999_us", "srv_p99", "cpu_%", "obs_events",
              "ev/write", "stalled", "hz_p50ms", "hz_p99ms", "hz_max");
  PartResult out;
  nlohmann::json run_figures = nlohmann::json::array();
  std::vector<double> plain_cpu(pairs, 0), observed_cpu(pairs, 0);  // by pair - 1
  for (const Run& run : runs) {
    const Config& c = *run.config;
    std::vector<std::string> more = batch_args;
    if (c.http) more.insert(more.end(), {"--http", "127.0.0.1:0", "--max-observers", "64"});
    SED_ASSIGN_OR_RETURN(auto d, ctx.StartDaemon(std::string("observers_") + c.name, more));
    std::unique_ptr<ObserverLoad> load;
    if (c.observers + c.stalled > 0) {
      ObserverLoadOptions lo;
      lo.port = d->port();
      lo.http_port = c.poll_healthz ? d->http_port() : 0;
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
    // The daemon's own counts (with --http only): observers it dropped for falling behind,
    // connections it closed for not reading (a stalled observer may go either way, or both), and
    // its observer writes and the events they carried (the batching).
    int64_t daemon_dropped = 0, daemon_slow_readers = 0, writes = 0, events_written = 0;
    if (c.http) {
      auto metrics = ScrapeMetrics(d->http_port());
      if (!metrics.ok()) {
        return Status(metrics.status().code(), "observers: " + metrics.status().message());
      }
      SED_ASSIGN_OR_RETURN(const double dropped,
                           Metric(*metrics, "sedmon_observers_dropped_total"));
      SED_ASSIGN_OR_RETURN(const double slow, Metric(*metrics, "sedmon_slow_readers_total"));
      SED_ASSIGN_OR_RETURN(const double w, Metric(*metrics, "sedmon_observer_writes_total"));
      SED_ASSIGN_OR_RETURN(const double ev, Metric(*metrics, "sedmon_observer_events_total"));
      daemon_dropped = static_cast<int64_t>(dropped);
      daemon_slow_readers = static_cast<int64_t>(slow);
      writes = static_cast<int64_t>(w);
      events_written = static_cast<int64_t>(ev);
    }
    const int stop_rc = d->Stop();
    // Readers and robots are checked apart: a drop the daemon counted is the stalled one's.
    const bool drop_counted = daemon_dropped + daemon_slow_readers >= c.stalled;
    const bool complete = r->failed_robots == 0 && r->decisions == r->expected_decisions &&
                          r->goodbye_decisions == r->decisions;
    const bool stalled_ok = c.stalled == 0 || (lr.stalled_dropped == c.stalled && drop_counted);
    const bool readers_ok = lr.readers_dropped == 0 && lr.healthz_failed == 0;
    const double events_per_write =
        writes > 0 ? static_cast<double>(events_written) / static_cast<double>(writes) : 0;
    std::printf(
        "%-24s %4s %10lld %9.0f %9.0f %9.0f %9.0f %7.1f %11lld %9.1f %8s %8.2f %8.2f %8.2f\n",
        c.name, run.pair > 0 ? std::to_string(run.pair).c_str() : "-",
        static_cast<long long>(r->decisions), r->p50_us, r->p99_us, r->p999_us, r->server_p99_us,
        r->daemon_cpu_pct, static_cast<long long>(lr.events), events_per_write,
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
    if (run.pair > 0)
      (c.observers > 0 ? observed_cpu : plain_cpu)[run.pair - 1] = r->daemon_cpu_pct;
    // stalled_drop_logged: the daemon counted the drop (/metrics), under the key tools read.
    run_figures.push_back({{"name", c.name},
                           {"pair", run.pair},
                           {"robots", robots},
                           {"seconds", seconds},
                           {"http", c.http},
                           {"healthz_polled", c.poll_healthz},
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
                           {"observer_writes_total", writes},
                           {"observer_events_total", events_written},
                           {"events_per_write", events_per_write},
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
                           {"daemon_exit", stop_rc}});
  }
  // The cost: each pair's CPU with observers over its CPU without.
  std::vector<double> ratios;
  for (int i = 0; i < pairs; ++i) {
    if (plain_cpu[i] > 0 && observed_cpu[i] > 0) ratios.push_back(observed_cpu[i] / plain_cpu[i]);
  }
  // A pair with a fleet that measured no CPU at all (a tiny fleet: the CPU time is counted in
  // 10 ms ticks) has no ratio: 0 would read as free, or divide by zero.
  nlohmann::json cost = {{"pairs", pairs},
                         {"pairs_measured", ratios.size()},
                         {"ratios", ratios},
                         {"goal_max", kObserverCostGoal}};
  if (!ratios.empty()) {
    const double median = Median(ratios);
    const double lo = *std::min_element(ratios.begin(), ratios.end());
    const double hi = *std::max_element(ratios.begin(), ratios.end());
    cost["median"] = median;
    cost["min"] = lo;
    cost["max"] = hi;
    cost["plain_cpu_pct_median"] = Median(plain_cpu);
    cost["observers_cpu_pct_median"] = Median(observed_cpu);
    // A goal, not a check: the figure is the machine's as much as the daemon's.
    std::printf(
        "daemon CPU with %d observers / without, %zu of %d pairs measured: median %.3f [%.3f, "
        "%.3f] (goal <= %.1f: %s)\n",
        observers, ratios.size(), pairs, median, lo, hi, kObserverCostGoal,
        hi <= kObserverCostGoal       ? "met in every pair measured"
        : median <= kObserverCostGoal ? "met at the median, not in every pair measured"
                                      : "not met");
  } else {
    std::printf(
        "daemon CPU with %d observers / without: no ratio, no pair of the %d had both "
        "fleets measure CPU (a fleet this small is under the 10 ms tick)\n",
        observers, pairs);
  }
  out.figures["observers"] = {{"runs", std::move(run_figures)},
                              {"cost", std::move(cost)},
                              {"observer_batch_ms", ctx.observer_batch_ms}};
  return out;
}

}  // namespace

std::unique_ptr<BenchPart> MakeObserversPart() { return std::make_unique<ObserversPart>(); }

}  // namespace sed::bench
