"""Issue 12's `--protocol`: `train_sed cv --protocol paper --json F` records the preset and every
resolved setting, its per-fold history stops at the first epoch whose validation accuracy does not
beat the previous epoch's and keeps that epoch; a flag given beside the preset wins; `fit` records
the protocol in the model file; and the default is `sedmon`, named as ours."""

import json
import os
import shutil
import sys
import unittest

sys.path.insert(0, os.path.dirname(__file__))
import sedtest  # noqa: E402



class ProtocolTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.dir, cls.corpus = sedtest.small_corpus(interactions=8, seed=5, scale=0.2)

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.dir, ignore_errors=True)

    def cv(self, name, *flags):
        path = os.path.join(self.dir, name + ".json")
        text = sedtest.run("cv", "--corpus", self.corpus, "--model", "lstm", "--tau", "2", "--eta", "1",
                           "--threads", "1", "--hidden1", "8", "--json", path, *flags)
        with open(path) as f:
            return json.load(f), text

    def test_paper_preset_is_recorded_and_stops_at_the_first_decrease(self):
        report, text = self.cv("paper", "--protocol", "paper", "--max-epochs", "12")
        self.assertEqual(report["protocol"], "paper")
        self.assertIn("protocol paper", text)
        hp = report["hyper_parameters"]
        # The preset's values, as resolved (hidden1 and max_epochs were given as flags).
        self.assertEqual(hp["patience"], 0)
        self.assertFalse(hp["restore_best_weights"])
        self.assertEqual(hp["batch_size"], 32)
        self.assertEqual(hp["early_stop_metric"], "accuracy")
        self.assertEqual(hp["recurrent_activation"], "hard_sigmoid")
        self.assertFalse(hp["gru_reset_after"])
        self.assertEqual(hp["head"], "dense")
        # Keras's argmax decides a tie engaged; the label is read at t - eta, a block's end.
        self.assertEqual(hp["tie_rule"], "engaged")
        self.assertEqual(report["tie_rule"], "engaged")
        self.assertEqual(report["data"]["label_point"], "end")
        self.assertIn("decided engaged, --tie-rule", text)
        self.assertEqual(hp["hidden1"], 8)
        self.assertEqual(hp["max_epochs"], 12)
        self.assertEqual(report["calibration"], "none")
        self.assertAlmostEqual(report["validation_fraction"], 0.1)
        self.assertIn("test_ties", report)
        stopped_early = 0
        for fold in report["folds"]:
            h = fold["history"]
            acc = [e["val_accuracy"] for e in h["epochs"]]
            self.assertEqual(len(acc), h["stopped_epoch"])
            # every epoch but the last beat the one before it
            for e in range(1, len(acc) - 1):
                self.assertGreater(acc[e], acc[e - 1], "fold %d epoch %d" % (fold["fold"], e + 1))
            if len(acc) < 12:
                stopped_early += 1
                self.assertLessEqual(acc[-1], acc[-2], "fold %d stopped without a decrease" % fold["fold"])
            self.assertEqual(h["kept_epoch"], h["stopped_epoch"])
            self.assertFalse(h["restored_best_weights"])
        self.assertGreater(stopped_early, 0, "no fold stopped early: the rule was not exercised")

    def test_a_flag_beside_the_preset_wins(self):
        report, _ = self.cv("paper_b64", "--protocol", "paper", "--max-epochs", "2", "--batch-size", "64",
                            "--recurrent-activation", "sigmoid", "--calibration", "temperature",
                            "--label-point", "centre", "--tie-rule", "sed")
        hp = report["hyper_parameters"]
        self.assertEqual(report["data"]["label_point"], "centre")
        self.assertEqual(hp["tie_rule"], "sed")
        self.assertEqual(hp["batch_size"], 64)
        self.assertEqual(hp["recurrent_activation"], "sigmoid")
        self.assertEqual(hp["patience"], 0)  # still the preset's
        self.assertEqual(report["calibration"], "temperature")

    def test_default_is_sedmon(self):
        report, _ = self.cv("sedmon", "--max-epochs", "2", "--calibration", "temperature")
        self.assertEqual(report["protocol"], "sedmon")
        self.assertEqual(report["hyper_parameters"]["patience"], 10)
        self.assertTrue(report["hyper_parameters"]["restore_best_weights"])
        self.assertEqual(report["hyper_parameters"]["recurrent_activation"], "sigmoid")
        self.assertEqual(report["hyper_parameters"]["tie_rule"], "sed")
        self.assertEqual(report["data"]["label_point"], "centre")
        # Its calibration is Platt's: on this tiny corpus it may not fit a fold, and then the fold
        # says so and the run still finishes (tests/python/small_study_test.py).
        report, _ = self.cv("sedmon_platt", "--max-epochs", "2")
        self.assertEqual(report["calibration"], "platt")
        for fold in report["folds"]:
            self.assertTrue(fold["calibration"] == "platt" or fold["calibration"].startswith("failed: "))

    def test_fit_records_the_protocol_in_the_model(self):
        model = os.path.join(self.dir, "paper.pt")
        sedtest.run("fit", "--corpus", self.corpus, "--model", "gru", "--tau", "1", "--eta", "0", "--threads", "1",
                    "--protocol", "paper", "--max-epochs", "2", "--hidden1", "8", "--out", model)
        meta = sedtest.model_metadata(model)
        self.assertEqual(meta["protocol"]["name"], "paper")
        self.assertEqual(meta["protocol"]["calibration"], "none")
        self.assertEqual(meta["hyper_params"]["recurrent_activation"], "hard_sigmoid")
        self.assertFalse(meta["hyper_params"]["gru_reset_after"])
        self.assertEqual(meta["hyper_params"]["tie_rule"], "engaged")
        self.assertEqual(meta["data"]["label_point"], "end")

    def test_exclude_leaves_an_interaction_out(self):
        blocks = os.path.join(self.dir, "blocks.csv")
        sedtest.run("blocks", "--corpus", self.corpus, "--exclude", "u0002", "--out", blocks)
        with open(blocks) as f:
            ids = {line.split(",", 1)[0] for line in list(f)[1:]}
        self.assertNotIn("u0002", ids)
        self.assertIn("u0001", ids)
        with self.assertRaises(RuntimeError) as e:
            sedtest.run("blocks", "--corpus", self.corpus, "--exclude", "u9999", "--out", blocks)
        self.assertIn("--exclude u9999", str(e.exception))

    def test_unknown_protocol_is_refused(self):
        with self.assertRaises(RuntimeError) as e:
            sedtest.run("cv", "--corpus", self.corpus, "--protocol", "keras")
        self.assertIn("--protocol", str(e.exception))


if __name__ == "__main__":
    unittest.main()
