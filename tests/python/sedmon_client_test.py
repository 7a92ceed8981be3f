"""The sedmon package (infer/python/sedmon, imported from build/python as installed) against real sed_daemon
processes on loopback (model from train_sed fit): the session, TLS and tokens, the context manager, the
dataclasses and their one-line reprs, no socket left by a failed hello, reconnecting to a daemon killed and
restarted, and `import sedmon` without python3-protobuf (an ImportError naming that package)."""

import os
import shutil
import gc
import math
import socket
import ssl
import subprocess
import sys
import tempfile
import time
import unittest
import warnings

BIN = os.environ.get("SED_BINARY_DIR", "build")
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.environ.get("SED_PYTHON_DIR", os.path.join(BIN, "python")))  # the sedmon package

import sedtest  # noqa: E402  (test plumbing: paths, starting the daemon)
import sedmon  # noqa: E402
from sedmon import sed_pb2  # noqa: E402


def run(*argv):
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


class FrameTest(unittest.TestCase):
    def test_every_prefix_needs_more_and_oversized_is_bad(self):
        m = sed_pb2.ClientMessage()
        m.hello.robot_id = "pepper"
        frame = sedmon.encode_frame(m)
        for n in range(len(frame)):
            self.assertEqual(sedmon.decode_frame(frame[:n])[0], sedmon.NEED_MORE, n)
        status, payload, consumed = sedmon.decode_frame(frame + b"\x00")
        self.assertEqual((status, consumed), (sedmon.GOOD, len(frame)))
        self.assertEqual(sedmon.decode_frame(sedmon.encode_varint32(sedmon.MAX_FRAME_BYTES + 1))[0], sedmon.BAD)
        self.assertEqual(sedmon.decode_frame(b"\xff\xff\xff\xff\xff\x01")[0], sedmon.BAD)


class DaemonTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.dir = tempfile.mkdtemp(prefix="sedmon_client_test_")
        _, cls.model = sedtest.tiny_dnn(cls.dir)
        cls.daemon, cls.port, cls.log = sedtest.start_daemon(cls.model, os.path.join(cls.dir, "daemon.log"))

    @classmethod
    def tearDownClass(cls):
        sedtest.stop_daemon_and_clean(cls)

    def robot(self, t):
        return (sed_pb2.STREAM_ROBOT, t, [0.5, 1.0, 0.1, 0.2, 1.1, 1.0, 1.0], 0)

    def test_welcome_decisions_and_goodbye(self):
        c = sedmon.Client.connect("127.0.0.1", self.port, robot_id="py", session_id="s1")
        w = c.welcome
        self.assertTrue(w.model_id.startswith("dnn-"))
        self.assertEqual((w.tau, w.eta, w.block_seconds), (5.0, 2.0, 0.5))
        self.assertEqual([len(s.values) for s in w.schema], [7, 22, 16, 3])
        self.assertEqual(w.limits.max_frame_bytes, sedmon.MAX_FRAME_BYTES)
        live = []
        for k in range(70):  # 7 s at 10 Hz, 10 samples per message
            if k % 10 == 9:
                c.send_samples([self.robot(0.1 * j) for j in range(k - 9, k + 1)])
                live += [m.decision for m in c.messages(timeout=0.0) if m.HasField("decision")]
        decisions, errors, goodbye = c.end()
        decisions = live + decisions
        self.assertEqual(errors, [])
        self.assertEqual([d.t for d in decisions], [5.0, 5.5, 6.0, 6.5])  # 14 blocks, 11 per window
        for d in decisions:
            self.assertAlmostEqual(d.t_label, d.t - 2.0)
            self.assertEqual(d.label, 1 if d.p_sed >= w.threshold else 0)
            self.assertTrue(0.0 <= d.p_sed <= 1.0)
        self.assertEqual(goodbye.decisions_sent, 4)
        self.assertEqual(goodbye.samples_received, 70)
        c.close()

    def test_absent_streams_are_noticed_not_errors(self):
        # Robot samples only, for 7 s of robot time: the daemon's default grace (5 s) passes for the
        # three other streams the model reads.
        c = sedmon.Client.connect("127.0.0.1", self.port, robot_id="py", session_id="notice")
        self.assertEqual(c.welcome.stream_grace_s, 5.0)
        self.assertEqual(list(c.welcome.reads_streams), [1, 2, 3, 4])
        decisions = []
        for k in range(7):
            c.send_samples([self.robot(0.1 * j) for j in range(10 * k, 10 * k + 10)])
            decisions += list(c.decisions(timeout=0.2))
        self.assertEqual([n.stream for n in c.notices],
                         [sed_pb2.STREAM_OPENFACE, sed_pb2.STREAM_OPENSMILE, sed_pb2.STREAM_DIALOG])
        for n in c.notices:
            self.assertEqual(n.kind, sed_pb2.StreamNotice.ABSENT)
            self.assertAlmostEqual(n.t, 5.0)
            self.assertIn("no sample for 5 s of robot time", n.message)
        self.assertEqual(c.absent_streams, [sed_pb2.STREAM_OPENFACE, sed_pb2.STREAM_OPENSMILE,
                                            sed_pb2.STREAM_DIALOG])
        self.assertEqual(c.errors, [])
        # A camera sample: RESUMED, and the list follows.
        c.send_samples([(sed_pb2.STREAM_OPENFACE, 7.0, [0.0] * 22, 0)])
        resumed = next(m.notice for m in c.messages(timeout=2.0) if m.HasField("notice"))
        self.assertEqual((resumed.kind, resumed.stream), (sed_pb2.StreamNotice.RESUMED, sed_pb2.STREAM_OPENFACE))
        self.assertEqual(c.absent_streams, [sed_pb2.STREAM_OPENSMILE, sed_pb2.STREAM_DIALOG])
        _, errors, goodbye = c.end()
        self.assertEqual(errors, [])
        self.assertEqual(goodbye.reason, "end of session")
        c.close()

    def test_bad_sample_is_named_and_not_fatal(self):
        c = sedmon.Client.connect("127.0.0.1", self.port, robot_id="py", session_id="s2")
        c.send_samples([(sed_pb2.STREAM_OPENFACE, 0.1, [0.0] * 21, 0), self.robot(0.2)])
        error = next(m.error for m in c.messages(timeout=2.0) if m.HasField("error"))
        self.assertEqual(error.code, sed_pb2.Error.BAD_SAMPLE)
        self.assertFalse(error.fatal)
        self.assertIn("sample 0 (stream openface", error.message)
        self.assertIn("takes 22 values, got 21", error.message)
        _, errors, goodbye = c.end()
        self.assertEqual(goodbye.samples_rejected, 1)
        c.close()

    def test_samples_before_hello_and_oversized_frame(self):
        c = sedmon.Client(__import__("socket").create_connection(("127.0.0.1", self.port)))
        m = sed_pb2.ClientMessage()
        m.samples.samples.add().stream = sed_pb2.STREAM_ROBOT
        c.send(m)
        error = c.read(5.0).error
        self.assertEqual(error.code, sed_pb2.Error.BAD_MESSAGE)
        self.assertFalse(error.fatal)
        c.send_raw(sedmon.encode_varint32(sedmon.MAX_FRAME_BYTES + 1))
        error = c.read(5.0).error
        self.assertEqual(error.code, sed_pb2.Error.BAD_FRAME)
        self.assertTrue(error.fatal)
        self.assertTrue(c.read(5.0).HasField("goodbye"))
        self.assertIsNone(c.read(5.0))  # closed
        c.close()
        self.assertIsNone(self.daemon.poll())  # still serving
        sedmon.Client.connect("127.0.0.1", self.port).close()


