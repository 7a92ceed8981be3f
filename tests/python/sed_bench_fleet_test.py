"""sed_bench parts (b) and (c) against a real sed_daemon (issue 6): a small fleet gets exactly the
decisions the protocol promises and the JSON holds every figure. Part (p), the session pipeline in
process, gets part c's decisions and hashes their bits the same way on every run; a bad CPU list
is refused. Part (o) runs its fleets in alternating pairs, its daemons take the batching window
given, and its cost is each pair's ratio. No timing is asserted (the machine
is shared; timing targets are documented in docs/performance.md, not tested)."""
import json
import os
import subprocess
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.dirname(__file__))
import sedtest  # noqa: E402

SED_BENCH = os.path.join(sedtest.BINARY_DIR, "bin", "sed_bench")

ROBOTS = 10
SECONDS = 3  # robot time each robot streams: 30 messages of 100 ms, blocks [0, 0.5) .. [2.5, 3)
TAU = 1.0    # window of 3 blocks, so a 3 s run has steady state to measure


class SedBenchFleetTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.dir = tempfile.mkdtemp(prefix="sedmon_bench_")
        cls.json_path = os.path.join(cls.dir, "bench.json")
        cls.proc = subprocess.run(
            [SED_BENCH, "--parts", "b,c", "--kind", "lstm", "--tau", str(TAU), "--robots",
             str(ROBOTS), "--seconds", str(SECONDS), "--sat-connections", "2", "--sat-seconds",
             "1", "--json", cls.json_path],
            capture_output=True, text=True, timeout=120)
        cls.out = json.load(open(cls.json_path)) if os.path.exists(cls.json_path) else {}

    def test_exit_code(self):
        self.assertEqual(self.proc.returncode, 0, self.proc.stdout + self.proc.stderr)

    def test_fleet_gets_every_decision(self):
        f = self.out["fleet"][str(ROBOTS)]
        # Exact, not within a tolerance: one decision per closed block once a window is full is the
        # protocol's promise and does not depend on timing (TCP delivers every message; EndSession
        # closes the last block). 6 blocks, window 3: blocks 2..5 give a decision each.
        blocks = SECONDS * 2
        window = int(TAU / 0.5) + 1
        per_robot = blocks - window + 1
        self.assertEqual(f["decisions"], ROBOTS * per_robot)
        self.assertEqual(f["expected_decisions"], ROBOTS * per_robot)
        self.assertEqual(f["goodbye_decisions"], ROBOTS * per_robot)
        self.assertEqual(f["failed_robots"], 0)
        self.assertEqual(f["errors"], 0)
        # The last block is closed by EndSession, not by a sample: it has no latency.
        self.assertEqual(f["latency_count"], ROBOTS * (per_robot - 1))

    def test_fleet_figures_are_sane(self):
        f = self.out["fleet"][str(ROBOTS)]
        for key in ("p50_us", "p99_us", "p999_us", "cpu_pct", "rss_mb", "decisions_per_s",
                    "kib_per_session", "bench_cpu_pct", "measured_s"):
            self.assertIn(key, f)
            self.assertIsInstance(f[key], (int, float), key)
        self.assertGreater(f["p50_us"], 0)
        self.assertLessEqual(f["p50_us"], f["p99_us"])
        self.assertLessEqual(f["p99_us"], f["p999_us"])
        self.assertLessEqual(f["p999_us"], f["max_us"])
        self.assertGreater(f["decisions_per_s"], 0)
        self.assertGreaterEqual(f["cpu_pct"], 0)
        self.assertGreater(f["rss_mb"], 0)
        self.assertGreater(f["rss_idle_mb"], 0)
        self.assertGreater(f["measured_s"], 0)
        self.assertEqual(f["daemon_exit"], 0)  # SIGTERM: a graceful stop

    def test_saturation(self):
        s = self.out["saturation"]
        self.assertEqual(s["connections"], 2)
        self.assertEqual(s["failed_connections"], 0)
        self.assertEqual(s["errors"], 0)
        self.assertGreater(s["decisions"], 0)
        self.assertGreater(s["decisions_per_s"], 0)
        self.assertEqual(s["daemon_exit"], 0)



