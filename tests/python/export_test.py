"""An exported model run by Python's torch.jit.load on windows built from `train_sed blocks` gives
the p(SED) that `train_sed predict` gives (max |dp| <= 1e-5), for a feed-forward and a recurrent
model (issue 4)."""
import csv
import json
import os
import sys
import unittest

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(__file__))
import sedtest  # noqa: E402


class ExportTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.dir, cls.corpus = sedtest.small_corpus(interactions=6, seed=3, scale=0.2)
        cls.blocks_csv = os.path.join(cls.dir, "blocks.csv")
        sedtest.run("blocks", "--corpus", cls.corpus, "--out", cls.blocks_csv)
        cls.blocks = sedtest.read_blocks(cls.blocks_csv)

    def check(self, model, tau, eta):
        path = os.path.join(self.dir, f"{model}.pt")
        sedtest.run("fit", "--corpus", self.corpus, "--model", model, "--tau", tau, "--eta", eta,
                    "--max-epochs", 2, "--calibration", "temperature", "--out", path)
        pred_csv = os.path.join(self.dir, f"{model}.csv")
        sedtest.run("predict", "--model", path, "--corpus", self.corpus, "--out", pred_csv)
        rows = list(csv.DictReader(open(pred_csv)))
        extra = {"metadata.json": ""}
        m = torch.jit.load(path, _extra_files=extra)
        meta = json.loads(extra["metadata.json"])
        T = meta["window_blocks"]
        self.assertEqual(T, int(round(tau / 0.5)) + 1)
        self.assertEqual(len(meta["feature_names"]), 96)
        for key in ("tau", "eta", "threshold", "kind", "hyper_params", "training_metrics", "corpus",
                    "sedmon_version", "block_seconds"):
            self.assertIn(key, meta)
        worst, n = 0.0, 0
        for interaction, blocks in self.blocks.items():
            windows = sedtest.all_windows(blocks, T)
            ours = [r for r in rows if r["interaction"] == interaction]
            self.assertEqual([float(r["t"]) for r in ours], [w[0] for w in windows])
            if not windows:
                continue
            x = torch.tensor(np.array([w[1] for w in windows], dtype=np.float32))
            with torch.no_grad():
                p = m(x).numpy()
            dp = np.abs(p - np.array([float(r["p_sed"]) for r in ours]))
            worst = max(worst, float(dp.max()))
            n += len(windows)
        print(f"{model}: {n} windows, max |dp| = {worst:.2e}")
        self.assertGreater(n, 0)
        self.assertLessEqual(worst, 1e-5)

    def test_dnn(self):
        self.check("dnn", 1.0, 0.5)

    def test_lstm(self):
        self.check("lstm", 2.0, 1.0)

    def test_lr(self):
        self.check("lr", 0.5, 0.0)


if __name__ == "__main__":
    unittest.main()