class ValuesTest(unittest.TestCase):
    """The dataclasses and the backoff, no daemon."""

    def test_sample_and_decision_round_trip_through_their_protos(self):
        # Values that float32 (the wire's type) holds exactly.
        s = sedmon.Sample(sedmon.STREAM_ROBOT, 1.25, (0.5, 1.0, 0.125, 0.25, 1.5, 1.0, 1.0), 0b10)
        self.assertEqual(sedmon.Sample.from_proto(s.to_proto()), s)
        stream, t, values, mask = s  # unpacks like the tuples send_samples also takes
        self.assertEqual((stream, t, mask), (sedmon.STREAM_ROBOT, 1.25, 0b10))
        nan = sedmon.Sample(sedmon.STREAM_ROBOT, 2.0, [1.0, math.nan, None]).to_proto()
        self.assertEqual(list(nan.values), [1.0, 0.0, 0.0])
        self.assertEqual(nan.missing_mask, 0b110)  # NaN and None are sent as missing
        d = sedmon.Decision(t=5.0, t_label=3.0, p_sed=0.25, label=0, missing_fraction=0.5, server_us=42)
        self.assertEqual(sedmon.Decision.from_proto(d.to_proto()), d)
        row = {"sonar_front": "0.5", "face_distance": "", "x": "1"}
        self.assertEqual(sedmon.sample_from_row(1, 0.1, row, ["sonar_front", "face_distance"]),
                         sedmon.Sample(1, 0.1, (0.5, 0.0), 0b10))

    def test_policy_bounds_and_backoff_growth_cap_jitter_and_seed(self):
        self.assertFalse(sedmon.ReconnectPolicy().enabled)
        for bad, field in [(dict(max_attempts=-1), "max_attempts"), (dict(initial_backoff=0), "initial_backoff"),
                           (dict(max_backoff=0.05), "max_backoff"), (dict(multiplier=0.5), "multiplier"),
                           (dict(jitter=1.5), "jitter"), (dict(jitter=math.nan), "jitter")]:
            with self.assertRaisesRegex(ValueError, field):
                sedmon.ReconnectPolicy(**bad).validate()
        b = sedmon.Backoff(sedmon.ReconnectPolicy(max_attempts=7, jitter=0.0))
        self.assertEqual([b.next() for _ in range(8)], [0.1, 0.2, 0.4, 0.8, 1.6, 2.0, 2.0, None])
        b.reset()
        self.assertEqual((b.next(), b.attempts), (0.1, 1))
        policy = sedmon.ReconnectPolicy(max_attempts=20, jitter=0.5, seed=4)
        a, c = sedmon.Backoff(policy), sedmon.Backoff(policy)
        da, dc = [a.next() for _ in range(20)], [c.next() for _ in range(20)]
        self.assertEqual(da, dc)  # a seed fixes the draws
        for k, d in enumerate(da, start=1):
            self.assertTrue(policy.ceiling(k) * 0.5 <= d <= policy.ceiling(k), (k, d))


    def test_every_value_type_prints_in_one_line(self):
        # A Welcome as a daemon sends it: its schema alone is hundreds of lines in protobuf's text format,
        # which the generated dataclass repr of Gap used to print whole.
        welcome = sed_pb2.Welcome(model_id="lstm-tau5-eta2-0123456789abcdef", tau=5, eta=2, threshold=0.126,
                                  lateness_s=0.5, daemon_version="0.1.0")
        for stream in (sedmon.STREAM_ROBOT, sedmon.STREAM_OPENFACE, sedmon.STREAM_OPENSMILE):
            welcome.schema.add(stream=stream, source_columns=["column_%d" % i for i in range(20)])
        self.assertGreater(str(welcome).count("\n"), 60)  # what a verbatim repr would print
        goodbye = sed_pb2.Goodbye(reason="daemon shutting down", decisions_sent=12, samples_received=345)
        gap = sedmon.Gap(lost_at=10.0, reason="end of stream without a Goodbye", restored_at=10.5, attempts=2,
                         samples_dropped=3, last_error="connection refused", goodbye=goodbye,
                         last_decision_t=8.5, welcome=welcome)
        policy = sedmon.ReconnectPolicy(max_attempts=3)
        values = [gap, sedmon.Gap(lost_at=1.0, reason="reset"), policy, sedmon.Backoff(policy),
                  sedmon.Decision(t=5.0, t_label=3.0, p_sed=0.25, label=0, coverage=(1.0, 1.0, 0.5, 1.0)),
                  sedmon.Sample(sedmon.STREAM_ROBOT, 1.25, (0.5, 1.0, 0.125)),
                  sedmon.ProtocolError("UNAUTHENTICATED: bad token", sed_pb2.Error.UNAUTHENTICATED)]
        for value in values:
            for text in (repr(value), str(value)):
                with self.subTest(type=type(value).__name__):
                    self.assertNotIn("\n", text)
                    self.assertLess(len(text), 400, text)
        text = repr(gap)
        for shown in ("reason='end of stream without a Goodbye'", "attempts=2", "samples_dropped=3",
                      "model_id='lstm-tau5-eta2-0123456789abcdef'", "reason='daemon shutting down'",
                      "restored_at=10.500", "last_decision_t=8.5"):
            self.assertIn(shown, text)
        self.assertNotIn("column_", text)


