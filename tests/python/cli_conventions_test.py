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
import time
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
                # Every parser message carries the program's prefix and names the unknown flag
                # first, even when a required flag is also missing (issue 26).
                self.assertTrue(p.stderr.startswith(f"{name}: error: unknown flag '--no-such-flag'"),
                                p.stderr)
                self.assertIn("--help` for more information", p.stderr)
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


class ParserMessagesTest(unittest.TestCase):
    """Issue 26 part 3: what the command line names but train_sed does not know comes first, with
    the list to choose from; value-range errors are usage errors; --help gives both presets."""

    def test_unknown_subcommand_lists_the_subcommands(self):
        p = run("train_sed", "nosuch")
        self.assertEqual(p.returncode, 2, p.stderr)
        first = p.stderr.splitlines()[0]
        self.assertTrue(first.startswith("train_sed: error: unknown subcommand 'nosuch'"), first)
        for sub in ("corpus", "cv", "sweep", "fit", "predict", "blocks"):
            self.assertIn(sub, first)
        p = run("train_sed", "corpus", "chek")
        self.assertEqual(p.returncode, 2, p.stderr)
        self.assertIn("unknown subcommand 'chek' of `train_sed corpus` (subcommands: synth, check)",
                      p.stderr)
        p = run("train_sed")
        self.assertEqual(p.returncode, 2, p.stderr)
        self.assertIn("train_sed: error: `train_sed` needs a subcommand: ", p.stderr)

    def test_unknown_flag_is_named_before_a_missing_required_one(self):
        p = run("train_sed", "cv", "--bogus", "3")  # --corpus is missing too
        self.assertEqual(p.returncode, 2, p.stderr)
        self.assertTrue(p.stderr.startswith("train_sed: error: unknown flag '--bogus' for `train_sed cv`"),
                        p.stderr)
        self.assertNotIn("required", p.stderr)

    def test_value_range_errors_are_usage_errors(self):
        d = tempfile.mkdtemp(prefix="sedmon_cli_")
        self.addCleanup(shutil.rmtree, d, True)
        cases = [
            ("train_sed", "cv", "--corpus", d, "--folds", "1"),
            ("train_sed", "cv", "--corpus", d, "--folds", "0"),
            ("train_sed", "sweep", "--corpus", d, "--folds", "1"),
            ("train_sed", "fit", "--corpus", d, "--out", os.path.join(d, "m.pt"), "--dropout", "1.5"),
            ("train_sed", "fit", "--corpus", d, "--out", os.path.join(d, "m.pt"), "--tau", "1.2"),
        ]
        for case, p in zip(cases, run_all(cases)):
            with self.subTest(args=case):
                self.assertEqual(p.returncode, 2, p.stderr)
                self.assertTrue(p.stderr.startswith("train_sed: error:"), p.stderr)
        self.assertIn("--folds 1: expected at least 2", run_all(cases[:1])[0].stderr)

    def test_help_of_each_training_subcommand_shows_both_presets(self):
        for sub in ("cv", "fit", "sweep"):
            with self.subTest(subcommand=sub):
                p = run("train_sed", sub, "--help")
                self.assertEqual(p.returncode, 0, p.stderr)
                text = " ".join(p.stdout.split())  # CLI11 wraps long descriptions
                self.assertNotIn("[preset]", text)
                self.assertIn("RMSprop learning rate [sedmon: 0.001 | paper: 0.001]", text)
                self.assertIn("L-BFGS iterations [sedmon: 500 | paper: 100]", text)
                self.assertIn("[sedmon: platt | paper: none]", text)          # --calibration
                self.assertIn("Maximum epochs [sedmon: 100 | paper: 100]", text)
                self.assertIn("[sedmon: sigmoid | paper: hard_sigmoid]", text)
                self.assertIn("[sedmon: sed | paper: engaged]", text)       # --tie-rule
                self.assertIn("[sedmon: centre | paper: end]", text)        # --label-point


