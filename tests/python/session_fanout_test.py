"""sed_stream's several sessions (tools/live/session_fanout.h, issue 24 part 5), end to end into a
real sed_daemon, with growing files written by sed_stream_test.py's writer process:

--per-face: a two-person openface.csv built here (face 0: u0001's OpenFace rows, face 1: u0002's,
interleaved frame by frame as OpenFace's multi-face output is) with u0001's other files gives two
sessions, ID-face0 and ID-face1, of one robot, each equal (decisions, p_sed within 1e-5) to
`train_sed predict --face-id N` on the same finished files; the two differ (the faces are not mixed).

--watch DIR: two recording folders created one after the other while watching are two sessions
named after the folders, each equal to predict on the interaction it holds; a folder there before
the start is not followed."""

import csv
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import unittest

BIN = os.environ.get("SED_BINARY_DIR", "build")
HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
import sedtest  # noqa: E402

SED_STREAM = os.path.join(BIN, "bin", "sed_stream")
TRAIN_SED = os.path.join(BIN, "bin", "train_sed")
WRITER = os.path.join(HERE, "sed_stream_test.py")  # its --write mode: a tool writing its files
FILES = ("openface.csv", "opensmile.csv", "robot.csv", "dialog.csv")
SPEED = 40


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def slurp(path):
    with open(path) as f:
        return f.read()


