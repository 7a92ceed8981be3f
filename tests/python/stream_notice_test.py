"""Absent streams are announced (issue 24, item 2), end to end: a real sed_daemon (--stream-grace-s 3)
and sed_stream following growing files that sed_stream_test.py's writer appends (lines cut in half, at
10x real rate). Without a dialog file the daemon sends one StreamNotice naming DIALOG, within the grace
of robot time after the session's first sample: sed_stream prints it once on stderr with the session,
the daemon logs it once (event=stream_absent), /metrics counts it; the decisions go on and sed_stream
exits 0. `--require-streams all` makes it fatal: exit 1 at once when no --dialog is given, exit 1 on
the notice when the dialog file stays empty. A mistyped --openface path is waited for (said once) and
is exit 1 after --wait-s, naming it."""

import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import unittest
import urllib.request

BIN = os.environ.get("SED_BINARY_DIR", "build")
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import sedtest  # noqa: E402

SED_STREAM = os.path.join(BIN, "bin", "sed_stream")
WRITER = os.path.join(os.path.dirname(os.path.abspath(__file__)), "sed_stream_test.py")
GRACE_S = 3.0
SPEED = 10
TOOL_FILES = ("openface.csv", "opensmile.csv", "robot.csv")  # dialog.csv (corpus synth writes one) left out


def slurp(path):
    with open(path) as f:
        return f.read()


class StreamNoticeTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.dir = tempfile.mkdtemp(prefix="sedmon_notice_test_")
        cls.corpus, cls.model = sedtest.tiny_dnn(cls.dir)
        cls.interaction = sorted(d for d in os.listdir(cls.corpus)
                                 if os.path.isdir(os.path.join(cls.corpus, d)))[0]
        cls.src = os.path.join(cls.dir, "src")
        os.makedirs(cls.src)
        for name in TOOL_FILES:
            shutil.copy(os.path.join(cls.corpus, cls.interaction, name), cls.src)
        cls.log_path = os.path.join(cls.dir, "daemon.log")
        cls.daemon, cls.port, cls.log = sedtest.start_daemon(
            cls.model, cls.log_path, "--stream-grace-s", GRACE_S, "--http", "127.0.0.1:0")

    @classmethod
    def tearDownClass(cls):
        sedtest.stop_daemon_and_clean(cls)

    def stream(self, session, *flags, write=True, paths=None, timeout=120):
        """sed_stream --session SESSION on a fresh folder that the writer fills (unless write is False),
        with --openface/--opensmile/--robot there (or at paths[name]) and `flags`; returns (exit code,
        stderr, folder)."""
        dst = tempfile.mkdtemp(prefix="live_", dir=self.dir)
        paths = dict(paths or {})
        err_path = os.path.join(dst, "sed_stream.err")
        with open(err_path, "w") as err:
            bridge = subprocess.Popen(
                [SED_STREAM, "--daemon", "127.0.0.1:%d" % self.port, "--session", session, "--quiet",
                 "--csv", os.path.join(dst, "decisions.csv"),
                 *["--%s=%s" % (n[:-4], paths.get(n[:-4], os.path.join(dst, n))) for n in TOOL_FILES],
                 *flags],
                stderr=err)
        writer = None
        if write:
            writer = subprocess.Popen([sys.executable, WRITER, "--write", self.src, dst, str(SPEED), "{}", "7"])
        try:
            code = bridge.wait(timeout=timeout)
        finally:
            if writer is not None:
                writer.kill()
                writer.wait()
            if bridge.poll() is None:
                bridge.kill()
        return code, slurp(err_path), dst

    def daemon_log(self, session, event):
        """The daemon's log lines of `event` for `session` (waits a moment for them to be written)."""
        pattern = re.compile(r"event=%s .*session=%s " % (event, re.escape(session)))
        deadline = time.monotonic() + 5
        while True:
            lines = [x for x in slurp(self.log_path).splitlines() if pattern.search(x + " ")]
            if lines or time.monotonic() > deadline:
                return lines
            time.sleep(0.1)

    def test_without_the_dialog_file_dialog_is_announced_once_within_the_grace(self):
        code, err, dst = self.stream("no-dialog", "--exit-at-eof", "--idle-ms", "1500")
        self.assertEqual(code, 0, err)
        notices = [x for x in err.splitlines() if "stream dialog absent" in x]
        self.assertEqual(len(notices), 1, err)  # once per session and stream
        # robot.csv and opensmile.csv have a sample in every block; openface.csv may go without one
        # for seconds (rows without a tracked face), which is announced too, and rightly so.
        self.assertNotIn("stream robot absent", err)
        self.assertNotIn("stream opensmile absent", err)
        line = notices[0]
        self.assertTrue(line.startswith("sed_stream: session no-dialog: stream dialog absent: "), line)
        # Within the grace: the first frame at or past the session's first sample + 3 s of robot time.
        absent_for = float(re.search(r"no sample for ([0-9.]+) s of robot time", line).group(1))
        self.assertGreaterEqual(absent_for, GRACE_S)
        self.assertLess(absent_for, GRACE_S + 0.5, line)
        self.assertIn("none since the session's first sample", line)
        # The decisions went on (with DIALOG missing), as many as the files give.
        with open(os.path.join(dst, "decisions.csv")) as f:
            self.assertGreater(len(f.read().splitlines()), 10)
        logged = self.daemon_log("no-dialog", "stream_absent")
        dialog_logged = [x for x in logged if "stream=dialog" in x]
        self.assertEqual(len(dialog_logged), 1, slurp(self.log_path))
        with urllib.request.urlopen("http://127.0.0.1:%d/metrics" % self.daemon.http_port, timeout=10) as r:
            metrics = r.read().decode()
        self.assertRegex(metrics, r'\nsedmon_stream_absent_total\{stream="dialog"\} [1-9]')
        self.assertIn('\nsedmon_stream_absent_total{stream="robot"} 0\n', metrics)

    def test_require_streams_all_without_a_dialog_file_exits_1_at_once(self):
        started = time.monotonic()
        code, err, _ = self.stream("required-none", "--require-streams", "all", write=False)
        self.assertEqual(code, 1, err)
        self.assertIn("reads stream dialog and it is required, but no --dialog file is given", err)
        self.assertLess(time.monotonic() - started, 10)

    def test_require_streams_makes_the_notice_fatal(self):
        # The dialog manager started (its file has a header) but writes nothing: the daemon's notice
        # ends sed_stream with exit 1 naming DIALOG, long before the files end.
        dialog = os.path.join(self.dir, "dialog_empty.csv")
        with open(dialog, "w") as f:
            f.write("timestamp,robot_speaking,robot_speech_duration,user_speech_duration\n")
        code, err, _ = self.stream("required-dialog", "--dialog", dialog, "--require-streams", "dialog,robot")
        self.assertEqual(code, 1, err)
        self.assertRegex(err, r"sed_stream: error: session required-dialog: stream dialog absent: .*"
                              r"\(--require-streams makes it fatal\)")
        self.assertEqual(len(self.daemon_log("required-dialog", "stream_absent")), 1)

    def test_a_mistyped_path_is_an_error_after_wait_s(self):
        typo = os.path.join(self.dir, "no_such_folder", "openface.csv")
        started = time.monotonic()
        code, err, _ = self.stream("typo", "--wait-s", "2", "--exit-at-eof", paths={"openface": typo})
        elapsed = time.monotonic() - started
        self.assertEqual(code, 1, err)
        self.assertEqual(err.count("waiting for %s (--openface) to appear (up to 2 s, --wait-s)" % typo), 1, err)
        self.assertIn("error: --openface %s does not exist after waiting 2 s (--wait-s)" % typo, err)
        self.assertGreaterEqual(elapsed, 2.0)
        self.assertLess(elapsed, 30)


if __name__ == "__main__":
    unittest.main()
