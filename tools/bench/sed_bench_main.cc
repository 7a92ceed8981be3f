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
//   (p) opt-in: (c)'s byte stream through one Session on the bench's thread, no socket: thread
//       CPU time per decision of the pipeline alone (tools/bench/part_pipeline.cc).
//   (d) training: LSTM epoch time, ours against Python PyTorch (tools/bench/bench_train.h); opt-in.
//   (soak) issue 7, opt-in: N robots at real rate for many minutes (tools/soak.sh); decisions
//       counted by the robots, by their Goodbyes and by the daemon's /metrics must agree, and the
//       daemon's RSS and open fds must stay flat after a warm-up.
//   (o) opt-in: what observers and the HTTP side cost the robots (tools/bench/bench_observers.h):
//       --obs-pairs pairs of fleets of --obs-robots, against a plain daemon and one with --http
//       and --observers reading observers, in alternating order: the cost is the pairs' CPU
//       ratio, median and range; then one fleet with /healthz polled (its latency) and
//       --obs-stalled stalled observers too (they must be dropped, and counted in the daemon's
//       /metrics).
//   (s) opt-in: one fleet against daemons that are not the bench's (--connect, e.g. HAProxy in
//       front of several, tools/scaleout.sh), robots spread over the targets, reconnecting with
//       --reconnect-attempts: latency per target, reconnects, the gap until the first decision
//       again, and the decisions missing on robots that never lost their connection.
// Each part is a BenchPart (tools/bench/bench_part.h); this file parses the flags, runs the
// selected parts in order, writes their figures (--json) and exits 1 when a part failed a check.
//   sed_bench [--model FILE.pt | --kind lstm --tau 5] [--parts a,b,c,d,o,soak] [--repeats 15]
//             [--calls 300] [--robots 1,100,1000] [--seconds 20] [--daemon PATH] [--quick]
//             [--soak-minutes 10] [--soak-sessions 1000] [--json FILE]
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "bench_part.h"
#include "sedmon/cli_main.h"
#include "sedmon/client.h"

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

// The daemon beside sed_bench: /usr/bin installed, build/bin in the build tree.
std::string DefaultDaemonPath() {
  std::error_code ec;
  const std::filesystem::path self = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec) return "build/bin/sed_daemon";
  return (self.parent_path() / "sed_daemon").string();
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

// The command line: the context the parts read, and what main itself needs.
struct Flags {
  sed::bench::BenchContext c;
  std::string model_path, kind = "lstm", json, parts = "a,b,c", robots_text = "1,100,1000";
  double tau = 5.0;
  std::string connect, write_model;
  bool quick = false;
};

