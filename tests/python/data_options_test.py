"""Issue 12's data-side options (docs/models.md, "What the paper leaves open"): `--dialog
utterance-duration` gives the authors' dialog values (one per block inside an utterance, the whole
utterance's length, missing outside one); `--label-point end` and `--tbd-cut span` change the labels
the way the authors' code reads them; reports and model files record all three; a model fitted on
utterance durations tells the robot so (Welcome.dialog_features), and sed_replay, sending what the
Welcome asks for, gets `train_sed predict`'s decisions."""

import csv
import json
import math
import os
import shutil
import subprocess
import sys
import unittest

sys.path.insert(0, os.path.dirname(__file__))
import sedtest  # noqa: E402

# Block feature columns (after the 6 leading ones): the 48 means, then the 48 variances.
ROBOT_SPEAKING, ROBOT_DURATION, USER_DURATION = 45, 46, 47
DIALOG = (ROBOT_SPEAKING, ROBOT_DURATION, USER_DURATION)


def mean(block, f):
    return block[f]


def var(block, f):
    return block[48 + f]



class DataOptionsTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.dir, cls.corpus = sedtest.small_corpus(interactions=6, seed=11, scale=0.25)

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.dir, ignore_errors=True)

    def blocks(self, name, *flags):
        path = os.path.join(self.dir, name + ".csv")
        sedtest.run("blocks", "--corpus", self.corpus, "--threads", "1", "--out", path, *flags)
        return sedtest.read_blocks(path)

    def test_utterance_duration_is_constant_per_utterance_and_missing_between(self):
        ours = self.blocks("elapsed")
        theirs = self.blocks("utterance", "--dialog", "utterance-duration")
        self.assertEqual(ours.keys(), theirs.keys())
        missing = present = 0
        for iid in ours:
            self.assertEqual(len(ours[iid]), len(theirs[iid]))
            for (t, _, _, _), (_, _, _, b) in zip(ours[iid], theirs[iid]):
                if math.isnan(mean(b, ROBOT_DURATION)):
                    missing += 1  # between utterances: all six dialog values missing
                    self.assertTrue(all(math.isnan(g(b, f)) for f in DIALOG for g in (mean, var)))
                    continue
                present += 1
                for f in DIALOG:  # one sample per block: no variance
                    self.assertEqual(var(b, f), 0.0, "t=%g" % t)
                if mean(b, ROBOT_SPEAKING) == 1.0:
                    self.assertEqual(mean(b, USER_DURATION), 0.0)
                    self.assertGreater(mean(b, ROBOT_DURATION), 0.0)
                else:
                    self.assertEqual(mean(b, ROBOT_DURATION), 0.0)
                    self.assertGreater(mean(b, USER_DURATION), 0.0)
        self.assertGreater(missing, 0)
        self.assertGreater(present, 0)

    def test_label_point_and_tbd_cut_change_the_labels_only(self):
        centre = self.blocks("centre")
        end = self.blocks("end", "--label-point", "end")
        span = self.blocks("span", "--tbd-cut", "span")
        changed = 0
        for iid in centre:
            for (t, u, l, f), (t2, u2, l2, f2) in zip(centre[iid], end[iid]):
                self.assertEqual(t, t2)
                self.assertEqual([x for x in f if not math.isnan(x)], [x for x in f2 if not math.isnan(x)])
                changed += (l != l2)
        self.assertGreater(changed, 0, "the end point changed no label: the option did nothing")
        # A span cut only removes usable blocks.
        usable_centre = sum(u for b in centre.values() for (_, u, _, _) in b)
        usable_span = sum(u for b in span.values() for (_, u, _, _) in b)
        self.assertLessEqual(usable_span, usable_centre)
        for iid in centre:
            for (_, u, l, _), (_, u2, l2, _) in zip(centre[iid], span[iid]):
                if u2:
                    self.assertTrue(u)
                    self.assertEqual(l, l2)

    def test_reports_and_models_record_the_reading_and_replay_follows_the_model(self):
        report = os.path.join(self.dir, "cv.json")
        sedtest.run("cv", "--corpus", self.corpus, "--model", "lr", "--tau", "1", "--eta", "0", "--threads", "1",
                    "--calibration", "temperature", "--dialog", "utterance-duration", "--label-point", "end",
                    "--tbd-cut", "span", "--json", report)
        with open(report) as f:
            data = json.load(f)["data"]
        self.assertEqual((data["dialog_features"], data["label_point"], data["tbd_cut"]),
                         ("utterance-duration", "end", "span"))

        model = os.path.join(self.dir, "lstm_utt.pt")
        sedtest.run("fit", "--corpus", self.corpus, "--model", "lstm", "--tau", "2", "--eta", "1", "--threads", "1",
                    "--max-epochs", "2", "--hidden1", "8", "--calibration", "temperature",
                    "--dialog", "utterance-duration", "--out", model)
        meta = sedtest.model_metadata(model)
        self.assertEqual(meta["dialog_features"], "utterance-duration")
        self.assertEqual(meta["data"]["dialog_features"], "utterance-duration")

        iid = sedtest.interactions(self.corpus)[0]
        offline_csv = os.path.join(self.dir, "offline.csv")
        sedtest.run("predict", "--model", model, "--corpus", self.corpus, "--interaction", iid, "--out", offline_csv)
        with open(offline_csv, newline="") as f:
            offline = [(float(r["t"]), float(r["p_sed"])) for r in csv.DictReader(f)]
        self.assertTrue(offline)

        daemon, port, log = sedtest.start_daemon(model, os.path.join(self.dir, "daemon.log"))
        try:
            online_csv = os.path.join(self.dir, "online.csv")
            p = subprocess.run([os.path.join(sedtest.BINARY_DIR, "bin", "sed_replay"), "--corpus", self.corpus,
                                "--interaction", iid, "--speed", "max", "--connect", "127.0.0.1:%d" % port,
                                "--quiet", "--out", online_csv], capture_output=True, text=True, timeout=120)
            self.assertEqual(p.returncode, 0, p.stderr)
        finally:
            daemon.terminate()
            daemon.wait(timeout=10)
            log.close()
        with open(online_csv, newline="") as f:
            online = [(float(r["t"]), float(r["p_sed"])) for r in csv.DictReader(f)]
        self.assertEqual(len(online), len(offline))
        for (t, p), (t2, p2) in zip(online, offline):
            self.assertAlmostEqual(t, t2, places=6)
            self.assertLessEqual(abs(p - p2), 1e-5, "t=%g" % t)


    def test_unknown_values_are_refused_with_the_choices(self):
        with self.assertRaises(RuntimeError) as e:
            sedtest.run("blocks", "--corpus", self.corpus, "--dialog", "words", "--out", os.path.join(self.dir, "x"))
        self.assertIn("utterance-duration", str(e.exception))
        with self.assertRaises(RuntimeError) as e:
            sedtest.run("blocks", "--corpus", self.corpus, "--label-point", "start",
                        "--out", os.path.join(self.dir, "x"))
        self.assertIn("centre", str(e.exception))


if __name__ == "__main__":
    unittest.main()
