"""No decision lost across a restart (issue 24, part 4), end to end with real processes: a writer of the
test's own appends an interaction's openface, opensmile, robot and dialog CSVs at 10x real rate, and
sed_stream follows them into a real sed_daemon.

- The daemon stopped with SIGTERM mid-stream and another started on the same port: sed_stream sends
  the window of the next decision again (its replay buffer) under the same session id, so every
  decision `train_sed predict` makes on the finished files arrives, none twice, each within 1e-5.
  The same for SIGKILL (no Goodbye).
- Every tool pausing longer than the daemon's idle timeout: heartbeats keep the session (no
  reconnect, nothing lost). The lab's case is a 40 s pause against the default 30 s timeout; here the
  daemon runs with --idle-timeout-s 2 and the tools pause 5 s of wall time, the same crossing in a
  few seconds.
- sed_stream killed (SIGKILL, a crash) and started again with --resume on its --csv: one CSV, one
  header, one session id, no t twice, equal to predict; the resumed daemon session makes no decision
  the CSV already has. A new run without --resume refuses the existing CSV, and gets a session id of
  its own."""

import csv
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import unittest

BIN = os.environ.get("SED_BINARY_DIR", "build")
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.environ.get("SED_PYTHON_DIR", os.path.join(BIN, "python")))

import raw_values_test as rv  # noqa: E402  (the dialog derivation a robot would use)
import sedtest  # noqa: E402
import sedmon  # noqa: E402
from sedmon import sed_pb2  # noqa: E402

SED_STREAM = os.path.join(BIN, "bin", "sed_stream")
TRAIN_SED = os.path.join(BIN, "bin", "train_sed")
TAU = 2.0
SPEED = 10.0
FILES = {"openface": ("openface.csv", ",", "timestamp"), "opensmile": ("opensmile.csv", ";", "frameTime"),
         "robot": ("robot.csv", ",", "timestamp"), "dialog": ("dialog.csv", ",", "timestamp")}


class Writer(threading.Thread):
    """Appends the files of src to dst as the tools would, whole lines, row t at wall time t / speed
    after the start; with pause=(T, S), every file stops after its rows up to t=T and goes on S wall
    seconds later (every tool paused at once)."""

    def __init__(self, src, dst, speed=SPEED, pause=None):
        super().__init__(daemon=True)
        self.src, self.dst, self.speed, self.pause = src, dst, speed, pause
        self.error = None

    def run(self):
        try:
            self.write()
        except BaseException as e:  # the test checks it: a writer that died is no silent stall
            self.error = e
            raise

    def finish(self, test, timeout=90):
        self.join(timeout=timeout)
        test.assertFalse(self.is_alive(), "the writer did not finish")
        test.assertIsNone(self.error)

    def write(self):
        rows = []  # (t, name, line)
        outs = {}
        for name, (fname, delim, tcol) in FILES.items():
            with open(os.path.join(self.src, fname)) as f:
                lines = f.read().splitlines(keepends=True)
            col = [h.strip() for h in lines[0].rstrip("\r\n").split(delim)].index(tcol)
            outs[name] = open(os.path.join(self.dst, fname), "w")
            outs[name].write(lines[0])
            outs[name].flush()
            rows += [(float(x.split(delim)[col]), name, x) for x in lines[1:]]
        rows.sort(key=lambda r: r[0])
        start = time.monotonic()
        paused = 0.0
        for t, name, line in rows:
            if self.pause and not paused and t > self.pause[0]:
                time.sleep(self.pause[1])
                paused = self.pause[1]
            wait = start + t / self.speed + paused - time.monotonic()
            if wait > 0:
                for f in outs.values():
                    f.flush()
                time.sleep(wait)
            outs[name].write(line)
        for f in outs.values():
            f.close()


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def slurp(path):
    with open(path) as f:
        return f.read()


def daemon_sessions(log_path):
    """[(session id, decisions)] of every robot connection the daemon closed, in order."""
    return [(m.group(1), int(m.group(2))) for m in re.finditer(
        r"event=connection_close .*?role=robot .*?session=(\S+) .*?decisions=(\d+)", slurp(log_path))]


class RestartTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.dir = tempfile.mkdtemp(prefix="sedmon_restart_test_")
        cls.corpus, cls.model = sedtest.small_lstm(cls.dir, tau=TAU)
        predictions = os.path.join(cls.dir, "offline.csv")
        subprocess.run([TRAIN_SED, "predict", "--model", cls.model, "--corpus", cls.corpus, "--out", predictions],
                       check=True, stdout=subprocess.DEVNULL)
        cls.offline = {}
        for r in read_csv(predictions):
            cls.offline.setdefault(r["interaction"], []).append((float(r["t"]), float(r["p_sed"])))
        daemon, port, log = sedtest.start_daemon(cls.model, os.path.join(cls.dir, "schema.log"))
        c = sedmon.Client.connect("127.0.0.1", port)
        cls.columns = sedmon.schema_columns(c.welcome)
        c.close()
        daemon.terminate()
        daemon.wait(timeout=10)
        log.close()

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.dir, ignore_errors=True)

    def source(self, interaction):
        """A folder with the interaction's three tool files and its dialog CSV."""
        src = os.path.join(self.dir, "src_" + interaction)
        if os.path.isdir(src):
            return src
        os.makedirs(src)
        folder = os.path.join(self.corpus, interaction)
        for name in ("openface.csv", "opensmile.csv", "robot.csv"):
            shutil.copy(os.path.join(folder, name), src)
        dialog = [s for s in rv.interaction_samples(folder, self.columns) if s.stream == sed_pb2.STREAM_DIALOG]
        with open(os.path.join(src, "dialog.csv"), "w") as f:
            f.write("timestamp," + ",".join(self.columns[sed_pb2.STREAM_DIALOG]) + "\n")
            for _, t, values, _ in dialog:
                f.write(",".join(repr(x) for x in [t] + list(values)) + "\n")
        return src

    def at(self, interaction, share):
        """The interaction time `share` of the way through it (its last decision's t)."""
        return share * self.offline[interaction][-1][0]

    def bridge(self, dst, port, out, err_name, *flags):
        err = open(os.path.join(dst, err_name), "w")
        p = subprocess.Popen([SED_STREAM, "--daemon", "127.0.0.1:%d" % port, "--csv", out, "--quiet",
                              *["--%s=%s" % (n, os.path.join(dst, FILES[n][0])) for n in FILES], *flags],
                             stderr=err)
        err.close()
        return p

    def assert_all_of_predicts(self, rows, interaction, stderr):
        """rows are every decision predict makes on the finished files, each once, within 1e-5."""
        ts = [float(r["t"]) for r in rows]
        self.assertEqual(len(ts), len(set(ts)), "a decision twice:\n" + stderr)
        offline = self.offline[interaction]
        self.assertEqual([round(t, 6) for t in ts], [round(t, 6) for t, _ in offline], stderr)
        dp = max(abs(float(r["p_sed"]) - p) for r, (_, p) in zip(rows, offline))
        self.assertLessEqual(dp, 1e-5, stderr)
        return dp

    def restart_daemon_mid_stream(self, how):
        interaction = "u0004"
        logs = [os.path.join(self.dir, "%s_%d.log" % (how, i)) for i in (1, 2)]
        daemon, port, log = sedtest.start_daemon(self.model, logs[0])
        dst = tempfile.mkdtemp(prefix="live_", dir=self.dir)
        out = os.path.join(dst, "decisions.csv")
        bridge = self.bridge(dst, port, out, "sed_stream.err", "--exit-at-eof", "--idle-ms", "1500")
        writer = Writer(self.source(interaction), dst)
        writer.start()
        time.sleep(self.at(interaction, 0.45) / SPEED)  # some decisions made, most to come
        daemon.send_signal(signal.SIGTERM if how == "sigterm" else signal.SIGKILL)
        daemon.wait(timeout=10)
        log.close()
        daemon, _, log2 = sedtest.start_daemon(self.model, logs[1], listen="127.0.0.1:%d" % port)
        try:
            writer.finish(self)
            self.assertEqual(bridge.wait(timeout=60), 0, slurp(os.path.join(dst, "sed_stream.err")))
        finally:
            daemon.terminate()
            daemon.wait(timeout=10)
            log2.close()
        stderr = slurp(os.path.join(dst, "sed_stream.err"))
        rows = read_csv(out)
        dp = self.assert_all_of_predicts(rows, interaction, stderr)
        self.assertEqual(len({r["session"] for r in rows}), 1, stderr)
        self.assertIn("lost session", stderr)
        self.assertRegex(stderr, r"no decision lost: t=[\d.]+ follows t=[\d.]+")
        self.assertNotIn("gap: no decisions", stderr)
        self.assertRegex(stderr, r"summary: %d decisions in 1 sessions, 0 gaps" % len(rows))
        before = daemon_sessions(logs[0]) if how == "sigterm" else []
        after = daemon_sessions(logs[1])
        self.assertEqual(len(after), 1, slurp(logs[1]))
        self.assertEqual(after[0][0], rows[0]["session"])
        print("[%s] %d decisions = predict's, none twice, max |dp| %.2g; the daemons made %s and %d" % (
            how, len(rows), dp, before[0][1] if before else "?", after[0][1]), file=sys.stderr)

    def test_daemon_sigterm_and_restart_mid_stream_loses_no_decision(self):
        self.restart_daemon_mid_stream("sigterm")

    def test_daemon_sigkill_and_restart_mid_stream_loses_no_decision(self):
        self.restart_daemon_mid_stream("sigkill")

    def test_every_tool_paused_longer_than_the_idle_timeout_keeps_the_session(self):
        # The lab's 40 s pause against the daemon's 30 s idle timeout, shortened: 2 s of timeout, 5 s
        # of pause (half way through the interaction).
        interaction = "u0001"
        log_path = os.path.join(self.dir, "pause.log")
        daemon, port, log = sedtest.start_daemon(self.model, log_path, "--idle-timeout-s", "2")
        dst = tempfile.mkdtemp(prefix="live_", dir=self.dir)
        out = os.path.join(dst, "decisions.csv")
        try:
            bridge = self.bridge(dst, port, out, "sed_stream.err", "--exit-at-eof", "--idle-ms", "8000")
            writer = Writer(self.source(interaction), dst, pause=(self.at(interaction, 0.5), 5.0))
            writer.start()
            writer.finish(self)
            self.assertEqual(bridge.wait(timeout=60), 0, slurp(os.path.join(dst, "sed_stream.err")))
        finally:
            daemon.terminate()
            daemon.wait(timeout=10)
            log.close()
        stderr = slurp(os.path.join(dst, "sed_stream.err"))
        rows = read_csv(out)
        dp = self.assert_all_of_predicts(rows, interaction, stderr)
        self.assertNotIn("lost session", stderr)
        self.assertNotIn("idle timeout", slurp(log_path))
        beats = int(re.search(r"(\d+) heartbeats", stderr).group(1))
        self.assertGreaterEqual(beats, 5, stderr)  # 5 s of pause, one every 2/3 s
        self.assertEqual(len(daemon_sessions(log_path)), 1, slurp(log_path))
        print("[pause] 5 s of silence over a 2 s idle timeout: %d heartbeats, one session, %d decisions "
              "= predict's, max |dp| %.2g" % (beats, len(rows), dp), file=sys.stderr)

    def test_resume_continues_the_csv_without_a_duplicate(self):
        interaction = "u0002"
        log_path = os.path.join(self.dir, "resume.log")
        daemon, port, log = sedtest.start_daemon(self.model, log_path)
        dst = tempfile.mkdtemp(prefix="live_", dir=self.dir)
        out = os.path.join(dst, "decisions.csv")
        try:
            first = self.bridge(dst, port, out, "first.err")
            writer = Writer(self.source(interaction), dst)
            writer.start()
            time.sleep(self.at(interaction, 0.45) / SPEED)
            first.kill()  # a crash: no EndSession, perhaps a half-written line
            first.wait(timeout=10)
            before = read_csv(out)
            self.assertTrue(before, slurp(os.path.join(dst, "first.err")))
            session = before[0]["session"]  # the row may be cut, not its session
            self.assertRegex(session, r"^live-\d{8}T\d{6}\.\d{3}Z$")
            # Without --resume: refused, the CSV untouched.
            refused = subprocess.run([SED_STREAM, "--daemon", "127.0.0.1:%d" % port, "--csv", out,
                                      "--robot", os.path.join(dst, "robot.csv")],
                                     stderr=subprocess.PIPE, text=True, timeout=30)
            self.assertEqual(refused.returncode, 1)
            self.assertIn("--resume continues it", refused.stderr)
            second = self.bridge(dst, port, out, "second.err", "--resume", "--exit-at-eof", "--idle-ms", "1500")
            writer.finish(self)
            self.assertEqual(second.wait(timeout=60), 0, slurp(os.path.join(dst, "second.err")))
        finally:
            daemon.terminate()
            daemon.wait(timeout=10)
            log.close()
        stderr = slurp(os.path.join(dst, "first.err")) + slurp(os.path.join(dst, "second.err"))
        with open(out) as f:
            self.assertEqual(f.read().count("session,"), 1)
        rows = read_csv(out)
        dp = self.assert_all_of_predicts(rows, interaction, stderr)
        self.assertEqual({r["session"] for r in rows}, {session})
        conns = daemon_sessions(log_path)
        self.assertEqual([s for s, _ in conns], [session, session], slurp(log_path))
        # The resumed session makes only the decisions the CSV did not have (the whole rows of the
        # first run, as --resume read them).
        kept = int(re.search(r"--resume: .*?: (\d+) decisions, the last of session", stderr).group(1))
        appended = len(rows) - kept
        self.assertEqual(conns[1][1], appended, stderr)
        self.assertGreaterEqual(conns[0][1], len(rows) - appended)
        print("[resume] %d decisions before the crash, %d after --resume = predict's, max |dp| %.2g; the "
              "daemon made %d and %d" % (len(rows) - appended, appended, dp, conns[0][1], conns[1][1]),
              file=sys.stderr)


if __name__ == "__main__":
    unittest.main()
