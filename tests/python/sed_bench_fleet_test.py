"""sed_bench parts (b) and (c) against a real sed_daemon (issue 6): a small fleet gets exactly the
decisions the protocol promises and the JSON holds every figure. Part (p), the session pipeline in
process, gets part c's decisions and hashes their bits the same way on every run; a bad CPU list
is refused. No timing is asserted (the machine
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

if __name__ == "__main__":
    unittest.main()
