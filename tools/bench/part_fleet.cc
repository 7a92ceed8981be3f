// sed_bench parts (b) fleet, (c) saturation and (s) scale-out: the fleets of bench_fleet.h against
// daemons of their own (b, c) or running ones (s, --connect), and their verdicts from what the
// robots received and the daemon said in their Goodbyes; and BenchContext::StartDaemon and
// LoadAverage, which every daemon-side part uses.
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "bench_part.h"

namespace sed::bench {

std::string LoadAverage() {
  std::ifstream f("/proc/loadavg");
  double a = 0, b = 0, c = 0;
  f >> a >> b >> c;
  char text[64];
  std::snprintf(text, sizeof text, "%.2f %.2f %.2f", a, b, c);
  return text;
}

Status PinCpus(pid_t pid, const std::string& cpus, cpu_set_t* previous) {
  cpu_set_t set;
  CPU_ZERO(&set);
  // "a" or "a-b", comma separated.
  std::stringstream list(cpus);
  std::string item;
  int count = 0;
  while (std::getline(list, item, ',')) {
    // "a" or "a-b": digits, an optional dash and digits, nothing else.
    const char* p = item.c_str();
    char* end = nullptr;
    const long lo = std::strtol(p, &end, 10);
    long hi = lo;
    bool good = end != p && lo >= 0;
    if (good && *end == '-') {
      p = end + 1;
      hi = std::strtol(p, &end, 10);
      good = end != p;
    }
    good = good && *end == '\0' && hi >= lo && hi < CPU_SETSIZE;
    if (!good) {
      return Status::InvalidArgument("CPU list '" + cpus + "': '" + item +
                                     "' is not a CPU number or a range like 0-1");
    }
    for (int c = lo; c <= hi; ++c) CPU_SET(c, &set);
    ++count;
  }
  if (count == 0) return Status::InvalidArgument("CPU list '" + cpus + "' is empty");
  if (previous != nullptr && sched_getaffinity(0, sizeof *previous, previous) != 0) {
    return Status::IoError(std::string("sched_getaffinity: ") + std::strerror(errno));
  }
  std::vector<pid_t> tasks;
  if (pid == 0) {
    tasks.push_back(0);
  } else {
    std::error_code ec;
    for (const auto& e :
         std::filesystem::directory_iterator("/proc/" + std::to_string(pid) + "/task", ec)) {
      tasks.push_back(static_cast<pid_t>(std::stol(e.path().filename().string())));
    }
    if (ec) return Status::IoError("/proc/" + std::to_string(pid) + "/task: " + ec.message());
  }
  for (pid_t t : tasks) {
    if (sched_setaffinity(t, sizeof set, &set) != 0) {
      return Status::IoError("sched_setaffinity(" + std::to_string(t) + ", " + cpus +
                             "): " + std::strerror(errno));
    }
  }
  return Status::Ok();
}

Status RestoreThreadCpus(const cpu_set_t& previous) {
  if (sched_setaffinity(0, sizeof previous, &previous) != 0) {
    return Status::IoError(std::string("sched_setaffinity: ") + std::strerror(errno));
  }
  return Status::Ok();
}

// A fresh daemon per measurement: the RSS with 0 sessions must not hold an earlier fleet's freed
// memory (glibc keeps it), and the fleets must not share a warm-up.
StatusOr<std::unique_ptr<DaemonProcess>> BenchContext::StartDaemon(
    const std::string& what, const std::vector<std::string>& more_args) const {
  const std::string log = std::filesystem::temp_directory_path().string() + "/sed_bench_" +
                          std::to_string(::getpid()) + "_" + what + ".log";
  std::vector<std::string> args = {
      "--threads", std::to_string(daemon_threads), "--max-sessions", "8192",
      // every simulated robot is 127.0.0.1: the per-peer default (64) would refuse most of them
      "--max-sessions-per-peer", "8192"};
  args.insert(args.end(), more_args.begin(), more_args.end());
  SED_ASSIGN_OR_RETURN(std::unique_ptr<DaemonProcess> d,
                       DaemonProcess::Start(daemon, model_path, args, log));
  if (!daemon_cpus.empty()) SED_RETURN_IF_ERROR(PinCpus(d->pid(), daemon_cpus));
  return d;
}

namespace {

// (b): per fleet size, a fresh daemon and that many robots at real rates. Fails when a robot
// failed, or the decisions received differ from those expected or from the Goodbyes' counts.
class FleetPart : public BenchPart {
 public:
  const char* name() const override { return "b"; }
  bool streams_to_daemon() const override { return true; }
  StatusOr<PartResult> Run(const BenchContext& c) override {
    PartResult out;
    std::printf(
        "\nfleet: %s --threads %d, model %s (%d blocks); %g s per fleet, %d samples per "
        "100 ms message (OpenFace 30 Hz, openSMILE 100 Hz, robot 10 Hz); bench %d I/O "
        "threads; load average %s\n",
        c.daemon.c_str(), c.daemon_threads, c.model_id.c_str(), c.window_blocks, c.seconds,
        SamplesPerMessage(), c.bench_threads, LoadAverage().c_str());
    std::printf("%7s %10s %9s %9s %9s %9s %9s %9s %11s %9s %9s %8s %8s %10s\n", "robots",
                "decisions", "p50_us", "p99_us", "p999_us", "max_us", "srv_p99", "late_p99",
                "decisions/s", "cpu_%", "bench_%", "rss_mb", "idle_mb", "KiB/sess");
    for (int n : c.fleet_sizes) {
      SED_ASSIGN_OR_RETURN(auto d, c.StartDaemon("fleet" + std::to_string(n)));
      FleetOptions fo;
      fo.robots = n;
      fo.seconds = c.seconds;
      fo.window_blocks = c.window_blocks;
      fo.threads = c.bench_threads;
      fo.port = d->port();
      fo.daemon_pid = d->pid();
      auto r = RunFleet(fo);
      if (!r.ok()) {
        return Status(r.status().code(), "fleet of " + std::to_string(n) + ": " +
                                             r.status().message() + " (daemon log " +
                                             d->log_path() + ")");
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
        char why[512];
        std::snprintf(why, sizeof why,
                      "%d robots failed (%s); %lld decisions received, %lld expected, %lld in "
                      "goodbyes",
                      r->failed_robots, r->first_failure.c_str(),
                      static_cast<long long>(r->decisions),
                      static_cast<long long>(r->expected_decisions),
                      static_cast<long long>(r->goodbye_decisions));
        std::printf("        ^ %s\n", why);
        out.failures.push_back("fleet of " + std::to_string(n) + ": " + why);
      }
      std::fflush(stdout);
      out.figures["fleet"][std::to_string(n)] = {{"robots", n},
                                                 {"seconds", c.seconds},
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
    return out;
  }
};

// (c): a few connections as fast as TCP takes them. Fails when a connection failed.
class SaturationPart : public BenchPart {
 public:
  const char* name() const override { return "c"; }
  bool streams_to_daemon() const override { return true; }
  StatusOr<PartResult> Run(const BenchContext& c) override {
    SED_ASSIGN_OR_RETURN(auto d, c.StartDaemon("saturation"));
    SaturationOptions so;
    so.connections = c.sat_connections;
    so.seconds = c.sat_seconds;
    so.threads = c.bench_threads;
    so.port = d->port();
    so.daemon_pid = d->pid();
    auto r = RunSaturation(so);
    if (!r.ok()) {
      return Status(r.status().code(),
                    "saturation: " + r.status().message() + " (daemon log " + d->log_path() + ")");
    }
    const int stop_rc = d->Stop();
    const double per_cpu_s =
        r->daemon_cpu_pct > 0 ? r->decisions_per_s * 100.0 / r->daemon_cpu_pct : 0.0;
    std::printf(
        "\nsaturation: %d connections as fast as possible, %.1f s measured, load average "
        "%s\n%11s %9s %13s %9s %8s\n%11.0f %9.1f %13.0f %9.1f %8lld\n",
        r->connections, r->measured_s, LoadAverage().c_str(), "decisions/s", "cpu_%", "per_cpu_s",
        "bench_%", "errors", r->decisions_per_s, r->daemon_cpu_pct, per_cpu_s, r->bench_cpu_pct,
        static_cast<long long>(r->errors));
    PartResult out;
    if (r->failed_connections > 0) {
      const std::string why =
          std::to_string(r->failed_connections) + " connections failed (" + r->first_failure + ")";
      std::printf("  ^ %s\n", why.c_str());
      out.failures.push_back("saturation: " + why);
    }
    out.figures["saturation"] = {{"connections", r->connections},
                                 {"measured_s", r->measured_s},
                                 {"decisions", r->decisions},
                                 {"decisions_per_s", r->decisions_per_s},
                                 {"cpu_pct", r->daemon_cpu_pct},
                                 {"decisions_per_cpu_s", per_cpu_s},
                                 {"bench_cpu_pct", r->bench_cpu_pct},
                                 {"errors", r->errors},
                                 {"failed_connections", r->failed_connections},
                                 {"daemon_exit", stop_rc}};
    return out;
  }
};

// (s): one fleet against daemons that are not ours (--connect), reconnecting as it must. Fails
// when a robot failed (lost its connection beyond --reconnect-attempts, or a protocol failure).
class ScaleoutPart : public BenchPart {
 public:
  const char* name() const override { return "s"; }
  bool streams_to_daemon() const override { return true; }
  StatusOr<PartResult> Run(const BenchContext& c) override {
    const int robots = c.fleet_sizes.front();
    FleetOptions fo;
    fo.robots = robots;
    fo.seconds = c.seconds;
    fo.window_blocks = c.window_blocks;
    fo.threads = c.bench_threads;
    fo.targets = c.targets;
    fo.reconnect.max_attempts = c.reconnect_attempts;
    fo.reconnect.initial_backoff_ms = 50;
    fo.reconnect.max_backoff_ms = 1000;
    std::printf(
        "\nscale-out fleet: %d robots for %g s over %zu target(s), reconnect attempts %d "
        "(backoff 50 ms doubling to 1 s, jitter 50 %%); load average %s\n",
        robots, c.seconds, c.targets.size(), c.reconnect_attempts, LoadAverage().c_str());
    std::fflush(stdout);
    auto r = RunFleet(fo);
    if (!r.ok()) return Status(r.status().code(), "scale-out fleet: " + r.status().message());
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
        "robots that kept their connection %d: decisions missing %lld (of %lld each); errors "
        "%lld; robots failed %d%s%s\n",
        static_cast<long long>(r->decisions), r->reconnected_robots, r->reconnects, r->gap_p50_ms,
        r->gap_p99_ms, r->gap_max_ms, static_cast<long long>(r->gap_count),
        static_cast<long long>(r->dropped_messages), r->survivor_robots,
        static_cast<long long>(r->survivor_decisions_missing),
        static_cast<long long>(r->expected_per_robot), static_cast<long long>(r->errors),
        r->failed_robots, r->first_failure.empty() ? "" : ": ", r->first_failure.c_str());
    std::fflush(stdout);
    PartResult out;
    if (r->failed_robots > 0) {
      out.failures.push_back("scale-out: " + std::to_string(r->failed_robots) + " robots failed (" +
                             r->first_failure + ")");
    }
    out.figures["scaleout"] = {{"robots", robots},
                               {"seconds", c.seconds},
                               {"reconnect_attempts", c.reconnect_attempts},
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
    return out;
  }
};

}  // namespace

std::unique_ptr<BenchPart> MakeFleetPart() { return std::make_unique<FleetPart>(); }
std::unique_ptr<BenchPart> MakeSaturationPart() { return std::make_unique<SaturationPart>(); }
std::unique_ptr<BenchPart> MakeScaleoutPart() { return std::make_unique<ScaleoutPart>(); }

}  // namespace sed::bench