class OutputPathsTest(unittest.TestCase):
    """Issue 26 part 2: every output path is checked before any work, so that a typo costs a
    second and not a run. The corpus (or model) named does not exist either: an exit 1 naming the
    output shows the check came first."""

    def test_every_output_is_checked_before_any_work(self):
        d = tempfile.mkdtemp(prefix="sedmon_out_")
        self.addCleanup(shutil.rmtree, d, True)
        a_file = os.path.join(d, "a_file")
        open(a_file, "w").close()
        no_dir = os.path.join(d, "no", "such")
        corpus = os.path.join(d, "no_corpus")
        cases = [
            (("cv", "--corpus", corpus, "--json", f"{no_dir}/r.json"), "--json", f"{no_dir}/r.json"),
            (("cv", "--corpus", corpus, "--predictions", f"{no_dir}/p.csv"), "--predictions", no_dir),
            (("cv", "--corpus", corpus, "--plots", f"{a_file}/plots"), "--plots", a_file),
            (("cv", "--corpus", corpus, "--export-folds", f"{a_file}/f"), "--export-folds", a_file),
            (("sweep", "--corpus", corpus, "--tau", 1, "--eta", 0, "--state", f"{d}/st", "--json",
              f"{no_dir}/t.json"), "--json", no_dir),
            (("sweep", "--corpus", corpus, "--tau", 1, "--eta", 0, "--state", f"{d}/st", "--plots",
              f"{a_file}/p"), "--plots", a_file),
            (("sweep", "--corpus", corpus, "--tau", 1, "--eta", 0, "--state", f"{a_file}/st"),
             "--state", a_file),
            (("corpus", "check", "--corpus", corpus, "--json", f"{no_dir}/c.json"), "--json", no_dir),
            (("corpus", "synth", "--out", f"{a_file}/c"), "--out", a_file),
            (("blocks", "--corpus", corpus, "--out", f"{no_dir}/b.csv"), "--out", no_dir),
            (("fit", "--corpus", corpus, "--out", f"{no_dir}/m.pt"), "--out", no_dir),
            (("fit", "--corpus", corpus, "--out", d), "--out", "it is a folder"),
            (("predict", "--model", f"{d}/m.pt", "--corpus", corpus, "--out", f"{no_dir}/p.csv"),
             "--out", no_dir),
            (("predict", "--model", f"{d}/m.pt", "--corpus", corpus, "--out", "-", "--plot",
              f"{no_dir}/t.png"), "--plot", no_dir),
            (("dialog-csv", "--interaction", corpus, "--out", f"{no_dir}/d.csv"), "--out", no_dir),
            (("eaf-dump", f"{d}/x.eaf", "--json", f"{no_dir}/t.json"), "--json", no_dir),
        ]
        results = run_all([("train_sed", *args) for args, _, _ in cases])
        for (args, flag, named), p in zip(cases, results):
            with self.subTest(args=args):
                self.assertEqual(p.returncode, 1, p.stderr)
                self.assertTrue(p.stderr.startswith(f"train_sed: error: I/O error: {flag}: "),
                                p.stderr)
                self.assertIn(named, p.stderr)
                self.assertNotIn("no_corpus", p.stderr)  # nothing was read before
        self.assertEqual(sorted(os.listdir(d)), ["a_file"])  # and nothing was written

    def test_the_benchmarks_check_their_report_path_first(self):
        d = tempfile.mkdtemp(prefix="sedmon_out_")
        self.addCleanup(shutil.rmtree, d, True)
        no_dir = os.path.join(d, "no", "such")
        cases = [
            ("sed_bench", "--json", f"{no_dir}/b.json"),
            ("bench_train", "--json", f"{no_dir}/b.json"),
            # Without the check first, bench_ingest would generate its 2 GB corpus in d/corpus.
            ("bench_ingest", "--corpus", os.path.join(d, "corpus"), "--json", f"{no_dir}/b.json"),
        ]
        for case, p in zip(cases, run_all(cases)):
            with self.subTest(args=case):
                self.assertEqual(p.returncode, 1, p.stderr)
                self.assertTrue(p.stderr.startswith(f"{case[0]}: error: I/O error: --json: cannot write "
                                                    f"{no_dir}/b.json"), p.stderr)
        self.assertEqual(os.listdir(d), [])


class ReplayChecksTheCorpusFirstTest(unittest.TestCase):
    """Issue 26 part 4: sed_replay reads and checks the interaction before it connects, so that a
    bad corpus exits 1 with no daemon (nothing listens on the port given)."""

    def test_a_bad_corpus_exits_1_before_connecting(self):
        d = tempfile.mkdtemp(prefix="sedmon_replay_")
        self.addCleanup(shutil.rmtree, d, True)
        tiny = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "data", "corpus_tiny")
        shutil.copytree(tiny, os.path.join(d, "c"))
        face = os.path.join(d, "c", "i1", "openface.csv")
        with open(face) as f:
            lines = f.read().splitlines()
        lines[2] = lines[2].replace(", 0.000000,", ", nan,", 1)  # gaze_angle_x
        with open(face, "w") as f:
            f.write("\n".join(lines) + "\n")
        no_daemon = "127.0.0.1:1"
        cases = [
            (("--corpus", os.path.join(d, "c"), "--interaction", "i1"), f"{face}:3"),
            (("--corpus", os.path.join(d, "c"), "--interaction", "nosuch"), "interaction nosuch"),
            (("--corpus", os.path.join(d, "none"), "--interaction", "i1"), "none"),
            (("--corpus", os.path.join(d, "c"), "--interaction", "i2", "--out", f"{d}/no/r.csv"),
             "--out: cannot write"),
        ]
        results = run_all([("sed_replay", *args, "--connect", no_daemon) for args, _ in cases])
        for (args, expected), p in zip(cases, results):
            with self.subTest(args=args):
                self.assertEqual(p.returncode, 1, p.stderr)
                self.assertTrue(p.stderr.startswith("sed_replay: error: "), p.stderr)
                self.assertIn(expected, p.stderr)
                self.assertNotIn("connect", p.stderr.lower().replace("--connect", ""))
        # The good interaction gets as far as the daemon: the connection is what fails.
        p = run("sed_replay", "--corpus", os.path.join(d, "c"), "--interaction", "i2", "--connect",
                no_daemon)
        self.assertEqual(p.returncode, 1, p.stderr)
        self.assertIn("127.0.0.1", p.stderr)


