"""Issue 11's "one pipeline": for every model kind, the p(SED) that `train_sed cv --predictions` reports
for a test window is the p(SED) that `train_sed predict` gives for that window with the fold's model
file (`cv --export-folds`): cross-validation scores its test folds through the exported function, not
through a second implementation of the network."""

import csv
import os
import shutil
import sys
import unittest

sys.path.insert(0, os.path.dirname(__file__))
import sedtest  # noqa: E402

TOLERANCE = 1e-5


def read(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


class CvEqualsPredictTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.dir, cls.corpus = sedtest.small_corpus(interactions=6, seed=11, scale=0.15)

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.dir, ignore_errors=True)

    def check(self, kind, *flags, name=None):
        out = os.path.join(self.dir, name or kind)
        folds = os.path.join(out, "folds")
        os.makedirs(out, exist_ok=True)
        cv_csv = os.path.join(out, "cv.csv")
        sedtest.run("cv", "--corpus", self.corpus, "--model", kind, "--tau", "2", "--eta", "1", "--folds", "3",
                    "--threads", "1", "--calibration", "temperature", "--predictions", cv_csv,
                    "--export-folds", folds, *flags)
        cv_rows = read(cv_csv)
        self.assertGreater(len(cv_rows), 50)
        compared = 0
        for fold in sorted({r["fold"] for r in cv_rows}):
            model = os.path.join(folds, "fold%d.pt" % (int(fold) + 1))  # the CSV counts folds from 0
            rows = [r for r in cv_rows if r["fold"] == fold]
            for interaction in sorted({r["interaction"] for r in rows}):
                p_csv = os.path.join(out, "predict_%s_%s.csv" % (fold, interaction))
                sedtest.run("predict", "--model", model, "--corpus", self.corpus, "--interaction", interaction,
                            "--out", p_csv)
                offline = {float(r["t"]): float(r["p_sed"]) for r in read(p_csv)}
                for r in rows:
                    if r["interaction"] != interaction:
                        continue
                    t = float(r["t"])
                    self.assertIn(t, offline, "%s fold %s %s t=%g has no predict twin" % (kind, fold, interaction, t))
                    self.assertLessEqual(abs(float(r["p_sed"]) - offline[t]), TOLERANCE,
                                         "%s fold %s %s t=%g" % (kind, fold, interaction, t))
                    compared += 1
        self.assertEqual(compared, len(cv_rows))

    def test_lr(self):
        self.check("lr")

    def test_dnn(self):
        self.check("dnn", "--max-epochs", "2", "--hidden1", "8", "--hidden2", "4")

    def test_gru(self):
        self.check("gru", "--max-epochs", "2", "--hidden1", "8", "--hidden2", "2")

    def test_lstm(self):
        self.check("lstm", "--max-epochs", "2", "--hidden1", "8", "--hidden2", "2")

    # The paper preset's readings (hard_sigmoid gates, GRU reset before W_hh, a Dense(2) head) are
    # exported and served as they were trained.
    def test_gru_paper_protocol(self):
        self.check("gru", "--protocol", "paper", "--max-epochs", "2", "--hidden1", "8", name="gru_paper")

    def test_lstm_paper_protocol(self):
        self.check("lstm", "--protocol", "paper", "--max-epochs", "2", "--hidden1", "8", name="lstm_paper")


if __name__ == "__main__":
    unittest.main()