class ImportTest(unittest.TestCase):
    """A machine without python3-protobuf, simulated: a finder first on sys.meta_path refuses `google` and
    every module under it, as an interpreter without the package would."""

    SCRIPT = """
import importlib.abc, sys
class NoProtobuf(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name == "google" or name.startswith("google."):
            raise ModuleNotFoundError("No module named %r" % name, name=name)
        return None
if sys.argv[1] == "without":
    sys.meta_path.insert(0, NoProtobuf())
import sedmon
print("imported", sedmon.Client.__name__)
"""

    def run_import(self, which):
        python_dir = os.path.abspath(os.environ.get("SED_PYTHON_DIR", os.path.join(BIN, "python")))
        return subprocess.run([sys.executable, "-c", self.SCRIPT, which], capture_output=True, text=True,
                              env=dict(os.environ, PYTHONPATH=python_dir), timeout=60)

    def test_without_protobuf_the_import_error_names_the_debian_package(self):
        p = self.run_import("without")
        self.assertNotEqual(p.returncode, 0, p.stdout)
        last = p.stderr.strip().splitlines()[-1]
        self.assertRegex(last, r"^ImportError: sedmon needs the protobuf runtime, Debian package python3-protobuf "
                               r"\(apt-get install python3-protobuf\): No module named 'google'$")
        # The control: the same script with protobuf importable imports sedmon.
        p = self.run_import("with")
        self.assertEqual((p.returncode, p.stdout), (0, "imported Client\n"), p.stderr)


def open_fds():
    return len(os.listdir("/proc/self/fd"))