class StrictRangesTest(unittest.TestCase):
    """Issue 26 part 1: a value outside its tool's documented range is a note of corpus check, and
    with --strict-ranges an error naming its row."""

    def test_corpus_check_notes_or_refuses_au_r_99(self):
        d = tempfile.mkdtemp(prefix="sedmon_ranges_")
        self.addCleanup(shutil.rmtree, d, True)
        tiny = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "data", "corpus_tiny")
        corpus = os.path.join(d, "c")
        shutil.copytree(tiny, corpus)
        face = os.path.join(corpus, "i1", "openface.csv")
        with open(face) as f:
            text = f.read()
        with open(face, "w") as f:
            f.write(text.replace("0.50, 2.50,", "0.50, 99,", 1))  # AU12_r of line 2
        p = run("train_sed", "corpus", "check", "--corpus", corpus, "--threads", 1)
        self.assertEqual(p.returncode, 0, p.stderr)
        self.assertIn(f"i1: openface.csv: column AU12_r: 1 value outside OpenFace's documented range "
                      f"0 to 5, the first at {face}:2", " ".join(p.stdout.split()))
        p = run("train_sed", "corpus", "check", "--corpus", corpus, "--threads", 1, "--strict-ranges")
        self.assertEqual(p.returncode, 1, p.stderr)
        self.assertIn(f"{face}:2: column 'AU12_r': '99' is outside OpenFace's documented range 0 to 5",
                      p.stderr)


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

    def test_an_unwritable_json_path_stops_cv_before_the_corpus_is_loaded(self):
        t0 = time.monotonic()
        p = run("train_sed", "cv", "--corpus", self.corpus, "--model", "lr", "--json",
                "/no/such/dir/r.json")
        elapsed = time.monotonic() - t0
        self.assertEqual(p.returncode, 1, p.stderr)
        self.assertIn("--json: cannot write /no/such/dir/r.json: its folder /no/such/dir does not "
                      "exist", p.stderr)
        self.assertNotIn("load", p.stderr)  # no progress line: the corpus was not read
        # A loose bound (the machines are shared): a run that trained first takes far longer. The
        # one-second figure rests on LibTorch loading once, which the next test holds.
        self.assertLess(elapsed, 10, p.stderr)

    def test_libtorch_and_openmp_load_once_with_the_passive_wait_policy(self):
        # train_sed once re-executed itself to set OMP_WAIT_POLICY, so OpenMP (with LibTorch) started
        # twice, ~0.6 s each; libgomp prints its settings at each start when OMP_DISPLAY_ENV is set.
        env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
        p = run("train_sed", "--version", env=dict(env, OMP_DISPLAY_ENV="TRUE"))
        self.assertEqual(p.returncode, 0, p.stderr)
        self.assertEqual(p.stderr.count("OPENMP DISPLAY ENVIRONMENT BEGIN"), 1, p.stderr)
        self.assertIn("OMP_WAIT_POLICY = 'PASSIVE'", p.stderr)
        # A policy the user chose is kept.
        p = run("train_sed", "--version", env=dict(env, OMP_DISPLAY_ENV="TRUE",
                                                   OMP_WAIT_POLICY="ACTIVE"))
        self.assertIn("OMP_WAIT_POLICY = 'ACTIVE'", p.stderr)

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
        self.assertIn("lr  balanced accuracy, % (rows tau", err)

    def test_corpus_check(self):
        r, err = self.json_on_stdout("corpus", "check", "--corpus", self.corpus, "--threads", 1)
        self.assertEqual(r["errors"], [])
        self.assertIn("interactions", err)

    def test_eaf_dump(self):
        eaf = os.path.join(self.corpus, sedtest.interactions(self.corpus)[0], "annotator1.eaf")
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
        eaf = os.path.join(self.corpus, sedtest.interactions(self.corpus)[0], "annotator1.eaf")
        path = os.path.join(self.dir, "tiers.json")
        p = run("train_sed", "eaf-dump", eaf, "--json", path)
        self.assertEqual(p.returncode, 0, p.stderr)
        self.assertIn("tiers", p.stdout)
        with open(path) as f:
            self.assertEqual(json.load(f)["schema_version"], 1)


if __name__ == "__main__":
    unittest.main()
