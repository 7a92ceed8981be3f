"""The options for small studies (issue 13, item 4) through train_sed's command line:
`cv --features means --streams ... --report-streams` and `--lr-c auto` on cv and fit.

On a 9-interaction corpus (short interactions, logistic regression, 50 bootstrap resamples) the
report and its JSON name the features used, the ablation table has one row per stream left out with
its own run's figures, and fit records the C its inner cross-validation chose. Wrong values are
refused before any training, with the choices named."""
import json
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.dirname(__file__))
import sedtest  # noqa: E402


class SmallDataOptionsTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.dir = tempfile.mkdtemp(prefix="sedmon_small_data_")
        cls.corpus = os.path.join(cls.dir, "corpus")
        sedtest.run("corpus", "synth", "--out", cls.corpus, "--interactions", 9, "--seed", 4,
                    "--duration-scale", 0.2)

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.dir, True)

    def cv(self, *args):
        report = os.path.join(self.dir, "cv.json")
        text = sedtest.run("cv", "--corpus", self.corpus, "--model", "lr", "--tau", 1, "--eta", 0.5,
                           "--calibration", "temperature", "--bootstrap", 50, "--lbfgs-max-iter", 40,
                           "--threads", 1, "--json", report, *args)
        with open(report) as f:
            return text, json.load(f)

    def test_report_streams_leaves_each_stream_out_once(self):
        text, r = self.cv("--features", "means", "--streams", "robot,openface,dialog",
                          "--report-streams")
        self.assertEqual(r["features"], {"values": "means", "streams": ["robot", "openface", "dialog"],
                                         "features_used": 7 + 22 + 3})
        self.assertIn("features: means of robot, openface, dialog (32 of 96 block features)", text)
        rows = r["stream_ablation"]
        self.assertEqual([x["left_out"] for x in rows], ["none", "robot", "openface", "dialog"])
        self.assertEqual([x["features"]["features_used"] for x in rows], [32, 25, 10, 29])
        self.assertEqual(rows[0]["auc_minus_full"], 0)
        for x in rows:
            iv = x["auc_interval"]
            self.assertLessEqual(iv["lo"], iv["hi"])
            self.assertAlmostEqual(x["auc_minus_full"], x["auc"] - rows[0]["auc"], places=12)
        # The full row is the main run's own figure, not a second run.
        self.assertAlmostEqual(rows[0]["auc"], r["intervals"]["model"]["auc"]["estimate"], places=12)
        self.assertIn("streams left out one at a time", text)
        for name in ("robot", "openface", "dialog"):
            self.assertRegex(text, r"\n  %s +\d+ " % name)

    def test_lr_c_auto_on_cv_and_fit(self):
        text, r = self.cv("--lr-c", "auto")
        grid = [1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1, 1.0, 10.0]
        for f in r["folds"]:
            self.assertEqual([s["c"] for s in f["lr_c_search"]], grid)
            best = max(f["lr_c_search"], key=lambda s: s["inner_auc"])
            self.assertEqual(f["lr_c"], best["c"])
        self.assertIn("lr C per fold (inner 3-fold cross-validation", text)
        model = os.path.join(self.dir, "lr.pt")
        sedtest.run("fit", "--corpus", self.corpus, "--model", "lr", "--tau", 1, "--eta", 0.5,
                    "--calibration", "temperature", "--lbfgs-max-iter", 40, "--lr-c", "auto",
                    "--threads", 1, "--out", model)
        meta = sedtest.model_metadata(model)
        auto = meta["lr_c_auto"]  # provenance keys sit at the top level
        self.assertIn(auto["chosen"], grid)
        self.assertEqual(meta["hyper_params"]["lr_c"], auto["chosen"])

    def test_bad_values_are_refused_before_training(self):
        train_sed = os.path.join(sedtest.BINARY_DIR, "bin", "train_sed")
        for args, message in [
                (["--features", "var"], "--features: expected 'all' or 'means', got 'var'"),
                (["--streams", "face"], "--streams: unknown stream 'face'"),
                (["--streams", "openface", "--report-streams"], "give at least 2 in --streams"),
                (["--lr-c", "x"], "--lr-c: expected a number > 0 or 'auto', got 'x'"),
                (["--model", "gru", "--lr-c", "auto"], "--lr-c auto applies to --model lr only"),
                (["--streams", "openface", "--export-folds", self.dir], "--export-folds cannot write")]:
            model = [] if "--model" in args else ["--model", "lr"]
            p = subprocess.run([train_sed, "cv", "--corpus", self.corpus, *model, *args],
                               capture_output=True, text=True)
            self.assertNotEqual(p.returncode, 0, args)
            self.assertIn(message, p.stderr, args)
        p = subprocess.run([train_sed, "sweep", "--corpus", self.corpus, "--lr-c", "auto",
                            "--state", os.path.join(self.dir, "state")], capture_output=True, text=True)
        self.assertNotEqual(p.returncode, 0)
        self.assertIn("--lr-c auto is a cv and fit option", p.stderr)


if __name__ == "__main__":
    unittest.main()