void AddFlags(CLI::App* app, Flags* f) {
  f->c.daemon = DefaultDaemonPath();
  f->c.train.python_script = std::string(SED_SOURCE_ROOT) + "/tools/bench_train.py";
  sed::cli::AddVersionFlag(*app, "sed_bench");
  app->add_option("--model", f->model_path, "Exported model (default: a fresh random one)");
  app->add_option("--kind", f->kind, "Kind of the random model: lr, dnn, gru, lstm")
      ->capture_default_str();
  app->add_option("--tau", f->tau, "Observation window of the random model, seconds")
      ->capture_default_str();
  app->add_option("--parts", f->parts,
                  "Which parts, a comma list: a (model), b (fleet), c (saturation), p (c's session "
                  "pipeline in process), o (observers "
                  "and HTTP), d (training vs "
                  "Python; minutes), soak (tools/soak.sh), s (--connect: running daemons)")
      ->capture_default_str();
  app->add_option("--repeats", f->c.repeats, "(a) repeats (the median is reported)")
      ->capture_default_str();
  app->add_option("--calls", f->c.calls, "(a) decisions per repeat")->capture_default_str();
  app->add_option("--robots", f->robots_text, "(b) fleet sizes, comma separated (up to 5000)")
      ->capture_default_str();
  app->add_option("--seconds", f->c.seconds, "(b) seconds each fleet streams")
      ->capture_default_str();
  app->add_option("--sat-connections", f->c.sat_connections, "(c) connections")
      ->check(CLI::Range(1, 64))
      ->capture_default_str();
  app->add_option("--sat-seconds", f->c.sat_seconds, "(c) measured seconds")->capture_default_str();
  app->add_option("--daemon", f->c.daemon, "sed_daemon binary")->capture_default_str();
  app->add_option("--daemon-threads", f->c.daemon_threads, "sed_daemon --threads")
      ->check(CLI::Range(1, 64))
      ->capture_default_str();
  app->add_option("--bench-threads", f->c.bench_threads, "(b, c) the bench's I/O threads")
      ->check(CLI::Range(1, 64))
      ->capture_default_str();
  app->add_option(
      "--daemon-cpus", f->c.daemon_cpus,
      "Pin the daemons (and part p) to these CPUs, e.g. 1 or 0-1 (default: not pinned)");
  app->add_option("--bench-cpus", f->c.bench_cpus,
                  "Pin the bench's own threads to these CPUs (default: not pinned)");
  app->add_option("--train-windows", f->c.train.windows, "(d) training windows")
      ->capture_default_str();
  app->add_option("--train-batch", f->c.train.batch, "(d) mini-batch size")->capture_default_str();
  app->add_option("--train-threads", f->c.train.threads, "(d) threads, for both")
      ->capture_default_str();
  app->add_option("--train-epochs", f->c.train.epochs, "(d) epochs timed")->capture_default_str();
  app->add_option("--soak-minutes", f->c.soak.minutes, "(soak) minutes of streaming")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app->add_option("--soak-sessions", f->c.soak.sessions, "(soak) concurrent sessions (robots)")
      ->check(CLI::Range(1, 5000))
      ->capture_default_str();
  app->add_option("--soak-round-s", f->c.soak.round_s,
                  "(soak) seconds per session; then every robot reconnects")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app->add_option("--soak-sample-s", f->c.soak.sample_s, "(soak) seconds between RSS/fd samples")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app->add_option("--soak-warmup-s", f->c.soak.warmup_s, "(soak) warm-up before flatness is judged")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app->add_option("--soak-rss-tolerance-mb", f->c.soak.rss_tolerance_mb,
                  "(soak) allowed RSS growth after the warm-up, MiB")
      ->capture_default_str();
  app->add_option("--soak-fd-tolerance", f->c.soak.fd_tolerance,
                  "(soak) allowed growth of open fds with no session open")
      ->capture_default_str();
  app->add_option("--obs-robots", f->c.obs_robots, "(o) robots of the fleet beside the observers")
      ->check(CLI::Range(1, 5000))
      ->capture_default_str();
  app->add_option("--observers", f->c.observers,
                  "(o) reading observers (beside the --obs-stalled stalled ones)")
      ->check(CLI::Range(1, 64))
      ->capture_default_str();
  app->add_option("--obs-pairs", f->c.obs_pairs,
                  "(o) pairs of fleets, without and with observers, in alternating order")
      ->check(CLI::Range(1, 50))
      ->capture_default_str();
  app->add_option("--obs-stalled", f->c.obs_stalled,
                  "(o) stalled observers beside the readers in its last fleet, which must be "
                  "dropped; 0: no such fleet")
      ->check(CLI::Range(0, 8))
      ->capture_default_str();
  app->add_option("--observer-batch-ms", f->c.observer_batch_ms,
                  "(o) the daemons' --observer-batch-ms (default: theirs)")
      ->check(CLI::Range(0, 1000));
  app->add_option("--connect", f->connect,
                  "(s) the daemons to drive, [name=]host:port,... (robot i takes target i mod N), "
                  "e.g. a balancer and one daemon directly; --model must be theirs");
  app->add_option("--reconnect-attempts", f->c.reconnect_attempts,
                  "(s) attempts per lost connection (0: a lost connection fails the robot)")
      ->check(CLI::Range(0, 1000))
      ->capture_default_str();
  app->add_option("--write-model", f->write_model,
                  "Write the random model (--kind, --tau) to this file and exit (for daemons "
                  "that part s drives)");
  app->add_flag("--quick", f->quick,
                "(a) 5 repeats of 100 decisions; (b) 10 and 100 robots for 8 s; (c) 2 s; (d) 5000 "
                "windows, 1 epoch");
  app->add_option("--json", f->json, "Write the figures as JSON to this file, or - for stdout");
}

// --quick: the smaller runs, for the flags not given.
void ApplyQuick(const CLI::App& app, Flags* f) {
  sed::bench::BenchContext& c = f->c;
  c.repeats = 5;
  c.calls = 100;
  if (app.count("--robots") == 0) f->robots_text = "10,100";
  if (app.count("--seconds") == 0) c.seconds = 8;
  if (app.count("--sat-seconds") == 0) c.sat_seconds = 2;
  if (app.count("--train-windows") == 0) c.train.windows = 5000;
  if (app.count("--train-epochs") == 0) c.train.epochs = 1;
  if (app.count("--obs-robots") == 0) c.obs_robots = 100;
}

