"""What every cv, sweep and fit report records of its run and corpus (sedmon/run_info.h,
sedmon/corpus_provenance.h): the commit train_sed was built from, the UTC start, wall seconds, training
threads, the host's cores and the load average at the start and end; the corpus's name and whether it is
synthetic (corpus synth's corpus.json), and null where nothing says (a corpus without corpus.json). One
tiny corpus, a 2-epoch DNN; about 4 s."""
import json
import os
import re
import shutil
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.dirname(__file__))
import sedtest  # noqa: E402

COMMIT = re.compile(r"^([0-9a-f]{7,40}(-dirty)?|unknown)$")
SMALL = ["--model", "dnn", "--tau", 1, "--eta", 0, "--max-epochs", 2, "--hidden1", 8, "--hidden2", 4,
         "--train-threads", 1, "--calibration", "none"]


class RunRecordTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.dir = tempfile.mkdtemp(prefix="sedmon_run_record_")
        cls.corpus = os.path.join(cls.dir, "tiny")
        sedtest.run("corpus", "synth", "--out", cls.corpus, "--interactions", 4, "--duration-scale", 0.1,
                    "--threads", 1)

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.dir, ignore_errors=True)

    def check_run(self, run, threads=1):
        self.assertRegex(run["commit"], COMMIT)
        self.assertRegex(run["started_utc"], r"^\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ$")
        self.assertGreater(run["wall_seconds"], 0)
        self.assertEqual(run["train_threads"], threads)
        self.assertEqual(run["host_cores"], os.cpu_count())
        for when in ("start", "end"):
            self.assertEqual(len(run["load_average"][when]), 3)

    def test_cv_report(self):
        r = json.loads(sedtest.run("cv", "--corpus", self.corpus, *SMALL, "--folds", 2, "--draws", 1,
                                   "--json", "-"))
        self.check_run(r["run"])
        self.assertIs(r["corpus"]["synthetic"], True)
        self.assertEqual(r["corpus"]["name"], "tiny")
        self.assertIn("label_point", r["data"])  # the data options, beside the run

    def test_sweep_report_and_its_cells(self):
        r = json.loads(sedtest.run("sweep", "--corpus", self.corpus, *SMALL, "--folds", 2, "--draws", 1,
                                   "--state", os.path.join(self.dir, "state"), "--json", "-"))
        self.check_run(r["run"])  # the sweep's own run, and each cell's
        cell = r["cells"][0]
        self.check_run(cell["run"])
        self.assertIs(cell["corpus"]["synthetic"], True)
        self.assertEqual(r["caption"], "synthetic corpus, protocol sedmon, 1 seed")

    def test_fit_model_and_a_corpus_that_does_not_say(self):
        # A copy of the corpus without corpus.json: nothing says it is synthetic, and the model says so.
        recorded = os.path.join(self.dir, "recorded")
        shutil.copytree(self.corpus, recorded)
        os.remove(os.path.join(recorded, "corpus.json"))
        model = os.path.join(self.dir, "m.pt")
        sedtest.run("fit", "--corpus", recorded, *SMALL, "--out", model)
        meta = sedtest.model_metadata(model)
        self.check_run(meta["run"])
        self.assertIsNone(meta["corpus"]["provenance"]["synthetic"])
        self.assertEqual(meta["corpus"]["provenance"]["name"], "recorded")


if __name__ == "__main__":
    unittest.main()
