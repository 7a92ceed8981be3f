"""A sweep split over processes equals the sweep run in one (docs/deployment.md, "A sweep on a
scheduler"): GNU parallel runs the 4 cells of --tau 1,2 --eta 0,1 two at a time, one
`--cell-index {1}` each, from `sweep --list-cells`, exactly as the documented command; a cell run
again the Slurm way (`--only`, $SLURM_ARRAY_TASK_ID) is that cell; then `sweep --merge` builds the
tables. They equal a one-process sweep's, cell by cell, every figure but
the training time and the run's record. The model is a small DNN (3 epochs, 8 then 4 units) on 4
short interactions, one thread per process, so that training really runs and the file takes about
half a minute."""
import json
import os
import shlex
import shutil
import subprocess
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.dirname(__file__))
import sedtest  # noqa: E402

GRID = ["--model", "dnn", "--tau", "1,2", "--eta", "0,1"]
SETTINGS = ["--folds", 2, "--draws", 1, "--max-epochs", 3, "--hidden1", 8, "--hidden2", 4,
            "--train-threads", 1, "--calibration", "none"]


class ParallelSweepTest(unittest.TestCase):
    @unittest.skipUnless(shutil.which("parallel"), "GNU parallel is not installed "
                         "(apt-get install parallel; third_party/packages.txt)")
    def test_gnu_parallel_cells_then_merge_equal_one_process(self):
        d = tempfile.mkdtemp(prefix="sedmon_parallel_sweep_")
        self.addCleanup(shutil.rmtree, d, True)
        corpus = os.path.join(d, "corpus")
        sedtest.run("corpus", "synth", "--out", corpus, "--interactions", 4, "--duration-scale", 0.1,
                    "--threads", 1, "--seed", 3)

        cells = sedtest.run("sweep", *GRID, "--list-cells").split("\n")
        self.assertEqual([c for c in cells if c], ["0 dnn 1 0", "1 dnn 1 1", "2 dnn 2 0", "3 dnn 2 1"])

        # The command of docs/deployment.md, with this test's paths and small settings.
        split_state = os.path.join(d, "split")
        sweep = " ".join(shlex.quote(str(a)) for a in
                         [sedtest.TRAIN_SED, "sweep", "--corpus", corpus, *GRID, *SETTINGS,
                          "--state", split_state])
        script = (f"{sweep} --list-cells | parallel -j2 --colsep ' ' --halt now,fail=1 "
                  f"{sweep} --cell-index {{1}}")
        p = subprocess.run(["bash", "-o", "pipefail", "-c", script], capture_output=True, text=True,
                           timeout=300)
        self.assertEqual(p.returncode, 0, p.stderr)
        self.assertEqual(len([f for f in os.listdir(split_state) if f.startswith("cell_")]), 4)
        # A Slurm array task's form: `--only` alone takes the cell from $SLURM_ARRAY_TASK_ID (here
        # cell 2, already done, so it is reused rather than trained again).
        p = subprocess.run([sedtest.TRAIN_SED, "sweep", "--corpus", corpus, *map(str, GRID + SETTINGS),
                            "--state", split_state, "--only"], capture_output=True, text=True,
                           env=dict(os.environ, SLURM_ARRAY_TASK_ID="2"), timeout=120)
        self.assertEqual(p.returncode, 0, p.stderr)
        self.assertIn("cell 1/1: dnn tau=2 eta=0", p.stderr)
        self.assertIn("reused", p.stderr)
        merged_path = os.path.join(d, "merged.json")
        sedtest.run("sweep", "--merge", "--state", split_state, *GRID, "--json", merged_path)

        one_path = os.path.join(d, "one.json")
        sedtest.run("sweep", "--corpus", corpus, *GRID, *SETTINGS, "--state", os.path.join(d, "one"),
                    "--json", one_path)

        with open(merged_path) as f:
            merged = json.load(f)
        with open(one_path) as f:
            one = json.load(f)
        self.assertEqual(merged["models"], one["models"])  # the tables, every figure

        def by_cell(report):
            out = {}
            for c in report["cells"]:
                c = dict(c)
                self.assertGreater(c.pop("seconds"), 0)  # the figures that may differ: the timing
                run = c.pop("run")  # and the run's record (start, wall, load), but not its commit
                self.assertEqual(run["commit"], report["cell_commits"][0])
                out[(c["settings"]["model"], c["settings"]["tau"], c["settings"]["eta"])] = c
            return out

        split_cells, one_cells = by_cell(merged), by_cell(one)
        self.assertEqual(sorted(split_cells), [("dnn", 1.0, 0.0), ("dnn", 1.0, 1.0), ("dnn", 2.0, 0.0),
                                               ("dnn", 2.0, 1.0)])
        for key in one_cells:
            self.assertEqual(split_cells[key], one_cells[key], key)


if __name__ == "__main__":
    unittest.main()
