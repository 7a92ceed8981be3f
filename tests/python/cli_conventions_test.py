"""The conventions every binary keeps (docs/architecture.md, "Command lines"): a usage error exits
2 (CLI11's own parse errors included, which it would give 105-114), a runtime error 1, `--version`
prints "<name> <version>" and exits 0, and `--json -` puts the report, JSON alone with its
"schema_version", on stdout (the text goes to stderr) for `cv`, `sweep`, `corpus check` and
`eaf-dump`, never creating a file named "-". The corpus is 4 short interactions and the model
logistic regression, so that the whole file takes well under a minute."""
import concurrent.futures
import json
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.dirname(__file__))
import sedtest  # noqa: E402

B = sedtest.BINARY_DIR
BINARIES = {
    "train_sed": os.path.join(B, "bin", "train_sed"),
    "sed_daemon": os.path.join(B, "bin", "sed_daemon"),
    "sed_replay": os.path.join(B, "bin", "sed_replay"),
    "sed_stream": os.path.join(B, "bin", "sed_stream"),
    "sed_bench": os.path.join(B, "bin", "sed_bench"),
    "bench_train": os.path.join(B, "bin", "bench_train"),
    "bench_ingest": os.path.join(B, "bin", "bench_ingest"),
}
# Binaries whose main() does not use infer/cli/include/sedmon/cli_main.h yet, with why; each is skipped, visibly.
PENDING = {}
VERSION = "0.1.0"


# train_sed re-executes itself to set the OpenMP wait policy unless it is set: once is enough.
ENV = dict(os.environ, OMP_WAIT_POLICY="PASSIVE")