class PackageTest(unittest.TestCase):
    """What the package adds: the context manager, no leak on a failed hello, reconnecting."""

    @classmethod
    def setUpClass(cls):
        cls.dir = tempfile.mkdtemp(prefix="sedmon_package_test_")
        _, cls.model = sedtest.tiny_dnn(cls.dir)
        cls.token_file = os.path.join(cls.dir, "token")
        with open(os.open(cls.token_file, os.O_WRONLY | os.O_CREAT, 0o600), "w") as f:
            f.write("right-token\n")
        cls.daemon, cls.port, cls.log = sedtest.start_daemon(cls.model, os.path.join(cls.dir, "daemon.log"),
                                                             "--auth-token-file", cls.token_file)

    @classmethod
    def tearDownClass(cls):
        sedtest.stop_daemon_and_clean(cls)

    @staticmethod
    def robot(t):
        return sedmon.Sample(sedmon.STREAM_ROBOT, t, (0.5, 1.0, 0.1, 0.2, 1.1, 1.0, 1.0))

    def test_context_manager_ends_the_session_and_closes(self):
        with sedmon.Client.connect("127.0.0.1", self.port, robot_id="py-with", auth_token="right-token") as c:
            self.assertTrue(c.session_open)
            c.send_samples([self.robot(0.1 * k) for k in range(70)])
        self.assertIsNone(c._sock)
        self.assertIsNotNone(c.goodbye)  # __exit__ ended the session: the daemon said goodbye
        self.assertEqual(c.goodbye.samples_received, 70)
        self.assertEqual(c.goodbye.reason, "end of session")
        with self.assertRaises(RuntimeError):
            with sedmon.Client.connect("127.0.0.1", self.port, auth_token="right-token") as c:
                raise RuntimeError("the robot's own error")
        self.assertIsNone(c._sock)  # closed, not ended: the exception is what leaves
        self.assertIsNone(c.goodbye)

    def test_decisions_are_dataclasses(self):
        with sedmon.Client.connect("127.0.0.1", self.port, auth_token="right-token") as c:
            got = []
            for k in range(8):
                c.send_samples([self.robot(0.1 * j) for j in range(10 * k, 10 * k + 10)])
                got += list(c.decisions(timeout=0.0))
            got += list(c.decisions(timeout=1.0))
            self.assertTrue(got)
            self.assertTrue(all(isinstance(d, sedmon.Decision) for d in got), got)
            self.assertEqual(got[0].t, 5.0)  # tau 5: the eleventh block's start
            self.assertEqual(c.errors, [])

    def test_a_failed_hello_leaks_no_socket(self):
        before = open_fds()
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", ResourceWarning)
            for _ in range(20):
                with self.assertRaisesRegex(sedmon.ProtocolError, "UNAUTHENTICATED"):
                    sedmon.Client.connect("127.0.0.1", self.port, auth_token="wrong-token")
            with self.assertRaises(ConnectionError):  # nothing listens there
                sedmon.Client.connect("127.0.0.1", 1)
            gc.collect()
        self.assertEqual([w for w in caught if issubclass(w.category, ResourceWarning)], [])
        self.assertEqual(open_fds(), before)

    def start_own(self, name, listen="127.0.0.1:0"):
        """A daemon of this test's own, stopped and its log closed however the test ends."""
        return self.start_own_with(name, listen=listen)

    def start_own_with(self, name, *flags, listen="127.0.0.1:0"):
        daemon, port, log = sedtest.start_daemon(self.model, os.path.join(self.dir, name + ".log"), *flags,
                                                 listen=listen)
        self.addCleanup(log.close)
        self.addCleanup(lambda: (daemon.poll() is None and daemon.kill(), daemon.wait(timeout=10)))
        return daemon, port

    def test_reconnect_to_a_daemon_killed_and_restarted_on_the_same_port(self):
        first, port = self.start_own("first")
        policy = sedmon.ReconnectPolicy(max_attempts=200, initial_backoff=0.05, max_backoff=0.2, seed=3)
        c = sedmon.Client.connect("127.0.0.1", port, robot_id="py-r", reconnect=policy)
        before, after, gaps = [], [], []
        k = 0  # t = k / 10: exact block boundaries (a sum of 0.1s drifts across them)
        for _ in range(70):
            c.send_samples([self.robot(k / 10)])
            k += 1
            before += list(c.decisions(timeout=0.0))
        before += list(c.decisions(timeout=0.5))
        self.assertTrue(before)
        first.kill()
        first.wait()
        self.assertEqual(list(c.decisions(timeout=0.3)), [])  # the loss is seen; no daemon yet
        self.assertTrue(c.reconnecting)
        dropped = 0
        for _ in range(5):
            c.send_samples([self.robot(k / 10)])
            k += 1
            dropped += c.reconnecting
        second, port2 = self.start_own("second", listen="127.0.0.1:%d" % port)
        self.assertEqual(port2, port)
        sent_to_new, first_new_t = 0, None
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and (not gaps or sent_to_new < 80):
            c.send_samples([self.robot(k / 10)])
            if c.reconnecting:
                dropped += 1
            else:
                sent_to_new += 1
                first_new_t = k / 10 if first_new_t is None else first_new_t
            k += 1
            for item in c.decisions(timeout=0.02):
                (gaps if isinstance(item, sedmon.Gap) else after if gaps else before).append(item)
        self.assertEqual(len(gaps), 1)
        gap = gaps[0]
        self.assertIs(gap, c.last_gap)
        self.assertTrue(gap.restored)
        self.assertGreaterEqual(gap.attempts, 1)
        self.assertEqual(gap.samples_dropped, dropped)
        self.assertIn("without a Goodbye", gap.reason)
        self.assertEqual(gap.last_decision_t, before[-1].t)
        self.assertEqual(gap.welcome.model_id, c.welcome.model_id)
        self.assertNotIn("\n", repr(gap))  # a real Gap prints in one line, its Welcome by its main fields
        self.assertIn("model_id=%r" % c.welcome.model_id, repr(gap))
        self.assertRegex(repr(c), r"^<sedmon.Client open robot_id='py-r' session_id='' model='dnn-\S+' reconnects=1>$")
        decisions, errors, goodbye = c.end()
        after += decisions
        c.close()
        self.assertEqual(errors, [])
        self.assertEqual(goodbye.samples_received, sent_to_new)  # nothing replayed, nothing invented
        self.assertEqual(goodbye.decisions_sent, len(after))
        first_block = math.floor(first_new_t / 0.5) * 0.5
        self.assertAlmostEqual(after[0].t, first_block + 5.0)  # a full window (tau 5) into the new session

    def test_reconnect_with_replay_loses_no_decision_and_repeats_none(self):
        # As ClientReconnectTest.WithReplayASigkilledDaemonLosesNoDecisionAndRepeatsNone for C++: the daemon is
        # SIGKILLed mid-stream and another started on its port; with replay=True the decisions read equal an
        # uninterrupted session's on the same samples, each once.
        first, port = self.start_own("replay_first")
        policy = sedmon.ReconnectPolicy(max_attempts=200, initial_backoff=0.05, max_backoff=0.2, seed=7)
        with self.assertRaisesRegex(ValueError, "needs reconnect"):
            sedmon.Client.connect("127.0.0.1", port, replay=True)
        c = sedmon.Client.connect("127.0.0.1", port, robot_id="py-replay", reconnect=policy, replay=True)
        samples = [self.robot(k / 10) for k in range(160)]
        read, gaps = [], []

        def take(items):
            for item in items:
                (gaps if isinstance(item, sedmon.Gap) else read).append(item)

        for k in range(75):
            c.send_samples([samples[k]])
            take(c.decisions(timeout=0.0))
        take(c.decisions(timeout=0.5))
        self.assertTrue(read)
        first.kill()
        first.wait()
        take(c.decisions(timeout=0.3))  # the loss is seen; no daemon yet
        self.assertTrue(c.reconnecting)
        for k in range(75, 85):  # given while disconnected: kept for the new session
            c.send_samples([samples[k]])
        self.assertEqual(c.last_gap.samples_dropped, 0)
        second, _ = self.start_own("replay_second", listen="127.0.0.1:%d" % port)
        deadline = time.monotonic() + 30
        while c.reconnecting and time.monotonic() < deadline:
            take(c.decisions(timeout=0.05))
        self.assertFalse(c.reconnecting)
        for k in range(85, len(samples)):
            c.send_samples([samples[k]])
            take(c.decisions(timeout=0.0))
        decisions, errors, _ = c.end()
        read += decisions
        c.close()
        self.assertEqual(errors, [])
        self.assertEqual(len(gaps), 1)
        self.assertTrue(gaps[0].restored)
        self.assertEqual(gaps[0].samples_dropped, 0)
        self.assertGreater(c.samples_resent, 0)
        with sedmon.Client.connect("127.0.0.1", port, robot_id="py-reference") as ref:
            ref.send_samples(samples)
            want, ref_errors, _ = ref.end()
        self.assertEqual(ref_errors, [])
        self.assertEqual([d.t for d in read], [d.t for d in want])  # every decision, each once, in order
        for got, expected in zip(read, want):
            self.assertAlmostEqual(got.p_sed, expected.p_sed, delta=1e-6, msg="t=%g" % got.t)

    def test_heartbeats_keep_a_paused_robots_session(self):
        daemon, port = self.start_own_with("idle", "--idle-timeout-s", "1")
        for heartbeat in (True, False):
            c = sedmon.Client.connect("127.0.0.1", port, robot_id="py-hb", heartbeat=heartbeat)
            self.assertTrue(c.welcome.takes_heartbeat)
            c.send_samples([self.robot(0.1 * k) for k in range(10)])
            deadline = time.monotonic() + 3.0  # three idle timeouts with nothing to send

            def wait_out():
                while time.monotonic() < deadline and c.session_open:
                    list(c.decisions(timeout=max(0.0, deadline - time.monotonic())))

            if heartbeat:
                wait_out()
                self.assertTrue(c.session_open, c.goodbye)
                self.assertGreaterEqual(c.heartbeats, 6)  # one a third of the idle timeout
                _, _, goodbye = c.end()
                self.assertEqual(goodbye.samples_received, 10)
            else:  # the daemon closes the idle session
                with self.assertRaisesRegex(sedmon.ProtocolError, "idle timeout"):
                    wait_out()
                self.assertEqual(c.heartbeats, 0)
            c.close()

    def test_no_daemon_comes_back_raises_after_max_attempts(self):
        daemon, port = self.start_own("gone")
        policy = sedmon.ReconnectPolicy(max_attempts=3, initial_backoff=0.1, max_backoff=0.4, seed=5)
        expected = sedmon.Backoff(policy)
        total = sum(d for d in iter(expected.next, None))
        c = sedmon.Client.connect("127.0.0.1", port, reconnect=policy)
        daemon.kill()
        daemon.wait()
        with self.assertRaisesRegex(ConnectionError, "3 reconnect attempts .* failed"):
            while True:
                list(c.decisions(timeout=0.05))
        waited = time.monotonic() - c.last_gap.lost_at
        self.assertGreaterEqual(waited, total)
        self.assertLess(waited, total + 1.0)
        self.assertEqual(c.last_gap.attempts, 3)
        self.assertFalse(c.last_gap.restored)
        with self.assertRaises(ConnectionError):  # every call says so
            c.send_samples([self.robot(0.0)])
        c.close()


