"""A small study with weak cues (issue 13): 24 interactions, `corpus synth --cue-strength 0.2`,
`train_sed cv` with its default settings (LSTM, 3 folds, Platt calibration on 10 % of the training
interactions: 2 of them) finishes with status 0 on seeds 1-5, and every fold whose calibration could
not be fitted is reported as such in the text and the JSON.

Nothing is capped: the epochs, patience and calibration are cv's defaults. The interactions are
shortened (--duration-scale 0.15, about 1 min each) so that the five runs take about 30 s of CPU;
with 2 validation interactions per fold, Platt's fit fails on some folds of this corpus (folds of
seeds 1 and 2 here), so the test also asserts that at least one failure was seen: the path it is
about is taken, not only hoped for."""
import json
import os
import re
import shutil
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.dirname(__file__))
import sedtest  # noqa: E402


class SmallStudyTest(unittest.TestCase):
    def test_cv_with_default_settings_finishes_and_reports_failed_calibrations(self):
        d = tempfile.mkdtemp(prefix="sedmon_small_study_")
        self.addCleanup(shutil.rmtree, d, True)
        corpus = os.path.join(d, "corpus")
        sedtest.run("corpus", "synth", "--out", corpus, "--interactions", 24, "--seed", 1,
                    "--duration-scale", 0.15, "--cue-strength", 0.2)
        failed_seen = 0
        for seed in range(1, 6):
            report = os.path.join(d, "cv_%d.json" % seed)
            # sedtest.run raises on a non-zero exit status.
            text = sedtest.run("cv", "--corpus", corpus, "--seed", seed, "--threads", 1, "--json", report)
            with open(report) as f:
                r = json.load(f)
            self.assertEqual(r["calibration"], "platt")
            self.assertEqual(r["folds_count"], 3)
            failed = [f for f in r["folds"] if f["calibration"].startswith("failed: ")]
            self.assertEqual(r["calibration_failed_folds"], len(failed), "seed %d" % seed)
            for f in r["folds"]:
                self.assertIn(f["calibration"], ["platt"] + [g["calibration"] for g in failed])
            for f in failed:
                self.assertIn("--calibration temperature|none", f["calibration"])
                # Uncalibrated: p = sigmoid(z1 - z0), decided at 0.5, where the calibrated model's
                # threshold would have put the same decisions.
                self.assertEqual(f["calibration_params"], {"a": 1.0, "b": 0.0})
                self.assertEqual(f["threshold"], 0.5)
                self.assertIn("fold %d: calibration: %s" % (f["fold"] + 1, f["calibration"]), text)
                row = re.search(r"^ +%d .* FAILED( |$)" % (f["fold"] + 1), text, re.M)
                self.assertIsNotNone(row, text)
            if failed:
                self.assertIn("calibration failed on %d of 3 folds" % len(failed), text)
            failed_seen += len(failed)
            # Baselines and intervals beside the model, whatever happened to the calibration.
            for name in ("chance", "time", "best_feature", "means_lr"):
                self.assertIn(name, r["baselines"])
                self.assertIn("auc", r["baselines"][name]["intervals"])
            self.assertTrue(r["baselines"]["best_feature"]["chosen"][0]["feature"])
            iv = r["intervals"]
            self.assertEqual(iv["resamples"], 1000)
            for metric in ("auc", "balanced_accuracy", "f1"):
                m = iv["model"][metric]
                self.assertLessEqual(m["lo"], m["estimate"], metric)
                self.assertLessEqual(m["estimate"], m["hi"], metric)
            # k-fold: the AUC of pairs within one fold, a weighted mean of the fold AUCs.
            self.assertEqual(iv["auc_pairs"], "within each fold")
            fold_aucs = [f["auc"] for f in r["folds"]]
            self.assertGreaterEqual(iv["model"]["auc"]["estimate"], min(fold_aucs) - 1e-9)
            self.assertLessEqual(iv["model"]["auc"]["estimate"], max(fold_aucs) + 1e-9)
            self.assertEqual(iv["model_minus_best_baseline"]["baseline"], r["baselines"]["best"])
            verdict = "beats" if iv["beats_best_baseline"] else "does not beat"
            self.assertIn("summary: the model %s the best baseline (%s)" % (verdict, r["baselines"]["best"]), text)
            a, diff = iv["model"]["auc"], iv["model_minus_best_baseline"]["auc"]
            print("seed %d: %d of 3 folds uncalibrated; model auc %.3f [%.3f, %.3f]; best baseline %s, "
                  "difference %+.3f [%+.3f, %+.3f]" % (seed, len(failed), a["estimate"], a["lo"], a["hi"],
                                                      r["baselines"]["best"], diff["estimate"], diff["lo"], diff["hi"]),
                  file=sys.stderr)
        self.assertGreater(failed_seen, 0, "no fold failed calibration: the path was not exercised")

    def test_folds_loo_on_12_interactions(self):
        d = tempfile.mkdtemp(prefix="sedmon_loo_")
        self.addCleanup(shutil.rmtree, d, True)
        corpus = os.path.join(d, "corpus")
        sedtest.run("corpus", "synth", "--out", corpus, "--interactions", 12, "--seed", 2,
                    "--duration-scale", 0.15)
        report = os.path.join(d, "loo.json")
        text = sedtest.run("cv", "--corpus", corpus, "--model", "lr", "--tau", 1, "--eta", 0.5,
                           "--folds", "loo", "--threads", 1, "--json", report)
        with open(report) as f:
            r = json.load(f)
        self.assertEqual(r["fold_scheme"], "leave-one-interaction-out")
        self.assertEqual(len(r["folds"]), 12)
        self.assertEqual(sorted(f["test_interactions"][0] for f in r["folds"]),
                         ["u%04d" % i for i in range(1, 13)])
        for f in r["folds"]:
            self.assertNotIn(f["test_interactions"][0], f["train_interactions"] + f["validation_interactions"])
        self.assertIn("leave-one-interaction-out (12 folds)", text)
        with self.assertRaises(RuntimeError) as e:
            sedtest.run("cv", "--corpus", corpus, "--folds", "lo")
        self.assertIn("expected a number or 'loo'", str(e.exception))


if __name__ == "__main__":
    unittest.main()
