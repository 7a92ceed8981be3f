"""sed_daemon says when it is ready without its log being read (infer/server/include/sedmon/readiness.h): --ready-fd N
gets READY=1 and the ports on a pipe, then the pipe closes; under systemd (Type=notify) the
daemon speaks sd_notify's datagram protocol to $NOTIFY_SOCKET: READY=1 with a STATUS once
listening, RELOADING=1 then READY=1 around SIGHUP, STOPPING=1 at SIGTERM. The systemd side is a
real AF_UNIX datagram socket here, as systemd's own is (sd_notify(3))."""
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import unittest

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import sedtest  # noqa: E402


class ReadinessTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.dir = tempfile.mkdtemp(prefix="sedmon_ready_")
        corpus = os.path.join(cls.dir, "corpus")
        sedtest.run("corpus", "synth", "--out", corpus, "--interactions", 4, "--seed", 3, "--duration-scale", 0.1)
        cls.model = os.path.join(cls.dir, "lr.pt")
        sedtest.run("fit", "--corpus", corpus, "--model", "lr", "--tau", 1, "--eta", 0, "--threads", 1,
                    "--out", cls.model)

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.dir, True)

    def test_ready_fd_gives_both_ports(self):
        daemon, port, log = sedtest.start_daemon(self.model, os.path.join(self.dir, "fd.log"), "--http",
                                                 "127.0.0.1:0")
        try:
            self.assertGreater(port, 0)
            self.assertGreater(daemon.http_port, 0)
            self.assertNotEqual(port, daemon.http_port)
            socket.create_connection(("127.0.0.1", port), timeout=5).close()  # it does listen
        finally:
            daemon.terminate()
            self.assertEqual(daemon.wait(timeout=10), 0)
            log.close()

    def test_systemd_notify_protocol(self):
        path = os.path.join(self.dir, "notify.sock")
        server = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        server.bind(path)
        server.settimeout(60)
        env = dict(os.environ, NOTIFY_SOCKET=path)
        with open(os.path.join(self.dir, "notify.log"), "w") as log:
            daemon = subprocess.Popen([os.path.join(sedtest.BINARY_DIR, "bin", "sed_daemon"), "--model",
                                       self.model, "--listen", "127.0.0.1:0"], stderr=log, env=env)
            try:
                def receive():
                    return dict(line.split("=", 1) for line in server.recv(4096).decode().splitlines())
                ready = receive()
                self.assertEqual(ready["READY"], "1")
                self.assertEqual(ready["MAINPID"], str(daemon.pid))
                self.assertIn("serving lr-tau1-eta0", ready["STATUS"])
                daemon.send_signal(signal.SIGHUP)
                self.assertEqual(receive(), {"RELOADING": "1"})
                again = receive()
                self.assertEqual(again["READY"], "1")
                daemon.send_signal(signal.SIGTERM)
                self.assertEqual(receive(), {"STOPPING": "1"})
                self.assertEqual(daemon.wait(timeout=10), 0)
            finally:
                if daemon.poll() is None:
                    daemon.kill()
                server.close()


if __name__ == "__main__":
    unittest.main()
