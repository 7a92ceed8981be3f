"""Our logistic regression against scikit-learn's LogisticRegression(C=1, class_weight='balanced')
on the same windows, the same folds and the same training-only normalisation: AUC within 0.01 per
fold (issue 4)."""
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


class LogisticRegressionTest(unittest.TestCase):
    def test_auc_matches_sklearn_on_every_fold(self):
        d, corpus = sedtest.small_corpus()
        report = os.path.join(d, "cv.json")
        sedtest.run("cv", "--corpus", corpus, "--model", "lr", "--tau", 1, "--eta", 0.5,
                    "--calibration", "none", "--json", report)
        blocks_csv = os.path.join(d, "blocks.csv")
        sedtest.run("blocks", "--corpus", corpus, "--out", blocks_csv)
        blocks = sedtest.read_blocks(blocks_csv)
        cv = json.load(open(report))
        self.assertEqual(len(cv["folds"]), 3)
        for fold in cv["folds"]:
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
            sk = LogisticRegression(C=1.0, class_weight="balanced", max_iter=10000, tol=1e-8)
            sk.fit(prepare(x_train), y_train)
            auc = roc_auc_score(y_test, sk.decision_function(prepare(x_test)))
            print(f"fold {fold['fold']}: ours AUC {fold['auc']:.4f}, scikit-learn {auc:.4f}")
            self.assertLess(abs(auc - fold["auc"]), 0.01)


if __name__ == "__main__":
    unittest.main()