def predict(model, corpus, out, *flags):
    subprocess.run([TRAIN_SED, "predict", "--model", model, "--corpus", corpus, "--out", out, *flags],
                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    rows = {}
    for r in read_csv(out):
        rows.setdefault(r["interaction"], []).append((float(r["t"]), float(r["p_sed"])))
    return rows


def two_faces(first, second, out):
    """OpenFace's multi-face output of two people: `first`'s rows as face 0 and `second`'s as face 1,
    in timestamp order (face 0 first within a frame), as FeatureExtraction writes a frame's faces.
    Face 1 leaves 5 s before face 0 (its rows end there), as a person walking away; its rows do not
    go past face 0's end: a face stream that outlasts dialog.csv gets DIALOG values offline (predict
    derives them from the ELAN turns for every block) that the live session does not have, with one
    face as with two (docs/daemon.md, "Not done yet")."""
    rows = []
    header = None
    end = None
    for face, path in enumerate((first, second)):
        with open(path) as f:
            lines = f.read().splitlines()
        header = [h.strip() for h in lines[0].split(",")]
        fi, ti = header.index("face_id"), header.index("timestamp")
        for line in lines[1:]:
            fields = [x.strip() for x in line.split(",")]
            fields[fi] = str(face)
            if end is None or float(fields[ti]) <= end:
                rows.append((float(fields[ti]), face, fields))
        end = max(r[0] for r in rows) - 5.0  # face 1 leaves 5 s before face 0
    rows.sort(key=lambda r: (r[0], r[1]))
    with open(out, "w") as f:
        f.write(", ".join(header) + "\n")
        for _, _, fields in rows:
            f.write(", ".join(fields) + "\n")


class SessionFanoutTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.dir = tempfile.mkdtemp(prefix="sedmon_fanout_test_")
        cls.corpus, cls.model = sedtest.small_lstm(cls.dir, tau=2)
        cls.offline = predict(cls.model, cls.corpus, os.path.join(cls.dir, "offline.csv"))
        # The two-person recording, as a corpus of one interaction for predict.
        cls.pair_corpus = os.path.join(cls.dir, "pair_corpus")
        cls.pair = os.path.join(cls.pair_corpus, "pair")
        os.makedirs(cls.pair)
        u1 = os.path.join(cls.corpus, "u0001")
        for name in os.listdir(u1):
            if name != "openface.csv":
                shutil.copy(os.path.join(u1, name), cls.pair)
        two_faces(os.path.join(u1, "openface.csv"), os.path.join(cls.corpus, "u0002", "openface.csv"),
                  os.path.join(cls.pair, "openface.csv"))
        cls.faces = [predict(cls.model, cls.pair_corpus, os.path.join(cls.dir, "face%d.csv" % n),
                             "--face-id", str(n))["pair"] for n in (0, 1)]
        cls.daemon, cls.port, cls.log = sedtest.start_daemon(cls.model, os.path.join(cls.dir, "daemon.log"))

    @classmethod
    def tearDownClass(cls):
        sedtest.stop_daemon_and_clean(cls)

    def writer(self, src, dst, seed=7):
        return subprocess.Popen([sys.executable, WRITER, "--write", src, dst, str(SPEED), json.dumps({}), str(seed)])

    def assert_equal_decisions(self, rows, offline, what):
        live_t = [float(r["t"]) for r in rows]
        offline_t = [t for t, _ in offline]
        self.assertEqual(len(rows), len(offline), "%s: live t %s, offline t %s (only live: %s, only offline: %s)" % (
            what, live_t[:2] + live_t[-2:], offline_t[:2] + offline_t[-2:], sorted(set(live_t) - set(offline_t)),
            sorted(set(offline_t) - set(live_t))))
        self.assertGreater(len(rows), 0, what)
        for r, (t, p) in zip(rows, offline):
            self.assertAlmostEqual(float(r["t"]), t, places=6, msg=what)
            self.assertLessEqual(abs(float(r["p_sed"]) - p), 1e-5, "%s t=%g" % (what, t))

    def test_per_face_gives_one_session_per_face_equal_to_predict_face_id(self):
        # The faces are different people: predict's decisions differ, so mixing them up would show.
        self.assertNotEqual([p for _, p in self.faces[0]], [p for _, p in self.faces[1]])
        dst = tempfile.mkdtemp(prefix="live_", dir=self.dir)
        out = os.path.join(dst, "decisions.csv")
        err_path = os.path.join(dst, "sed_stream.err")
        with open(err_path, "w") as err:
            bridge = subprocess.Popen(
                [SED_STREAM, "--daemon", "127.0.0.1:%d" % self.port, "--per-face", "--session", "lab",
                 "--robot-id", "pepper-1", "--csv", out, "--exit-at-eof", "--idle-ms", "1500",
                 *["--%s=%s" % (f[:-4], os.path.join(dst, f)) for f in FILES]], stderr=err, stdout=subprocess.PIPE,
                text=True)
        time.sleep(0.2)
        writer = self.writer(self.pair, dst)
        self.assertEqual(writer.wait(timeout=120), 0)
        stdout, _ = bridge.communicate(timeout=120)
        stderr = slurp(err_path)
        self.assertEqual(bridge.returncode, 0, stderr)
        for n in (0, 1):
            path = os.path.join(dst, "decisions.face%d.csv" % n)
            rows = read_csv(path)
            self.assertEqual({r["session"] for r in rows}, {"lab-face%d" % n}, stderr)
            self.assert_equal_decisions(rows, self.faces[n], "face %d: %s" % (n, stderr))
            self.assertRegex(stderr, r"goodbye \(session lab-face%d\): end of session \(%d decisions" % (n, len(rows)))
            # Each printed decision says its session: two sessions share stdout.
            self.assertEqual(len(re.findall(r"^lab-face%d t=" % n, stdout, re.M)), len(rows))
            # The face leaves before the recording ends (robot.csv goes on): its OpenFace stream goes
            # absent, a notice, not an error.
            self.assertIn("session lab-face%d: stream openface absent" % n, stderr)
            # Its totals say whose they are: every face's session reads the same files.
            self.assertRegex(stderr, r"session lab-face%d: openface \S+: \d+ rows, \d+ samples" % n)
        self.assertIn("2 sessions: 0 failed", stderr)
        self.assertFalse(os.path.exists(out))  # one file per face, none under the plain name

    def test_a_face_beyond_max_sessions_is_not_followed_and_the_exit_code_says_it(self):
        dst = tempfile.mkdtemp(prefix="live_", dir=self.dir)
        for f in FILES:
            shutil.copy(os.path.join(self.pair, f), dst)  # the finished files
        out = os.path.join(dst, "decisions.csv")
        p = subprocess.run([SED_STREAM, "--daemon", "127.0.0.1:%d" % self.port, "--per-face", "--session", "lab",
                            "--csv", out, "--quiet", "--exit-at-eof", "--idle-ms", "300", "--max-sessions", "1",
                            *["--%s=%s" % (f[:-4], os.path.join(dst, f)) for f in FILES]],
                           capture_output=True, text=True, timeout=120)
        self.assertEqual(p.returncode, 1, p.stderr)
        self.assertRegex(p.stderr, r"openface.csv:\d+: face 1 is not followed: 1 sessions are open \(--max-sessions\)")
        self.assertIn("1 sessions: 0 failed, 0 ended without the daemon's goodbye, 1 faces not followed", p.stderr)
        self.assert_equal_decisions(read_csv(os.path.join(dst, "decisions.face0.csv")), self.faces[0], "face 0")
        self.assertFalse(os.path.exists(os.path.join(dst, "decisions.face1.csv")))

    def test_per_face_on_a_file_without_a_face_row_says_so_and_exits_1(self):
        dst = tempfile.mkdtemp(prefix="live_", dir=self.dir)
        for f in FILES:
            shutil.copy(os.path.join(self.pair, f), dst)
        with open(os.path.join(self.pair, "openface.csv")) as f:
            header = f.readline()
        with open(os.path.join(dst, "openface.csv"), "w") as f:
            f.write(header)  # OpenFace started, nobody in front of the camera
        p = subprocess.run([SED_STREAM, "--daemon", "127.0.0.1:%d" % self.port, "--per-face", "--quiet",
                            "--exit-at-eof", "--idle-ms", "300",
                            *["--%s=%s" % (f[:-4], os.path.join(dst, f)) for f in FILES]],
                           capture_output=True, text=True, timeout=60)
        self.assertEqual(p.returncode, 1, p.stderr)
        self.assertIn("openface.csv: ended without a face row: no session, nothing of its recording sent", p.stderr)
        self.assertIn("0 sessions: 0 failed, 0 ended without the daemon's goodbye, 0 faces not followed "
                      "(--max-sessions), 1 OpenFace files without a face", p.stderr)

    def test_per_face_refuses_stdin_and_a_shared_csv(self):
        for flags, what in ((["--openface", "-"], "--per-face reads the faces of an --openface file"),
                            (["--openface", "x.csv", "--csv", "-"], "--csv - with --per-face")):
            p = subprocess.run([SED_STREAM, "--per-face", *flags], capture_output=True, text=True)
            self.assertEqual(p.returncode, 2, p.stderr)
            self.assertIn(what, p.stderr)

    def test_watch_follows_each_new_folder_as_its_own_session(self):
        watched = tempfile.mkdtemp(prefix="watched_", dir=self.dir)
        os.makedirs(os.path.join(watched, "old"))  # recorded before: not followed
        for f in FILES:
            shutil.copy(os.path.join(self.corpus, "u0005", f), os.path.join(watched, "old"))
        out_dir = tempfile.mkdtemp(prefix="out_", dir=self.dir)
        out = os.path.join(out_dir, "decisions.csv")
        err_path = os.path.join(out_dir, "sed_stream.err")
        with open(err_path, "w") as err:
            bridge = subprocess.Popen([SED_STREAM, "--daemon", "127.0.0.1:%d" % self.port, "--watch", watched,
                                       "--csv", out, "--quiet", "--idle-ms", "1500", "--max-sessions", "2"],
                                      stderr=err)
        try:
            deadline = time.monotonic() + 30
            while "watching" not in slurp(err_path) and time.monotonic() < deadline:
                time.sleep(0.05)
            self.assertIn("1 already there are not followed", slurp(err_path))
            writers = []
            for name, interaction in (("rec_a", "u0003"), ("rec_b", "u0004")):
                folder = os.path.join(watched, name)
                os.makedirs(folder)
                writers.append(self.writer(os.path.join(self.corpus, interaction), folder))
                time.sleep(1.0)  # the second recording begins while the first goes on
            for w in writers:
                self.assertEqual(w.wait(timeout=120), 0)
            deadline = time.monotonic() + 60
            while time.monotonic() < deadline:
                stderr = slurp(err_path)
                if "session rec_a: ended" in stderr and "session rec_b: ended" in stderr:
                    break
                time.sleep(0.1)
            bridge.send_signal(signal.SIGINT)
            self.assertEqual(bridge.wait(timeout=30), 0, slurp(err_path))
        finally:
            if bridge.poll() is None:
                bridge.kill()
        stderr = slurp(err_path)
        for name, interaction in (("rec_a", "u0003"), ("rec_b", "u0004")):
            rows = read_csv(os.path.join(out_dir, "decisions.%s.csv" % name))
            self.assertEqual({r["session"] for r in rows}, {name}, stderr)
            self.assert_equal_decisions(rows, self.offline[interaction], name)
            self.assertIn("session %s: ended (%d decisions)" % (name, len(rows)), stderr)
        self.assertFalse(os.path.exists(os.path.join(out_dir, "decisions.old.csv")))
        self.assertIn("2 sessions: 0 failed", stderr)

    def test_watch_files_names_the_files_a_folder_has(self):
        """A robot without a dialog manager: --watch-files without dialog, and the folder's session
        ends at its files' end instead of waiting for a dialog.csv that never comes."""
        watched = tempfile.mkdtemp(prefix="watched_", dir=self.dir)
        out_dir = tempfile.mkdtemp(prefix="out_", dir=self.dir)
        err_path = os.path.join(out_dir, "sed_stream.err")
        with open(err_path, "w") as err:
            bridge = subprocess.Popen([SED_STREAM, "--daemon", "127.0.0.1:%d" % self.port, "--watch", watched,
                                       "--watch-files", "openface,opensmile,robot", "--quiet", "--idle-ms", "300",
                                       "--csv", os.path.join(out_dir, "d.csv")], stderr=err)
        try:
            deadline = time.monotonic() + 30
            while "watching" not in slurp(err_path) and time.monotonic() < deadline:
                time.sleep(0.05)
            staging = os.path.join(self.dir, "staging_no_dialog")
            os.makedirs(staging)
            for f in FILES[:3]:
                shutil.copy(os.path.join(self.corpus, "u0003", f), staging)
            os.rename(staging, os.path.join(watched, "rec_c"))  # the folder appears whole
            deadline = time.monotonic() + 60
            while "session rec_c: ended" not in slurp(err_path) and time.monotonic() < deadline:
                time.sleep(0.1)
            bridge.send_signal(signal.SIGINT)
            self.assertEqual(bridge.wait(timeout=30), 0, slurp(err_path))
        finally:
            if bridge.poll() is None:
                bridge.kill()
        stderr = slurp(err_path)
        rows = read_csv(os.path.join(out_dir, "d.rec_c.csv"))
        self.assertGreater(len(rows), 0, stderr)
        self.assertIn("session rec_c: ended (%d decisions)" % len(rows), stderr)
        self.assertNotIn("dialog.csv", stderr)
        for flags, what in ((["--watch", watched, "--watch-files", "openface,face"], "'face' is not a file of"),
                            (["--watch", watched, "--per-face", "--watch-files", "robot"], "must name openface"),
                            (["--robot", "r.csv", "--watch-files", "robot"], "--watch-files goes with --watch"),
                            (["--watch", watched, "--robot", "r.csv"], "--watch takes each folder's files")):
            p = subprocess.run([SED_STREAM, *flags], capture_output=True, text=True, timeout=30)
            self.assertEqual(p.returncode, 2, p.stderr)
            self.assertIn(what, p.stderr)

    def test_watch_beyond_max_sessions_a_folder_waits_then_begins(self):
        watched = tempfile.mkdtemp(prefix="watched_", dir=self.dir)
        out_dir = tempfile.mkdtemp(prefix="out_", dir=self.dir)
        err_path = os.path.join(out_dir, "sed_stream.err")
        with open(err_path, "w") as err:
            bridge = subprocess.Popen([SED_STREAM, "--daemon", "127.0.0.1:%d" % self.port, "--watch", watched,
                                       "--quiet", "--idle-ms", "300", "--max-sessions", "1",
                                       "--csv", os.path.join(out_dir, "d.csv")], stderr=err)
        recordings = (("rec_x", "u0003"), ("rec_y", "u0004"))
        try:
            deadline = time.monotonic() + 30
            while "watching" not in slurp(err_path) and time.monotonic() < deadline:
                time.sleep(0.05)
            staging = tempfile.mkdtemp(prefix="staging_", dir=self.dir)
            for name, interaction in recordings:
                shutil.copytree(os.path.join(self.corpus, interaction), os.path.join(staging, name))
            for name, _ in recordings:  # both appear whole, within one listing of DIR
                os.rename(os.path.join(staging, name), os.path.join(watched, name))
            deadline = time.monotonic() + 90
            while slurp(err_path).count(": ended (") < 2 and time.monotonic() < deadline:
                time.sleep(0.1)
            bridge.send_signal(signal.SIGINT)
            self.assertEqual(bridge.wait(timeout=30), 0, slurp(err_path))
        finally:
            if bridge.poll() is None:
                bridge.kill()
        stderr = slurp(err_path)
        self.assertIn("rec_y waits: 1 sessions are open or begin before it (--max-sessions 1)", stderr)
        # One at a time: rec_y begins after rec_x ended.
        self.assertLess(stderr.index("session rec_x: ended"), stderr.index("session rec_y: begins"))
        for name, interaction in recordings:
            self.assert_equal_decisions(read_csv(os.path.join(out_dir, "d.%s.csv" % name)), self.offline[interaction],
                                        name + ": " + stderr)

    def test_watch_of_a_missing_directory_is_an_error_naming_it(self):
        missing = os.path.join(self.dir, "no_such_dir")
        p = subprocess.run([SED_STREAM, "--daemon", "127.0.0.1:%d" % self.port, "--watch", missing],
                           capture_output=True, text=True, timeout=30)
        self.assertEqual(p.returncode, 1, p.stderr)
        self.assertIn("--watch %s is not a directory" % missing, p.stderr)


if __name__ == "__main__":
    unittest.main()
