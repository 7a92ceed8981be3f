"""tools/regenerate_results.sh --quick: the regeneration of docs/results/paper as a smoke test (6 short
interactions, 2 cells: LSTM and LR at tau 1 / eta 0, 1 seed). What each JSON records (the cells' run
and corpus, time.json's seeds, commit and load averages), the merges' subsets (Table 2 has the LSTM
cell only), that a rerun reuses every cell, and that a cell with fewer seeds than asked is
recomputed, not reused. About 25 s."""
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.dirname(__file__))
import sedtest  # noqa: E402

SOURCE = os.environ.get("SED_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "../.."))
SCRIPT = os.path.join(SOURCE, "tools", "regenerate_results.sh")
TABLES = os.path.join(SOURCE, "tools", "results_tables.py")
import results_doc_test  # noqa: E402


class RegenerateResultsQuickTest(unittest.TestCase):
    def regenerate(self, *flags):
        p = subprocess.run(["bash", SCRIPT, "--quick", "--build", sedtest.BINARY_DIR, "--corpus", self.corpus,
                            "--state", self.state, "--out", self.out, *flags],
                           capture_output=True, text=True, timeout=120)
        self.assertEqual(p.returncode, 0, p.stderr)
        with open(os.path.join(self.out, "time.json")) as f:
            return json.load(f)

    def load(self, name):
        with open(os.path.join(self.out, name)) as f:
            return json.load(f)

    def setUp(self):
        self.dir = tempfile.mkdtemp(prefix="sedmon_regenerate_test_")
        self.addCleanup(shutil.rmtree, self.dir, True)
        self.corpus, self.state, self.out = (os.path.join(self.dir, n) for n in ("corpus", "state", "out"))

    def test_quick_run_records_what_it_did_and_resumes(self):
        # A stale one-row heat map of an earlier run is removed, not left beside the new pictures.
        os.makedirs(os.path.join(self.out, "img"))
        open(os.path.join(self.out, "img", "heatmap_lr_accuracy.png"), "w").close()
        time_json = self.regenerate()
        self.assertEqual((time_json["seeds_figure4"], time_json["seeds_table2"]), (1, 1))
        self.assertEqual((time_json["cells_computed"], time_json["cells_reused"]), (2, 0))
        self.assertTrue(time_json["quick"])
        self.assertRegex(time_json["commit"], r"^([0-9a-f]{7,40}(-dirty)?|unknown)$")
        for when in ("start", "end"):
            self.assertEqual(len(time_json["load_average"][when]), 3)
        table2, figure4 = self.load("table2.json"), self.load("figure4.json")
        # Each merge reports its own cells only (the state folder holds both).
        self.assertEqual([(c["settings"]["model"], c["settings"]["tau"]) for c in table2["cells"]], [("lstm", 1)])
        self.assertEqual(sorted(c["settings"]["model"] for c in figure4["cells"]), ["lr", "lstm"])
        self.assertEqual(figure4["caption"], "synthetic corpus, protocol paper, 1 seed")
        self.assertEqual(figure4["cell_commits"], [figure4["run"]["commit"]])  # the merge's own run
        for cell in figure4["cells"]:
            self.assertEqual(cell["seeds_count"], 1)
            self.assertIs(cell["corpus"]["synthetic"], True)
            run = cell["run"]
            self.assertRegex(run["commit"], r"^([0-9a-f]{7,40}(-dirty)?|unknown)$")
            self.assertEqual(run["train_threads"], 1)
            self.assertGreater(run["wall_seconds"], 0)
            self.assertEqual(len(run["load_average"]["start"]), 3)
            self.assertRegex(run["started_utc"], r"^\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ$")
        self.assertIn("data", self.load("cv_lstm_tau1_eta0.json")["settings"])
        pictures = sorted(os.listdir(os.path.join(self.out, "img")))
        self.assertIn("across_eta_tau1_accuracy.png", pictures)
        self.assertIn("roc_tau1_eta0.png", pictures)
        self.assertEqual([p for p in pictures if p.startswith("heatmap_")], [])

        # The same run again reuses both cells.
        again = self.regenerate()
        self.assertEqual((again["cells_computed"], again["cells_reused"]), (0, 2))

        # Two seeds asked: the one-seed cells are recomputed, and now hold two seeds.
        two = self.regenerate("--seeds-figure4", "2")
        self.assertEqual((two["cells_computed"], two["cells_reused"]), (2, 0))
        self.assertEqual(two["seeds_lstm_tau1"], 2)
        figure4 = self.load("figure4.json")
        self.assertEqual([c["seeds_count"] for c in figure4["cells"]], [2, 2])
        self.assertEqual(figure4["caption"], "synthetic corpus, protocol paper, 2 seeds")

        # The tables results.md prints are read from these files by tools/results_tables.py, and
        # results_doc_test's checker accepts them against the very files they cite.
        def tables(kind, *names):
            p = subprocess.run([sys.executable, TABLES, kind, *(os.path.join(self.out, n) for n in names)],
                               capture_output=True, text=True, timeout=60)
            self.assertEqual(p.returncode, 0, p.stderr)
            return p.stdout
        text = (tables("sweep", "figure4.json", "table2.json") + tables("models", "cv_lr_tau1_eta0.json",
                "cv_lstm_tau1_eta0.json") + tables("seeds", "cv_lstm_tau1_eta0.json"))
        self.assertEqual(results_doc_test.check_text(text, "tables.md", "/"), [])
        self.assertEqual(text.count("<!-- from: "), 10)
        # Two seeds: every figure of Figure 4's tables carries its seed sd.
        lstm_row = next(line for line in text.split("\n") if line.startswith("| lstm | ") and "+-" in line)
        self.assertRegex(lstm_row, r"^\| lstm \| \d+\.\d\d \+- \d+\.\d\d \|$")
        # A changed figure is caught: the checker is not blind to these tables.
        row = next(line for line in text.split("\n") if line.startswith("| lr | 2 | "))
        bad = text.replace(row, row.replace("| lr | 2 | ", "| lr | 2 | 1", 1))
        self.assertNotEqual(results_doc_test.check_text(bad, "tables.md", "/"), [])

    def test_bad_seed_count_is_a_usage_error(self):
        p = subprocess.run(["bash", SCRIPT, "--quick", "--seeds-table2", "0"], capture_output=True, text=True)
        self.assertEqual(p.returncode, 2)
        self.assertIn("--seeds-table2 '0': expected a positive whole number", p.stderr)


if __name__ == "__main__":
    unittest.main()