class SecurityTest(unittest.TestCase):
    """The client over TLS (a throwaway CA made at test time by tests/data/tls/make_test_pki.sh) and with a
    token, against a plain daemon serving the same model."""

    @classmethod
    def setUpClass(cls):
        cls.dir = tempfile.mkdtemp(prefix="sedmon_client_security_")
        source = os.environ.get("SED_SOURCE_DIR", ".")
        cls.pki = os.path.join(cls.dir, "pki")
        run(os.path.join(source, "tests", "data", "tls", "make_test_pki.sh"), cls.pki)
        _, model = sedtest.tiny_dnn(cls.dir, interactions=2)
        cls.token = "py-token-%d" % os.getpid()
        token_file = os.path.join(cls.dir, "token")
        with open(os.open(token_file, os.O_WRONLY | os.O_CREAT, 0o600), "w") as f:
            f.write(cls.token + "\n")
        tls = ["--tls-cert", cls.path("server.pem"), "--tls-key", cls.path("server.key")]
        cls.daemons = []
        for name, flags in [("plain", []), ("tls", tls + ["--auth-token-file", token_file]),
                            ("mtls", tls + ["--tls-client-ca", cls.path("ca.pem")])]:
            daemon, port, log = sedtest.start_daemon(model, os.path.join(cls.dir, name + ".log"), *flags)
            cls.daemons.append((daemon, log))
            setattr(cls, name + "_port", port)

    @classmethod
    def tearDownClass(cls):
        for daemon, log in cls.daemons:
            daemon.terminate()
            daemon.wait(timeout=10)
            log.close()
        shutil.rmtree(cls.dir, ignore_errors=True)

    @classmethod
    def path(cls, name):
        return os.path.join(cls.pki, name)

    def session(self, client):
        """70 robot samples in 7 messages, then end: the decisions (t, p_sed, label) and the goodbye."""
        decisions = []
        for k in range(7):
            client.send_samples([(sed_pb2.STREAM_ROBOT, 0.1 * j, [0.5, 1.0, 0.1 * k, 0.2, 1.1, 1.0, 1.0], 0)
                                 for j in range(10 * k, 10 * k + 10)])
            decisions += [m.decision for m in client.messages(timeout=0.0) if m.HasField("decision")]
        rest, errors, goodbye = client.end()
        client.close()
        self.assertEqual(errors, [])
        return [(d.t, d.p_sed, d.label) for d in decisions + rest], goodbye

    def test_tls_decisions_equal_plain(self):
        plain, _ = self.session(sedmon.Client.connect("127.0.0.1", self.plain_port, robot_id="py"))
        tls, goodbye = self.session(sedmon.Client.connect("127.0.0.1", self.tls_port, robot_id="py",
                                                      auth_token=self.token, tls_ca=self.path("ca.pem")))
        self.assertEqual(len(plain), 4)
        self.assertEqual(tls, plain)
        self.assertEqual(goodbye.samples_received, 70)
        # "localhost" is in the certificate too.
        sedmon.Client.connect("127.0.0.1", self.tls_port, auth_token=self.token, tls_ca=self.path("ca.pem"),
                          server_hostname="localhost").close()

    def test_token_is_required_over_tls(self):
        with self.assertRaisesRegex(sedmon.ProtocolError, "UNAUTHENTICATED"):
            sedmon.Client.connect("127.0.0.1", self.tls_port, tls_ca=self.path("ca.pem"))
        with self.assertRaisesRegex(sedmon.ProtocolError, "UNAUTHENTICATED"):
            sedmon.Client.connect("127.0.0.1", self.tls_port, auth_token=self.token + "x", tls_ca=self.path("ca.pem"))

    def test_plain_client_to_tls_port_fails_cleanly(self):
        with self.assertRaises((sedmon.ProtocolError, ConnectionError)):
            sedmon.Client.connect("127.0.0.1", self.tls_port, auth_token=self.token, timeout=5.0)
        # The daemon goes on serving TLS clients.
        sedmon.Client.connect("127.0.0.1", self.tls_port, auth_token=self.token, tls_ca=self.path("ca.pem")).close()

    def test_wrong_ca_or_host_name_fails_verification(self):
        with self.assertRaisesRegex(ssl.SSLCertVerificationError, "unable to get local issuer certificate"):
            sedmon.Client.connect("127.0.0.1", self.tls_port, auth_token=self.token, tls_ca=self.path("other_ca.pem"))
        with self.assertRaisesRegex(ssl.SSLCertVerificationError, "[Hh]ostname mismatch"):
            sedmon.Client.connect("127.0.0.1", self.tls_port, auth_token=self.token, tls_ca=self.path("ca.pem"),
                              server_hostname="robots.example.org")

    def test_mutual_tls_needs_a_client_certificate(self):
        with self.assertRaises((ssl.SSLError, sedmon.ProtocolError, ConnectionError)):
            sedmon.Client.connect("127.0.0.1", self.mtls_port, tls_ca=self.path("ca.pem"), timeout=5.0)
        context = sedmon.tls_context(self.path("ca.pem"), self.path("client.pem"), self.path("client.key"))
        decisions, _ = self.session(sedmon.Client.connect("127.0.0.1", self.mtls_port, ssl_context=context))
        self.assertEqual(len(decisions), 4)


if __name__ == "__main__":
    unittest.main()
