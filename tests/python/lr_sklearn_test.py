"""Our logistic regression against scikit-learn's on the same windows, the same folds and the same
training-only normalisation, each solver against scikit-learn's same solver, both solved to a tight
tolerance: AUC within 0.001 per fold, and every fold converged (issues 4 and 25).
- `--lr-solver lbfgs` against LogisticRegression(solver='lbfgs'): the intercept is not penalised;
- `--lr-solver liblinear` against solver='liblinear' with dual=True (the method sedmon implements)
  and dual=False (scikit-learn 0.20's default): the intercept is penalised, intercept_scaling 1."""
import json
import os
import sys
import unittest

import numpy as np
from sklearn.linear_model import LogisticRegression
from sklearn.metrics import roc_auc_score

sys.path.insert(0, os.path.dirname(__file__))
import sedtest  # noqa: E402

TAU_BLOCKS, ETA_BLOCKS = 3, 1  # tau = 1 s, eta = 0.5 s
AUC_TOLERANCE = 0.001


class LogisticRegressionTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.dir, cls.corpus = sedtest.small_corpus()
        blocks_csv = os.path.join(cls.dir, "blocks.csv")
        sedtest.run("blocks", "--corpus", cls.corpus, "--out", blocks_csv)
        cls.blocks = sedtest.read_blocks(blocks_csv)

    def cv(self, *solver_flags):
        report = os.path.join(self.dir, "cv_%s.json" % "_".join(str(f).strip("-") for f in solver_flags))
        sedtest.run("cv", "--corpus", self.corpus, "--model", "lr", "--tau", 1, "--eta", 0.5,
                    "--calibration", "none", *solver_flags, "--json", report)
        cv = json.load(open(report))
        self.assertEqual(len(cv["folds"]), 3)
        return cv

    def fold_data(self, fold):
        blocks = self.blocks

        def windows(ids):
            x, y = [], []
            for i in ids:
                for _, label, w in sedtest.labelled_windows(blocks[i], TAU_BLOCKS, ETA_BLOCKS):
                    x.append(np.array(w, dtype=np.float64).reshape(-1))
                    y.append(label)
            return np.array(x), np.array(y)

        # Normalisation from the training folds (training + validation interactions), usable
        # blocks only; std of the imputed data; constant features get 1.
        stats_ids = fold["train_interactions"] + fold["validation_interactions"]
        feats = np.array([b[3] for i in stats_ids for b in blocks[i] if b[1]], dtype=np.float64)
        mean = np.nanmean(feats, axis=0)
        mean = np.where(np.isnan(mean), 0.0, mean)
        imputed = np.where(np.isnan(feats), mean, feats)
        std = imputed.std(axis=0)
        std = np.where(std > 1e-6, std, 1.0)

        def prepare(x):
            x = x.reshape(len(x), TAU_BLOCKS, 96)
            x = np.where(np.isnan(x), mean, x)
            return ((x - mean) / std).reshape(len(x), -1)

        x_train, y_train = windows(fold["train_interactions"])
        x_test, y_test = windows(fold["test_interactions"])
        self.assertEqual(len(x_train), fold["train_windows"])
        self.assertEqual(len(x_test), fold["test_windows"])
        return prepare(x_train), y_train, prepare(x_test), y_test

    def check(self, cv, name, make_sklearn):
        for fold in cv["folds"]:
            history = fold["history"]
            self.assertTrue(history["converged"], "fold %d did not converge: %s" % (fold["fold"], history))
            x_train, y_train, x_test, y_test = self.fold_data(fold)
            sk = make_sklearn()
            sk.fit(x_train, y_train)
            auc = roc_auc_score(y_test, sk.decision_function(x_test))
            print(f"{name} fold {fold['fold']}: ours AUC {fold['auc']:.5f} ({history['iterations']} "
                  f"iterations, max|grad| {history['grad_max_abs']:.1e}), scikit-learn {auc:.5f}")
            self.assertLess(abs(auc - fold["auc"]), AUC_TOLERANCE)

    def test_lbfgs_matches_sklearn_lbfgs(self):
        cv = self.cv("--lr-solver", "lbfgs", "--lbfgs-max-iter", 2000)
        self.assertEqual(cv["folds"][0]["history"]["solver"], "lbfgs-strong-wolfe-float64")
        self.check(cv, "lbfgs", lambda: LogisticRegression(C=1.0, class_weight="balanced", solver="lbfgs",
                                                           max_iter=10000, tol=1e-8))

    def test_liblinear_matches_sklearn_liblinear_dual_and_primal(self):
        cv = self.cv("--lr-solver", "liblinear", "--liblinear-tol", 1e-6, "--liblinear-max-iter", 5000)
        self.assertEqual(cv["folds"][0]["history"]["solver"], "liblinear-dual-cd")
        for dual in (True, False):
            self.check(cv, "liblinear dual=%s" % dual,
                       lambda: LogisticRegression(C=1.0, class_weight="balanced", solver="liblinear",
                                                  dual=dual, max_iter=100000, tol=1e-8, random_state=0))

    def test_paper_preset_uses_liblinear_and_says_whether_it_converged(self):
        cv = self.cv("--protocol", "paper")
        hp = cv["hyper_parameters"]
        self.assertEqual((hp["lr_solver"], hp["liblinear_max_iter"], hp["liblinear_tol"]),
                         ("liblinear", 100, 1e-4))
        for fold in cv["folds"]:
            h = fold["history"]
            self.assertEqual(h["solver"], "liblinear-dual-cd")
            self.assertEqual(h["converged"], h["dual_max_violation"] < 1e-4)


if __name__ == "__main__":
    unittest.main()