def run(binary, *args, cwd=None, env=ENV):
    return subprocess.run([BINARIES[binary], *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=120)


def run_all(cases):
    """Runs each (binary, *args) of cases, two at a time (each LibTorch start-up costs about a
    second); returns their results in order."""
    with concurrent.futures.ThreadPoolExecutor(max_workers=2) as pool:
        return list(pool.map(lambda c: run(*c), cases))


class ExitCodesAndVersionTest(unittest.TestCase):
    def test_every_binary_exits_2_on_an_unknown_flag(self):
        results = run_all([(name, "--no-such-flag") for name in BINARIES])
        for name, p in zip(BINARIES, results):
            with self.subTest(binary=name):
                if name in PENDING:
                    self.skipTest(PENDING[name])
                self.assertEqual(p.returncode, 2, f"{name}: {p.stderr}")
                # The message may be about something CLI11 checks first (a required flag).
                self.assertIn("Run with --help", p.stderr)
        p = run("train_sed", "eaf-dump", "x.eaf", "--no-such-flag")
        self.assertEqual(p.returncode, 2, p.stderr)
        self.assertIn("--no-such-flag", p.stderr)

    def test_every_binary_prints_its_version(self):
        results = run_all([(name, "--version") for name in BINARIES])
        for name, p in zip(BINARIES, results):
            with self.subTest(binary=name):
                if name in PENDING:
                    self.skipTest(PENDING[name])
                self.assertEqual(p.returncode, 0, f"{name}: {p.stderr}")
                self.assertEqual(p.stdout.strip(), f"{name} {VERSION}")

    def test_usage_errors_found_after_parsing_exit_2_too(self):
        d = tempfile.mkdtemp(prefix="sedmon_cli_")
        self.addCleanup(shutil.rmtree, d, True)
        cases = [
            ("train_sed",),                                                      # no subcommand
            ("train_sed", "cv", "--corpus", d, "--tau", "five"),                 # CLI11 conversion
            ("train_sed", "cv", "--corpus", d, "--model", "svm"),                # CLI11 IsMember
            ("train_sed", "cv", "--corpus", d, "--tau", "1.2"),                  # not a 0.5 multiple
            ("train_sed", "cv", "--corpus", d, "--folds", "x"),
            ("train_sed", "eaf-dump", "x.eaf", "--json"),                        # --json needs F or -
            ("train_sed", "sweep", "--corpus", d, "--only", "1,3"),              # eta > tau
            ("train_sed", "sweep", "--corpus", d, "--tau", "1", "--eta", "0,1", "--cell-index", "2"),
            ("train_sed", "sweep", "--corpus", d, "--tau", "1", "--eta", "2"),   # no cell at all
            ("train_sed", "sweep", "--corpus", d, "--only", "1,1", "--cell-index", "0"),
            ("sed_daemon",),                                                     # no --model
            ("sed_daemon", "--model", "m.pt", "--listen", "nowhere"),
            ("sed_daemon", "--model", "m.pt", "--ready-fd", "97"),                 # not an open fd
            ("sed_replay", "--corpus", d, "--interaction", "i", "--speed", "zero"),
            ("sed_bench", "--parts", "z"),
            ("bench_train", "--mode", "slow"),
            ("sed_stream", "--daemon", "127.0.0.1:1"),                              # nothing to follow
            ("sed_stream", "--openface", "-", "--robot", "-"),                      # stdin twice
        ]
        for case, p in zip(cases, run_all(cases)):
            with self.subTest(args=case):
                self.assertEqual(p.returncode, 2, p.stderr)
                self.assertTrue(p.stderr.strip(), "no message on stderr")

    def test_slurm_task_id_out_of_range_or_absent_is_a_usage_error(self):
        env = dict(ENV, SLURM_ARRAY_TASK_ID="5")
        args = [BINARIES["train_sed"], "sweep", "--corpus", "c", "--tau", "1", "--eta", "0,1", "--only"]
        p = subprocess.run(args, capture_output=True, text=True, env=env)
        self.assertEqual(p.returncode, 2, p.stderr)
        self.assertIn("SLURM_ARRAY_TASK_ID=5: the sweep has 2 cells, numbered 0-1", p.stderr)
        env.pop("SLURM_ARRAY_TASK_ID")
        p = subprocess.run(args, capture_output=True, text=True, env=env)
        self.assertEqual(p.returncode, 2, p.stderr)
        self.assertIn("SLURM_ARRAY_TASK_ID", p.stderr)

    def test_runtime_errors_exit_1(self):
        cases = [
            ("train_sed", "corpus", "check", "--corpus", "/nonexistent/corpus"),
            ("train_sed", "eaf-dump", "/nonexistent/a.eaf"),
            ("sed_daemon", "--model", "/nonexistent/m.pt"),
        ]
        for case, p in zip(cases, run_all(cases)):
            with self.subTest(args=case):
                self.assertEqual(p.returncode, 1, p.stderr)
                self.assertIn("error", p.stderr)


class JsonOnStdoutTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.dir = tempfile.mkdtemp(prefix="sedmon_json_")
        cls.corpus = os.path.join(cls.dir, "corpus")
        sedtest.run("corpus", "synth", "--out", cls.corpus, "--interactions", 4, "--duration-scale", 0.1,
                    "--threads", 1, "--seed", 3)

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.dir, True)

    def json_on_stdout(self, *args):
        """Runs train_sed args with --json - in a fresh folder: the parsed report on stdout, stderr."""
        cwd = tempfile.mkdtemp(dir=self.dir)
        p = run("train_sed", *args, "--json", "-", cwd=cwd)
        self.assertEqual(p.returncode, 0, p.stderr)
        self.assertEqual(os.listdir(cwd), [], "a file was created (named '-'?)")
        report = json.loads(p.stdout)  # the whole of stdout: nothing else was printed there
        self.assertEqual(report["schema_version"], 1)
        return report, p.stderr

    def test_cv(self):
        r, err = self.json_on_stdout("cv", "--corpus", self.corpus, "--model", "lr", "--tau", 1, "--eta", 0,
                                     "--folds", 2, "--draws", 1, "--bootstrap", 10, "--threads", 1,
                                     "--calibration", "none")
        self.assertIn("accuracy", r)
        self.assertIn("mean  accuracy", err)  # the text report, moved to stderr

    def test_sweep(self):
        state = os.path.join(self.dir, "sweep_state")
        r, err = self.json_on_stdout("sweep", "--corpus", self.corpus, "--model", "lr", "--tau", 1,
                                     "--eta", 0, "--folds", 2, "--draws", 1, "--calibration", "none",
                                     "--state", state)
        self.assertEqual(r["taus"], [1.0])
        self.assertEqual(len(r["cells"]), 1)
        self.assertIn("lr  accuracy (rows tau", err)

    def test_corpus_check(self):
        r, err = self.json_on_stdout("corpus", "check", "--corpus", self.corpus, "--threads", 1)
        self.assertEqual(r["errors"], [])
        self.assertIn("interactions", err)

    def test_eaf_dump(self):
        eaf = os.path.join(self.corpus, sorted(os.listdir(self.corpus))[0], "annotator1.eaf")
        r, err = self.json_on_stdout("eaf-dump", eaf)
        self.assertTrue(r["tiers"])
        self.assertEqual(err, "")  # the table is not printed when the JSON takes stdout

    def test_sed_bench(self):
        cwd = tempfile.mkdtemp(dir=self.dir)
        p = run("sed_bench", "--parts", "a", "--quick", "--kind", "lr", "--tau", 1, "--calls", 20, "--json", "-",
                cwd=cwd)
        self.assertEqual(p.returncode, 0, p.stderr)
        self.assertEqual(os.listdir(cwd), [])
        report = json.loads(p.stdout)
        self.assertEqual(report["schema_version"], 1)
        self.assertIn("model", report)
        self.assertIn("stateless", p.stderr)  # the tables, on stderr

    def test_a_json_file_keeps_the_text_on_stdout(self):
        eaf = os.path.join(self.corpus, sorted(os.listdir(self.corpus))[0], "annotator1.eaf")
        path = os.path.join(self.dir, "tiers.json")
        p = run("train_sed", "eaf-dump", eaf, "--json", path)
        self.assertEqual(p.returncode, 0, p.stderr)
        self.assertIn("tiers", p.stdout)
        with open(path) as f:
            self.assertEqual(json.load(f)["schema_version"], 1)


if __name__ == "__main__":
    unittest.main()
