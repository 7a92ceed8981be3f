"""tools/sedmon_client.py against a real sed_daemon process on loopback (model from train_sed fit)."""

import os
import shutil
import ssl
import subprocess
import sys
import tempfile
import unittest

BIN = os.environ.get("SED_BINARY_DIR", "build")
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.environ.get("SED_PYTHON_DIR", os.path.join(BIN, "python")))
sys.path.insert(0, os.path.join(os.environ.get("SED_SOURCE_DIR", "."), "tools"))

import sed_pb2  # noqa: E402
import sedtest  # noqa: E402  (test plumbing: paths, starting the daemon)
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
        cls.daemon, cls.port, cls.log = sedtest.start_daemon(cls.model, os.path.join(cls.dir, "daemon.log"))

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


class SecurityTest(unittest.TestCase):
    """The client over TLS (a throwaway CA made at test time by tests/data/tls/make_test_pki.sh) and with a
    token, against a plain daemon serving the same model."""

    @classmethod
    def setUpClass(cls):
        cls.dir = tempfile.mkdtemp(prefix="sedmon_client_security_")
        source = os.environ.get("SED_SOURCE_DIR", ".")
        cls.pki = os.path.join(cls.dir, "pki")
        run(os.path.join(source, "tests", "data", "tls", "make_test_pki.sh"), cls.pki)
        train_sed = os.path.join(BIN, "train", "train_sed")
        corpus = os.path.join(cls.dir, "corpus")
        run(train_sed, "corpus", "synth", "--out", corpus, "--interactions", "2", "--duration-scale", "0.1",
            "--threads", "1")
        model = os.path.join(cls.dir, "dnn.pt")
        run(train_sed, "fit", "--corpus", corpus, "--threads", "1", "--model", "dnn", "--max-epochs", "1",
            "--hidden1", "8", "--hidden2", "4", "--calibration", "none", "--out", model)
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
        plain, _ = self.session(sc.Client.connect("127.0.0.1", self.plain_port, robot_id="py"))
        tls, goodbye = self.session(sc.Client.connect("127.0.0.1", self.tls_port, robot_id="py",
                                                      auth_token=self.token, tls_ca=self.path("ca.pem")))
        self.assertEqual(len(plain), 4)
        self.assertEqual(tls, plain)
        self.assertEqual(goodbye.samples_received, 70)
        # "localhost" is in the certificate too.
        sc.Client.connect("127.0.0.1", self.tls_port, auth_token=self.token, tls_ca=self.path("ca.pem"),
                          server_hostname="localhost").close()

    def test_token_is_required_over_tls(self):
        with self.assertRaisesRegex(sc.ProtocolError, "UNAUTHENTICATED"):
            sc.Client.connect("127.0.0.1", self.tls_port, tls_ca=self.path("ca.pem"))
        with self.assertRaisesRegex(sc.ProtocolError, "UNAUTHENTICATED"):
            sc.Client.connect("127.0.0.1", self.tls_port, auth_token=self.token + "x", tls_ca=self.path("ca.pem"))

    def test_plain_client_to_tls_port_fails_cleanly(self):
        with self.assertRaises((sc.ProtocolError, ConnectionError)):
            sc.Client.connect("127.0.0.1", self.tls_port, auth_token=self.token, timeout=5.0)
        # The daemon goes on serving TLS clients.
        sc.Client.connect("127.0.0.1", self.tls_port, auth_token=self.token, tls_ca=self.path("ca.pem")).close()

    def test_wrong_ca_or_host_name_fails_verification(self):
        with self.assertRaisesRegex(ssl.SSLCertVerificationError, "unable to get local issuer certificate"):
            sc.Client.connect("127.0.0.1", self.tls_port, auth_token=self.token, tls_ca=self.path("other_ca.pem"))
        with self.assertRaisesRegex(ssl.SSLCertVerificationError, "[Hh]ostname mismatch"):
            sc.Client.connect("127.0.0.1", self.tls_port, auth_token=self.token, tls_ca=self.path("ca.pem"),
                              server_hostname="robots.example.org")

    def test_mutual_tls_needs_a_client_certificate(self):
        with self.assertRaises((ssl.SSLError, sc.ProtocolError, ConnectionError)):
            sc.Client.connect("127.0.0.1", self.mtls_port, tls_ca=self.path("ca.pem"), timeout=5.0)
        context = sc.tls_context(self.path("ca.pem"), self.path("client.pem"), self.path("client.key"))
        decisions, _ = self.session(sc.Client.connect("127.0.0.1", self.mtls_port, ssl_context=context))
        self.assertEqual(len(decisions), 4)


if __name__ == "__main__":
    unittest.main()
