"""tools/stopping_sensitivity.py on a tiny corpus (6 short interactions, 2 seeds, at most 15 epochs):
every run's report and summary row, the stopping rule seen in each fold's history, patience 0 and 1
as one rule, resuming without retraining (and refusing a run other arguments made), and a failed
run named with a non-zero exit."""
import json
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

import sedtest
import results_doc_test

SCRIPT = os.path.join(os.environ.get("SED_SOURCE_DIR", os.path.join(os.path.dirname(__file__), "../..")),
                      "tools", "stopping_sensitivity.py")
TABLES = os.path.join(os.path.dirname(SCRIPT), "results_tables.py")
MAX_EPOCHS = 15
PATIENCES = (0, 1, 3, 10)


def run_script(*args):
    return subprocess.run([sys.executable, SCRIPT, "--build", sedtest.BINARY_DIR, *map(str, args)],
                          capture_output=True, text=True)


class StoppingSensitivityTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.dir = tempfile.mkdtemp(prefix="stopping_")
        cls.corpus = os.path.join(cls.dir, "corpus")
        sedtest.run("corpus", "synth", "--out", cls.corpus, "--interactions", 6, "--seed", 3, "--duration-scale",
                    0.15, "--threads", 1)
        cls.out = os.path.join(cls.dir, "out")
        cls.first = run_script("--corpus", cls.corpus, "--out", cls.out, "--seeds", 2, "--max-epochs", MAX_EPOCHS)
        if cls.first.returncode != 0:
            raise RuntimeError("stopping_sensitivity.py failed:\n" + cls.first.stderr)
        with open(os.path.join(cls.out, "summary.json")) as f:
            cls.summary = json.load(f)
        cls.rows = {(r["model"], r["patience"]): r for r in cls.summary["runs"]}

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.dir, ignore_errors=True)

    def report(self, row):
        with open(os.path.join(self.out, row["file"])) as f:
            return json.load(f)

    def test_every_run_has_its_report_and_row(self):
        expected = {("lr", None)} | {(m, p) for m in ("dnn", "gru", "lstm") for p in PATIENCES}
        self.assertEqual(set(self.rows), expected)
        self.assertIn("does not apply", self.rows[("lr", None)]["note"])
        self.assertIn("35 epochs", self.summary["paper"])
        for (model, patience), row in self.rows.items():
            report = self.report(row)
            self.assertEqual(report["model"], model)
            self.assertEqual(report["protocol"], "paper")
            self.assertEqual((report["tau"], report["eta"]), (5.0, 2.0))
            self.assertEqual(row["seeds"], [1, 2])
            self.assertEqual(len(row["folds"]), 6)  # 3 folds x 2 seeds
            self.assertAlmostEqual(row["balanced_accuracy"]["mean"], report["accuracy"]["mean"])
            self.assertIn("seed_sd", row["auc"])
            self.assertGreater(row["wall_seconds"], 0)
            if patience is not None:
                self.assertEqual(report["hyper_parameters"]["patience"], patience)
                self.assertEqual(report["hyper_parameters"]["max_epochs"], MAX_EPOCHS)

    def test_each_fold_stopped_by_its_patience(self):
        for (model, patience), row in self.rows.items():
            if patience is None:
                continue
            for fold in self.report(row)["folds"]:
                improved = [e["improved"] for e in fold["history"]["epochs"]]
                tail = len(improved) - (max(i for i, x in enumerate(improved) if x) + 1 if any(improved) else 0)
                with self.subTest(model=model, patience=patience, seed=fold["seed"], fold=fold["fold"]):
                    if len(improved) < MAX_EPOCHS:  # stopped early: exactly max(patience, 1) epochs without gain
                        self.assertEqual(tail, max(patience, 1), improved)
                    self.assertLessEqual(tail, max(patience, 1), improved)

    def test_more_patience_never_stops_earlier(self):
        # One thread, same seed: the epochs before the first stop are the same in every run.
        for model in ("dnn", "gru", "lstm"):
            reached = [[f["epochs_run"] for f in self.rows[(model, p)]["folds"]] for p in PATIENCES]
            for lower, higher in zip(reached, reached[1:]):
                self.assertTrue(all(a <= b for a, b in zip(lower, higher)), (model, reached))

    def test_the_results_table_prints_what_the_summary_holds(self):
        # tools/results_tables.py prints results.md's stopping table from summary.json; the page's
        # checker accepts it against that file and refuses it once a figure is changed.
        summary = os.path.join(self.out, "summary.json")
        p = subprocess.run([sys.executable, TABLES, "stopping", summary], capture_output=True, text=True)
        self.assertEqual(p.returncode, 0, p.stderr)
        rows = [line for line in p.stdout.split("\n") if line.startswith("| ") and not line.startswith("| model")]
        self.assertEqual(len(rows), len(self.summary["runs"]))
        self.assertEqual(results_doc_test.check_text(p.stdout, "tables.md", "/"), [])
        lstm10 = self.rows[("lstm", 10)]
        accuracy = "%.2f" % (100 * lstm10["balanced_accuracy"]["mean"])
        row = next(r for r in rows if r.startswith("| lstm | 10 | "))
        self.assertIn(accuracy, row)
        bad = p.stdout.replace(row, row.replace(accuracy, "%.2f" % (float(accuracy) + 0.5)))
        self.assertNotEqual(results_doc_test.check_text(bad, "tables.md", "/"), [])

    def test_patience_0_and_1_are_one_rule(self):
        for model in ("dnn", "gru", "lstm"):
            self.assertTrue(self.rows[(model, 1)]["same_as_patience_0"], model)

    def test_restoring_the_best_weights_is_the_same_training_kept_at_its_best_epoch(self):
        out = os.path.join(self.dir, "restore")
        p = run_script("--corpus", self.corpus, "--out", out, "--state", os.path.join(self.out, "state"),
                       "--seeds", 2, "--max-epochs", MAX_EPOCHS, "--models", "dnn", "--patience", 3,
                       "--restore-best-weights")
        self.assertEqual(p.returncode, 0, p.stderr)
        with open(os.path.join(out, "summary.json")) as f:
            summary = json.load(f)
        self.assertTrue(summary["restore_best_weights_given"])
        self.assertFalse(self.summary["restore_best_weights_given"])
        (row,) = summary["runs"]
        self.assertEqual(row["file"], "dnn_p3_restore.json")
        with open(os.path.join(out, row["file"])) as f:
            restored = json.load(f)
        self.assertTrue(restored["hyper_parameters"]["restore_best_weights"])
        last = self.report(self.rows[("dnn", 3)])
        def trained(fold):  # an epoch's figures but its wall time
            return [{k: v for k, v in e.items() if k != "seconds"} for e in fold["history"]["epochs"]]
        self.assertEqual(len(restored["folds"]), len(last["folds"]))
        for a, b in zip(restored["folds"], last["folds"]):
            self.assertEqual(trained(a), trained(b))  # one training ...
            self.assertEqual(a["history"]["kept_epoch"], a["history"]["best_epoch"])  # ... kept at its best
            self.assertEqual(b["history"]["kept_epoch"], b["history"]["stopped_epoch"])

    def test_a_second_invocation_resumes_without_training(self):
        again = run_script("--corpus", self.corpus, "--out", self.out, "--seeds", 2, "--max-epochs", MAX_EPOCHS)
        self.assertEqual(again.returncode, 0, again.stderr)
        self.assertEqual(again.stderr.count("reused from the state folder"), 13, again.stderr)

    def test_a_finished_run_of_other_arguments_is_not_reused(self):
        p = run_script("--corpus", self.corpus, "--out", self.out, "--seeds", 1, "--max-epochs", MAX_EPOCHS,
                       "--models", "lr")
        self.assertEqual(p.returncode, 1, p.stderr)
        self.assertIn("lr.json was made by other cv arguments", p.stderr)
        self.assertIn("--seeds 2", p.stderr)

    def test_a_failed_run_is_named_and_no_summary_written(self):
        empty = os.path.join(self.dir, "empty")
        os.makedirs(empty)
        out = os.path.join(self.dir, "failed")
        p = run_script("--corpus", empty, "--out", out, "--models", "lr")
        self.assertEqual(p.returncode, 1, p.stderr)
        self.assertIn("run lr (train_sed cv exit", p.stderr)
        self.assertIn("no summary written", p.stderr)
        self.assertFalse(os.path.exists(os.path.join(out, "summary.json")))
        self.assertFalse(os.path.exists(os.path.join(out, "state", "lr.json")))

    def test_bad_arguments_are_refused(self):
        p = run_script("--corpus", self.corpus, "--out", self.out, "--models", "lr,svm")
        self.assertEqual(p.returncode, 2)
        self.assertIn("--models 'svm'", p.stderr)
        p = run_script("--corpus", self.corpus, "--out", self.out, "--patience", "0,x")
        self.assertEqual(p.returncode, 2)
        self.assertIn("--patience '0,x'", p.stderr)


if __name__ == "__main__":
    unittest.main()
