"""tools/sedmon_client.py against a real sed_daemon process on loopback (model from train_sed fit)."""

import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import unittest

BIN = os.environ.get("SED_BINARY_DIR", "build")
sys.path.insert(0, os.environ.get("SED_PYTHON_DIR", os.path.join(BIN, "python")))
sys.path.insert(0, os.path.join(os.environ.get("SED_SOURCE_DIR", "."), "tools"))

import sed_pb2  # noqa: E402
import sedmon_client as sc  # noqa: E402


def run(*argv):
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


class FrameTest(unittest.TestCase):
    def test_every_prefix_needs_more_and_oversized_is_bad(self):
        m = sed_pb2.ClientMessage()
        m.hello.robot_id = "pepper"
        frame = sc.encode_frame(m)
        for n in range(len(frame)):
            self.assertEqual(sc.decode_frame(frame[:n])[0], sc.NEED_MORE, n)
        status, payload, consumed = sc.decode_frame(frame + b"\x00")
        self.assertEqual((status, consumed), (sc.GOOD, len(frame)))
        self.assertEqual(sc.decode_frame(sc.encode_varint32(sc.MAX_FRAME_BYTES + 1))[0], sc.BAD)
        self.assertEqual(sc.decode_frame(b"\xff\xff\xff\xff\xff\x01")[0], sc.BAD)


class DaemonTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.dir = tempfile.mkdtemp(prefix="sedmon_client_test_")
        train_sed = os.path.join(BIN, "train", "train_sed")
        corpus = os.path.join(cls.dir, "corpus")
        run(train_sed, "corpus", "synth", "--out", corpus, "--interactions", "3", "--duration-scale", "0.1",
            "--threads", "1")
        cls.model = os.path.join(cls.dir, "dnn.pt")
        run(train_sed, "fit", "--corpus", corpus, "--threads", "1", "--model", "dnn", "--max-epochs", "1",
            "--hidden1", "8", "--hidden2", "4", "--calibration", "none", "--out", cls.model)
        cls.log = open(os.path.join(cls.dir, "daemon.log"), "w+")
        cls.daemon = subprocess.Popen([os.path.join(BIN, "infer", "sed_daemon"), "--model", cls.model,
                                       "--listen", "127.0.0.1:0"], stderr=cls.log)
        deadline = time.monotonic() + 30
        cls.port = None
        while time.monotonic() < deadline and cls.port is None:
            with open(cls.log.name) as f:
                found = re.search(r"event=listening address=127\.0\.0\.1:(\d+)", f.read())
            if found:
                cls.port = int(found.group(1))
            else:
                time.sleep(0.05)
        assert cls.port, "sed_daemon did not start"

    @classmethod
    def tearDownClass(cls):
        cls.daemon.terminate()
        cls.daemon.wait(timeout=10)
        cls.log.close()
        shutil.rmtree(cls.dir, ignore_errors=True)

    def robot(self, t):
        return (sed_pb2.STREAM_ROBOT, t, [0.5, 1.0, 0.1, 0.2, 1.1, 1.0, 1.0], 0)

    def test_welcome_decisions_and_goodbye(self):
        c = sc.Client.connect("127.0.0.1", self.port, robot_id="py", session_id="s1")
        w = c.welcome
        self.assertTrue(w.model_id.startswith("dnn-"))
        self.assertEqual((w.tau, w.eta, w.block_seconds), (5.0, 2.0, 0.5))
        self.assertEqual([len(s.values) for s in w.schema], [7, 22, 16, 3])
        self.assertEqual(w.limits.max_frame_bytes, sc.MAX_FRAME_BYTES)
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

    def test_bad_sample_is_named_and_not_fatal(self):
        c = sc.Client.connect("127.0.0.1", self.port, robot_id="py", session_id="s2")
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
        c = sc.Client(__import__("socket").create_connection(("127.0.0.1", self.port)))
        m = sed_pb2.ClientMessage()
        m.samples.samples.add().stream = sed_pb2.STREAM_ROBOT
        c.send(m)
        error = c.read(5.0).error
        self.assertEqual(error.code, sed_pb2.Error.BAD_MESSAGE)
        self.assertFalse(error.fatal)
        c.send_raw(sc.encode_varint32(sc.MAX_FRAME_BYTES + 1))
        error = c.read(5.0).error
        self.assertEqual(error.code, sed_pb2.Error.BAD_FRAME)
        self.assertTrue(error.fatal)
        self.assertTrue(c.read(5.0).HasField("goodbye"))
        self.assertIsNone(c.read(5.0))  # closed
        c.close()
        self.assertIsNone(self.daemon.poll())  # still serving
        sc.Client.connect("127.0.0.1", self.port).close()


if __name__ == "__main__":
    unittest.main()
