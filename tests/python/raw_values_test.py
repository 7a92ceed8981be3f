"""Issue 11's contract, as a robot integrator meets it: a client that sends the raw rows of an
interaction's openface.csv, opensmile.csv and robot.csv (columns named by Welcome.schema, no conversion
of its own) and the dialog values a robot derives from its own turns gets exactly the decisions of
`train_sed predict` on those files; with OpenFace 300 ms behind the other streams too; and 800 ms
behind a 0.5 s lateness, the late samples are counted and the session stays open.

Imports nothing from the training side: the files are read here with the csv module and the TurnTalk
tier with ElementTree, as a robot's own code would read its tools' output."""

import csv
import math
import os
import subprocess
import sys
import tempfile
import unittest
import xml.etree.ElementTree as ET

BIN = os.environ.get("SED_BINARY_DIR", "build")
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.environ.get("SED_PYTHON_DIR", os.path.join(BIN, "python")))  # the sedmon package

import sedtest  # noqa: E402  (test plumbing: paths, starting the daemon)
import sedmon  # noqa: E402
from sedmon import sed_pb2  # noqa: E402

ROBOT, OPENFACE, OPENSMILE, DIALOG = (sed_pb2.STREAM_ROBOT, sed_pb2.STREAM_OPENFACE, sed_pb2.STREAM_OPENSMILE,
                                      sed_pb2.STREAM_DIALOG)
DIALOG_HZ = 10.0  # the robot's dialog state, sampled like the corpus's (docs/corpus.md)


def run(*argv):
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def read_rows(path, delimiter):
    with open(path, newline="") as f:
        rows = list(csv.reader(f, delimiter=delimiter))
    header = [h.strip() for h in rows[0]]
    return [dict(zip(header, (v.strip() for v in r))) for r in rows[1:] if any(v.strip() for v in r)]


def robot_turns(eaf_path):
    """[(start_s, end_s, "Robot" | "User")] of the TurnTalk tier: what the robot knows of its dialog."""
    root = ET.parse(eaf_path).getroot()
    slots = {ts.get("TIME_SLOT_ID"): int(ts.get("TIME_VALUE")) for ts in root.iter("TIME_SLOT")}
    turns = []
    for tier in root.iter("TIER"):
        if tier.get("TIER_ID") != "TurnTalk":
            continue
        for a in tier.iter("ALIGNABLE_ANNOTATION"):
            turns.append((slots[a.get("TIME_SLOT_REF1")] / 1000.0, slots[a.get("TIME_SLOT_REF2")] / 1000.0,
                          a.find("ANNOTATION_VALUE").text))
    return turns


def dialog_samples(turns, begin, end):
    """robot_speaking, seconds into the robot's turn, seconds into the user's turn, at 10 Hz."""
    out = []
    for k in range(math.ceil(begin * DIALOG_HZ), math.ceil(end * DIALOG_HZ)):
        t = k / DIALOG_HZ
        robot, robot_s, user_s = False, 0.0, 0.0
        for start, stop, who in turns:
            if start <= t < stop:
                if who == "Robot":
                    robot, robot_s = True, max(robot_s, t - start)
                else:
                    user_s = max(user_s, t - start)
        out.append(sedmon.Sample(DIALOG, t, [1.0 if robot else 0.0, robot_s, user_s], 0))
    return out


def interaction_samples(folder, columns):
    """Every sample a robot would send for the interaction, from the raw files, by column name."""
    samples = []
    for r in read_rows(os.path.join(folder, "openface.csv"), ","):
        if float(r["success"]) == 0 or float(r.get("face_id", "0")) != 0:
            continue  # no face, or another person's face: no sample
        samples.append(sedmon.sample_from_row(OPENFACE, float(r["timestamp"]), r, columns[OPENFACE]))
    for r in read_rows(os.path.join(folder, "opensmile.csv"), ";"):
        samples.append(sedmon.sample_from_row(OPENSMILE, float(r["frameTime"]), r, columns[OPENSMILE]))
    for r in read_rows(os.path.join(folder, "robot.csv"), ","):
        s = sedmon.sample_from_row(ROBOT, float(r["timestamp"]), r, columns[ROBOT])
        if s.missing_mask != (1 << len(columns[ROBOT])) - 1:
            samples.append(s)
    times = [s.t for s in samples]
    samples += dialog_samples(robot_turns(os.path.join(folder, "annotator1.eaf")), min(times), max(times) + 1e-9)
    return samples


class RawValuesTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.dir = tempfile.mkdtemp(prefix="sedmon_raw_test_")
        train_sed = os.path.join(BIN, "bin", "train_sed")
        cls.corpus, cls.model = sedtest.small_lstm(cls.dir, tau=2)
        cls.interaction = sedtest.interactions(cls.corpus)[0]
        predictions = os.path.join(cls.dir, "offline.csv")
        run(train_sed, "predict", "--model", cls.model, "--corpus", cls.corpus, "--interaction", cls.interaction,
            "--out", predictions)
        with open(predictions, newline="") as f:
            cls.offline = [(float(r["t"]), float(r["p_sed"])) for r in csv.DictReader(f)]
        assert cls.offline, "predict wrote no decision"
        cls.daemon, cls.port, cls.log = sedtest.start_daemon(cls.model, os.path.join(cls.dir, "daemon.log"),
                                                             "--lateness-s", "0.5")

    @classmethod
    def tearDownClass(cls):
        sedtest.stop_daemon_and_clean(cls)

    def replay(self, openface_behind_s=0.0, batch_s=0.1):
        """Sends the interaction in time order of arrival: OpenFace's samples arrive openface_behind_s
        after the others of the same time. Returns (decisions, errors, goodbye, welcome)."""
        c = sedmon.Client.connect("127.0.0.1", self.port, robot_id="raw-test", session_id=self.interaction)
        columns = sedmon.schema_columns(c.welcome)
        samples = interaction_samples(os.path.join(self.corpus, self.interaction), columns)
        arrival = [(s.t + (openface_behind_s if s.stream == OPENFACE else 0.0), s.stream, i)
                   for i, s in enumerate(samples)]
        arrival.sort()  # each stream stays in its own order; streams interleave as they arrive
        decisions, errors = [], []
        batch, batch_end = [], None
        for when, _, i in arrival:
            if batch_end is not None and when >= batch_end:
                c.send_samples(batch)
                batch = []
            if not batch:
                batch_end = (math.floor(when / batch_s) + 1) * batch_s
            batch.append(samples[i])
            for m in c.messages(timeout=0.0):
                (decisions if m.HasField("decision") else errors).append(m)
        if batch:
            c.send_samples(batch)
        last, more_errors, goodbye = c.end()
        decisions = [m.decision for m in decisions] + last
        errors = [m.error for m in errors if m.HasField("error")] + more_errors
        c.close()
        return decisions, errors, goodbye, c.welcome

    def assert_offline(self, decisions, what):
        self.assertEqual(len(decisions), len(self.offline))
        for d, (t, p) in zip(decisions, self.offline):
            self.assertAlmostEqual(d.t, t, places=6)
            self.assertLessEqual(abs(d.p_sed - p), 1e-5, "t=%g" % t)
        print("[%s] %d decisions = predict's, max |dp| %.2g" % (
            what, len(decisions), max(abs(d.p_sed - p) for d, (_, p) in zip(decisions, self.offline))),
            file=sys.stderr)

    def test_welcome_names_columns_and_units(self):
        c = sedmon.Client.connect("127.0.0.1", self.port)
        columns = sedmon.schema_columns(c.welcome)
        c.close()
        self.assertEqual(columns[OPENFACE][:5], ["gaze_angle_x", "gaze_angle_y", "pose_Ry", "pose_Rx", "pose_Rz"])
        self.assertEqual(columns[OPENFACE][5], "AU01_r")
        self.assertEqual(columns[OPENSMILE][2], "pcm_loudness_sma")
        units = {s.stream: list(s.units) for s in c.welcome.schema}
        self.assertEqual(units[OPENFACE][5], "OpenFace AU intensity 0-5")
        self.assertEqual(c.welcome.lateness_s, 0.5)
        self.assertEqual(c.welcome.limits.max_lateness_s, 5.0)

    def test_raw_rows_give_the_offline_decisions(self):
        decisions, errors, goodbye, _ = self.replay()
        self.assertEqual([e.message for e in errors], [])
        self.assertEqual((goodbye.samples_rejected, goodbye.samples_late), (0, 0))
        self.assert_offline(decisions, "raw rows")

    def test_openface_300ms_behind_gives_the_same_decisions(self):
        decisions, errors, goodbye, _ = self.replay(openface_behind_s=0.3)
        self.assertEqual([e.message for e in errors], [])
        self.assertEqual((goodbye.samples_rejected, goodbye.samples_late), (0, 0))
        self.assert_offline(decisions, "openface 300 ms behind")

    def test_800ms_behind_a_half_second_lateness_counts_late_samples_and_stays_open(self):
        decisions, errors, goodbye, _ = self.replay(openface_behind_s=0.8)
        self.assertEqual(goodbye.reason, "end of session")
        self.assertEqual([e.message for e in errors], [])  # late samples are not errors
        self.assertGreater(goodbye.samples_late, 100)
        self.assertEqual(goodbye.samples_rejected, goodbye.samples_late)
        self.assertEqual(len(decisions), len(self.offline))  # the blocks exist, without those samples
        with open(self.log.name) as f:
            log = f.read()
        self.assertIn("event=late_samples", log)

    def test_corpus_dialog_csv_is_what_a_robot_derives_from_its_turns(self):
        """An oracle of this test's own for the product's dialog.csv (corpus synth, sedmon/dialog_csv.h,
        what sed_stream_test.py streams): the same times, and values within float rounding of the
        seconds into each turn derived here from the TurnTalk tier."""
        c = sedmon.Client.connect("127.0.0.1", self.port)
        columns = sedmon.schema_columns(c.welcome)
        c.close()
        folder = os.path.join(self.corpus, self.interaction)
        own = [s for s in interaction_samples(folder, columns) if s.stream == DIALOG]
        rows = read_rows(os.path.join(folder, "dialog.csv"), ",")
        self.assertGreater(len(own), 0)
        self.assertEqual(len(rows), len(own))
        for r, s in zip(rows, own):
            self.assertEqual(float(r["timestamp"]), s.t)
            for name, v in zip(columns[DIALOG], s.values):
                self.assertLessEqual(abs(float(r[name]) - v), 1e-5, "t=%g %s" % (s.t, name))
        self.assertGreater(sum(float(r[columns[DIALOG][0]]) for r in rows), 0)  # the robot spoke

    def test_values_already_divided_are_not_what_the_model_saw(self):
        """The guard against the old contract: AU intensities sent in [0, 1] change the decisions."""
        c = sedmon.Client.connect("127.0.0.1", self.port, session_id="scaled")
        columns = sedmon.schema_columns(c.welcome)
        samples = interaction_samples(os.path.join(self.corpus, self.interaction), columns)
        scaled = [(s, t, [v / 5 if s == OPENFACE and k >= 5 else v for k, v in enumerate(vals)], m)
                  for s, t, vals, m in sorted(samples, key=lambda x: (x.t, x.stream))]
        for k in range(0, len(scaled), 200):
            c.send_samples(scaled[k:k + 200])
        decisions, errors, _ = c.end()
        c.close()
        self.assertEqual(len(decisions), len(self.offline))
        self.assertGreater(max(abs(d.p_sed - p) for d, (_, p) in zip(decisions, self.offline)), 1e-3)


if __name__ == "__main__":
    unittest.main()