class SedBenchPipelineTest(unittest.TestCase):
    def run_p(self, *extra):
        path = os.path.join(tempfile.mkdtemp(prefix="sedmon_bench_p_"), "p.json")
        proc = subprocess.run(
            [SED_BENCH, "--parts", "p", "--kind", "lstm", "--tau", str(TAU), "--repeats", "3",
             "--json", path, *extra], capture_output=True, text=True, timeout=120)
        self.assertEqual(proc.returncode, 0, proc.stdout + proc.stderr)
        return json.load(open(path))

    def test_pipeline_decides_every_block_and_hashes_alike(self):
        a = self.run_p()
        b = self.run_p("--daemon-cpus", "0", "--bench-cpus", "0")
        p = a["pipeline"]
        # 2000 messages of 100 ms: 400 blocks, each closed, a window of 3 blocks.
        self.assertEqual(p["decisions"], 400 - (int(TAU / 0.5) + 1) + 1)
        self.assertRegex(p["p_sed_fnv1a"], "^[0-9a-f]{16}$")
        # The same random model and stream: the same decisions to the bit, pinned or not.
        self.assertEqual(p["p_sed_fnv1a"], b["pipeline"]["p_sed_fnv1a"])
        self.assertEqual(b["daemon_cpus"], "0")
        self.assertGreater(p["us_per_decision"], 0)
        self.assertLessEqual(p["us_per_decision_min"], p["us_per_decision"])

    def test_a_bad_cpu_list_is_refused(self):
        proc = subprocess.run([SED_BENCH, "--parts", "p", "--bench-cpus", "1-x"],
                              capture_output=True, text=True, timeout=60)
        self.assertEqual(proc.returncode, 2)
        self.assertIn("CPU list '1-x'", proc.stderr)


class SedBenchObserversTest(unittest.TestCase):
    """Part (o), small: 2 pairs of 10-robot fleets, 3 observers, a 200 ms batching window (10
    robots give 20 decisions a second: several per window). No stalled fleet: a fleet this small
    does not fill a stalled observer's queue or socket within its 3 s."""

    @classmethod
    def setUpClass(cls):
        path = os.path.join(tempfile.mkdtemp(prefix="sedmon_bench_o_"), "o.json")
        cls.proc = subprocess.run(
            [SED_BENCH, "--parts", "o", "--kind", "lstm", "--tau", str(TAU), "--obs-robots",
             str(ROBOTS), "--seconds", str(SECONDS), "--observers", "3", "--obs-pairs", "2",
             "--observer-batch-ms", "200", "--obs-stalled", "0", "--json", path],
            capture_output=True, text=True, timeout=180)
        if os.path.exists(path):
            with open(path) as f:
                cls.out = json.load(f)
        else:
            cls.out = {}

    def test_exit_code(self):
        self.assertEqual(self.proc.returncode, 0, self.proc.stdout + self.proc.stderr)

    def test_pairs_alternate_and_every_run_is_complete(self):
        runs = self.out["observers"]["runs"]
        self.assertEqual([(r["name"], r["pair"]) for r in runs],
                         [("plain", 1), ("observers", 1), ("observers", 2), ("plain", 2)])
        for r in runs:
            self.assertEqual(r["decisions"], r["expected_decisions"], r)
            self.assertEqual(r["failed_robots"], 0, r)
            self.assertEqual(r["readers_dropped"], 0, r)
            # The readers read every event the daemon wrote to observers.
            self.assertEqual(r["observer_events"], r["observer_events_total"], r)
            if r["observers"]:
                self.assertGreater(r["observer_events"], 3 * r["decisions"], r)

    def test_the_daemons_batch_by_the_window_given(self):
        # At the daemon's default window (10 ms) these 20 events a second would go out about one
        # per write; 200 ms gathers several.
        self.assertEqual(self.out["observers"]["observer_batch_ms"], 200)
        for r in self.out["observers"]["runs"]:
            if r["observers"] > 0:
                self.assertGreater(r["observer_writes_total"], 0, r)
                self.assertGreaterEqual(r["events_per_write"], 2.0, r)

    def test_the_cost_is_each_pairs_ratio(self):
        runs = self.out["observers"]["runs"]
        cost = self.out["observers"]["cost"]
        self.assertEqual(cost["pairs"], 2)
        cpu = {(r["name"], r["pair"]): r["cpu_pct"] for r in runs}
        # A fleet this small may measure 0 CPU (10 ms ticks): such a pair has no ratio.
        expected = [cpu[("observers", i)] / cpu[("plain", i)] for i in (1, 2)
                    if cpu[("plain", i)] > 0 and cpu[("observers", i)] > 0]
        self.assertEqual(cost["pairs_measured"], len(expected))
        self.assertEqual(len(cost["ratios"]), len(expected))
        for got, want in zip(cost["ratios"], expected):
            self.assertAlmostEqual(got, want, places=9)
        if expected:
            self.assertLessEqual(cost["min"], cost["median"])
            self.assertLessEqual(cost["median"], cost["max"])
        self.assertEqual(cost["goal_max"], 1.2)


if __name__ == "__main__":
    unittest.main()