// --parts -> those parts, in sed_bench's order; false (with the message) on an unknown name.
bool SelectParts(const std::string& parts,
                 std::vector<std::unique_ptr<sed::bench::BenchPart>>* selected) {
  std::set<std::string> names;
  std::stringstream ss(parts);
  for (std::string p; std::getline(ss, p, ',');) names.insert(p);
  for (auto& part : sed::bench::AllParts()) {
    if (names.erase(part->name()) > 0) selected->push_back(std::move(part));
  }
  if (!names.empty()) {
    std::fprintf(stderr,
                 "sed_bench: error: --parts '%s': expected a list of a, b, c, d, o, soak, s\n",
                 parts.c_str());
    return false;
  }
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "sed_bench: the daemon's cost: the model alone (a), a fleet of robots (b), "
      "saturation (c); training epoch time against Python PyTorch (d)"};
  Flags flags;
  AddFlags(&app, &flags);
  SED_PARSE_FLAGS(app, argc, argv);
  // The report's path before any work (sedmon/cli_main.h CheckOutputs).
  if (sed::Status s = sed::cli::CheckOutputs({{"--json", flags.json}}); !s.ok()) {
    std::fprintf(stderr, "sed_bench: error: %s\n", s.ToString().c_str());
    return sed::cli::kExitRuntimeError;
  }
  sed::bench::BenchContext& c = flags.c;
  const std::string& json = flags.json;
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
  if (!c.bench_cpus.empty()) {  // first: every thread the bench starts inherits it
    if (sed::Status s = sed::bench::PinCpus(0, c.bench_cpus); !s.ok()) {
      std::fprintf(stderr, "sed_bench: error: --bench-cpus: %s\n", s.ToString().c_str());
      return 2;
    }
  }
  if (flags.quick) ApplyQuick(app, &flags);
  std::vector<std::unique_ptr<sed::bench::BenchPart>> selected;
  if (!SelectParts(flags.parts, &selected)) return 2;
  c.fleet_sizes = ParseIntList(flags.robots_text);
  if (c.fleet_sizes.empty() ||
      *std::max_element(c.fleet_sizes.begin(), c.fleet_sizes.end()) > 5000) {
    std::fprintf(stderr,
                 "sed_bench: error: --robots '%s': expected sizes 1..5000, e.g. 1,100,1000\n",
                 flags.robots_text.c_str());
    return 2;
  }
  if (!flags.write_model.empty()) {
    if (sed::Status s = sed::bench::MakeRandomModel(flags.kind, flags.tau, flags.write_model);
        !s.ok()) {
      std::fprintf(stderr, "sed_bench: error: --write-model: %s\n", s.ToString().c_str());
      return 1;
    }
    return 0;
  }
  const bool part_s = std::any_of(selected.begin(), selected.end(),
                                  [](const auto& p) { return std::string(p->name()) == "s"; });
  if (part_s != !flags.connect.empty()) {
    std::fprintf(stderr, "sed_bench: error: --parts s and --connect go together\n");
    return 2;
  }
  if (part_s && !ParseTargets(flags.connect, &c.targets)) return 2;

  std::string model_path = flags.model_path, tmp;
  if (model_path.empty()) {
    tmp = (std::filesystem::temp_directory_path() /
           ("sed_bench_" + std::to_string(::getpid()) + ".pt"))
              .string();
    sed::Status s = sed::bench::MakeRandomModel(flags.kind, flags.tau, tmp);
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
  c.model_path = model_path;
  c.random_model = !tmp.empty();
  const bool streams = std::any_of(selected.begin(), selected.end(),
                                   [](const auto& p) { return p->streams_to_daemon(); });
  if (streams) {
    if (sed::Status s = sed::bench::DescribeModel(model_path, &c.model_id, &c.window_blocks);
        !s.ok()) {
      std::fprintf(stderr, "sed_bench: error: %s\n", s.ToString().c_str());
      return 1;
    }
    out["daemon_threads"] = c.daemon_threads;
    out["bench_threads"] = c.bench_threads;
  }

  out["daemon_cpus"] = c.daemon_cpus;
  out["bench_cpus"] = c.bench_cpus;
  out["load_average_start"] = sed::bench::LoadAverage();
  std::vector<std::string> failures;
  for (const auto& part : selected) {
    sed::StatusOr<sed::bench::PartResult> r = part->Run(c);
    if (!r.ok()) {
      std::fprintf(stderr, "sed_bench: error: %s\n", r.status().ToString().c_str());
      return 1;
    }
    out.update(r->figures);
    for (const std::string& f : r->failures) failures.push_back(part->name() + (": " + f));
  }
  out["load_average_end"] = sed::bench::LoadAverage();
  if (!write_report()) return 1;
  for (const std::string& f : failures) std::fprintf(stderr, "sed_bench: error: %s\n", f.c_str());
  return failures.empty() ? 0 : 1;
}
