#pragma once
// sed_bench's parts behind one interface: each part (a model, b fleet, c saturation, p pipeline,
// d training, soak, o observers, s scale-out) prints its table on stdout as it goes and returns its
// figures (the JSON of sed_bench --json, under the part's own top-level key) and its failures (a
// check that did not hold: robots or decisions lost, RSS or fds grown, a stalled observer kept).
// Verdicts come from what the robots received and their Goodbyes, the daemon's /metrics and /proc,
// never from its log text. An error is a part that could not run (a daemon that did not start, a
// model that did not load). sed_bench_main.cc parses the flags into a BenchContext and loops over
// the selected parts. The parts that use LibTorch (a and the random model: part_model.cc; d:
// bench_part.cc) are in sed_bench_parts; the daemon-side ones (b, c, s, soak, o) in
// sed_bench_fleet, which, like the main, compiles and links without LibTorch. Thread-safety: a part
// runs on the calling thread, one at a time.

#include <sched.h>

#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "bench_fleet.h"
#include "bench_train.h"
#include "sedmon/daemon_process.h"
#include "sedmon/status.h"

namespace sed::bench {

struct SoakFlags {
  double minutes = 10, round_s = 120, sample_s = 10, warmup_s = 60;
  int sessions = 1000;
  double rss_tolerance_mb = 20;
  int fd_tolerance = 2;
};

// What every part may read: the flags of sed_bench, and the model they share.
struct BenchContext {
  std::string model_path;     // the served model (a file given, or the random one)
  bool random_model = false;  // model_path is the random model of MakeRandomModel
  std::string model_id;       // of model_path, and its window: DescribeModel
  int window_blocks = 0;
  std::string daemon;  // the sed_daemon binary
  int daemon_threads = 1, bench_threads = 2;
  // CPU lists ("1", "0-1,3") the daemons and the bench are pinned to; empty: not pinned. On a VM
  // whose vCPUs run at different speeds (this project's: one ~1.5x slower than the other when a
  // neighbour is busy) a figure otherwise follows where the scheduler put the process. Part p
  // runs on daemon_cpus: it is the daemon's pipeline.
  std::string daemon_cpus, bench_cpus;
  int repeats = 15, calls = 300;     // (a)
  std::vector<int> fleet_sizes;      // (b); (s) takes the first
  double seconds = 20;               // (b, o, s) each fleet's robot time
  int sat_connections = 4;           // (c)
  double sat_seconds = 5;            // (c)
  TrainingBenchOptions train;        // (d)
  SoakFlags soak;                    // (soak)
  int obs_robots = 1000;             // (o)
  int observers = 10;                // (o)
  int obs_pairs = 3;                 // (o) pairs of fleets, plain and observed
  int obs_stalled = 1;               // (o) stalled observers of its last fleet; 0: no such fleet
  int observer_batch_ms = -1;        // (o) the daemons' --observer-batch-ms; < 0: their default
  std::vector<FleetTarget> targets;  // (s) --connect
  int reconnect_attempts = 0;        // (s)

  // A fresh sed_daemon on 127.0.0.1 with this context's threads and session limits, logging to a
  // temporary file named after `what`; more_args are appended (e.g. --http). In part_fleet.cc.
  StatusOr<std::unique_ptr<DaemonProcess>> StartDaemon(
      const std::string& what, const std::vector<std::string>& more_args = {}) const;
};

struct PartResult {
  nlohmann::json figures = nlohmann::json::object();  // merged into the report's top level
  std::vector<std::string> failures;                  // empty: every check held
};

class BenchPart {
 public:
  virtual ~BenchPart() = default;
  // The --parts name ("a", "soak").
  virtual const char* name() const = 0;
  // Whether it streams to a daemon: BenchContext::model_id and window_blocks are then filled, and
  // the report records the thread counts.
  virtual bool streams_to_daemon() const = 0;
  virtual StatusOr<PartResult> Run(const BenchContext& context) = 0;
};

// Every part, in the order sed_bench runs them: a, b, c, p, soak, o, s, d.
std::vector<std::unique_ptr<BenchPart>> AllParts();

std::unique_ptr<BenchPart> MakeModelPart();       // a (part_model.cc)
std::unique_ptr<BenchPart> MakeFleetPart();       // b (part_fleet.cc)
std::unique_ptr<BenchPart> MakeSaturationPart();  // c (part_fleet.cc)
std::unique_ptr<BenchPart> MakeScaleoutPart();    // s (part_fleet.cc)
std::unique_ptr<BenchPart> MakeSoakPart();        // soak (part_soak.cc)
std::unique_ptr<BenchPart> MakeObserversPart();   // o (part_observers.cc)
std::unique_ptr<BenchPart> MakeTrainingPart();    // d (bench_part.cc)
std::unique_ptr<BenchPart> MakePipelinePart();    // p (part_pipeline.cc)

// A model with the paper's sizes trained for one epoch on random windows (so that its biases and
// calibration are not the initial ones), exported like `train_sed fit` does (part_model.cc).
Status MakeRandomModel(const std::string& kind, double tau, const std::string& path);
// The id and window (blocks) of an exported model (part_model.cc), for the daemon-side parts.
Status DescribeModel(const std::string& path, std::string* id, int* window_blocks);

// The median of v (the mean of the middle two for an even count); REQUIRES: v not empty
// (part_model.cc).
double Median(std::vector<double> v);

// The machine is shared: the figures mean little without the load they were taken under
// (part_fleet.cc).
std::string LoadAverage();

// Pins every thread of process `pid` (0: this process's calling thread only) to the CPUs of
// `cpus`, a list like "1" or "0-1,3" (part_fleet.cc). *previous, when given, gets the calling
// thread's mask before (pid 0 only), for RestoreThreadCpus.
Status PinCpus(pid_t pid, const std::string& cpus, cpu_set_t* previous = nullptr);
Status RestoreThreadCpus(const cpu_set_t& previous);

}  // namespace sed::bench
