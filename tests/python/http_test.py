"""The daemon's HTTP side (sed_daemon --http, issue 14): /healthz and /readyz answer without the
token, /metrics needs it as a Bearer token and speaks the Prometheus text format, and its counters
are the daemon's: while one interaction is replayed through the TCP side (20x real time)
sedmon_decisions_total rises, and at the end it has grown by the decisions sed_replay received. Read with Python's http.client, a real HTTP/1.1 client
over a real socket, and with curl when the machine has it."""
import csv
import http.client
import os
import re
import shutil
import subprocess
import sys
import time
import unittest

sys.path.insert(0, os.path.dirname(__file__))
import sedtest  # noqa: E402

TOKEN = "s3cret-token-for-the-http-test"


def get(port, path, token=None, method="GET"):
    c = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    headers = {"Authorization": "Bearer " + token} if token else {}
    c.request(method, path, headers=headers)
    r = c.getresponse()
    body = r.read().decode()
    c.close()
    return r.status, dict(r.getheaders()), body


def parse_prometheus(text):
    """{name{labels}: value}; checks every sample's family was declared with HELP and TYPE first."""
    declared, samples = set(), {}
    for line in text.splitlines():
        if line.startswith("# HELP ") or line.startswith("# TYPE "):
            declared.add(line.split()[2])
            continue
        m = re.fullmatch(r"([a-z_]+)(\{[^}]*\})? (\S+)", line)
        assert m, "not a sample line: %r" % line
        family = re.sub(r"_(bucket|sum|count)$", "", m.group(1))
        assert m.group(1) in declared or family in declared, "undeclared family %s" % m.group(1)
        samples[m.group(1) + (m.group(2) or "")] = float(m.group(3))
    return samples


class HttpTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        sedtest.lr_daemon_with_http(cls, "sedmon_http_", TOKEN)

    @classmethod
    def tearDownClass(cls):
        sedtest.stop_daemon_and_clean(cls)

    def test_health_and_readiness_need_no_token(self):
        self.assertEqual(get(self.http_port, "/healthz")[::2], (200, "ok\n"))
        self.assertEqual(get(self.http_port, "/readyz")[::2], (200, "ready\n"))

    def test_metrics_need_the_token(self):
        status, headers, _ = get(self.http_port, "/metrics")
        self.assertEqual(status, 401)
        self.assertEqual(headers.get("WWW-Authenticate"), "Bearer")
        self.assertEqual(get(self.http_port, "/metrics", token="wrong")[0], 401)
        status, headers, body = get(self.http_port, "/metrics", token=TOKEN)
        self.assertEqual(status, 200)
        self.assertTrue(headers["Content-Type"].startswith("text/plain; version=0.0.4"))
        parse_prometheus(body)

    def test_other_paths_and_methods(self):
        self.assertEqual(get(self.http_port, "/nope", token=TOKEN)[0], 404)
        self.assertEqual(get(self.http_port, "/metrics", token=TOKEN, method="POST")[0], 405)
        self.assertEqual(get(self.http_port, "/healthz?probe=1")[0], 200)

    def test_metrics_count_what_the_tcp_side_did(self):
        before = parse_prometheus(get(self.http_port, "/metrics", token=TOKEN)[2])
        iid = sedtest.interactions(self.corpus)[0]
        out = os.path.join(self.dir, "online.csv")
        # At 20x real time the replay lasts a few seconds: /metrics is read while it runs too.
        replay = subprocess.Popen([os.path.join(sedtest.BINARY_DIR, "bin", "sed_replay"), "--corpus",
                                   self.corpus, "--interaction", iid, "--speed", "20", "--connect",
                                   "127.0.0.1:%d" % self.port, "--auth-token-file", self.token_file, "--quiet",
                                   "--out", out], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        during = []
        while replay.poll() is None:
            during.append(parse_prometheus(get(self.http_port, "/metrics", token=TOKEN)[2])["sedmon_decisions_total"])
            time.sleep(0.2)
        stderr = replay.communicate(timeout=60)[1]
        self.assertEqual(replay.returncode, 0, stderr)
        with open(out, newline="") as f:
            decisions = len(list(csv.DictReader(f)))
        self.assertGreater(decisions, 0)
        after = parse_prometheus(get(self.http_port, "/metrics", token=TOKEN)[2])
        self.assertEqual(after["sedmon_decisions_total"] - before["sedmon_decisions_total"], decisions)
        # The count rose while the replay ran: some reading strictly between the two ends.
        self.assertEqual(during, sorted(during))
        self.assertTrue(any(before["sedmon_decisions_total"] < d < after["sedmon_decisions_total"] for d in during),
                        during)
        self.assertEqual(after["sedmon_sessions_total"] - before["sedmon_sessions_total"], 1)
        self.assertEqual(after["sedmon_sessions_open"], 0)
        self.assertGreater(after["sedmon_samples_received_total"], before["sedmon_samples_received_total"])
        self.assertEqual(after['sedmon_samples_rejected_total{reason="late"}'], 0)
        # Every decision lands in the server-time histogram, whose buckets are cumulative.
        grown = after["sedmon_decision_server_seconds_count"] - before["sedmon_decision_server_seconds_count"]
        self.assertEqual(grown, decisions)
        self.assertEqual(after['sedmon_decision_server_seconds_bucket{le="+Inf"}'],
                         after["sedmon_decision_server_seconds_count"])
        buckets = [v for k, v in after.items() if k.startswith("sedmon_decision_server_seconds_bucket")]
        self.assertEqual(buckets, sorted(buckets))
        self.assertGreater(after["sedmon_decision_server_seconds_sum"], 0)
        self.assertEqual(after['sedmon_errors_total{code="BAD_SAMPLE"}'], 0)
        info = [k for k in after if k.startswith("sedmon_model_info{")]
        self.assertEqual(len(info), 1)
        self.assertIn('kind="lr"', info[0])
        self.assertEqual(after['sedmon_model_reloads_total{result="ok"}'], 0)

    @unittest.skipUnless(shutil.which("curl"), "no curl on this machine")
    def test_curl_reads_them_too(self):
        p = subprocess.run(["curl", "-sf", "http://127.0.0.1:%d/healthz" % self.http_port],
                           capture_output=True, text=True, timeout=10)
        self.assertEqual((p.returncode, p.stdout), (0, "ok\n"))
        p = subprocess.run(["curl", "-sf", "-H", "Authorization: Bearer " + TOKEN,
                            "http://127.0.0.1:%d/metrics" % self.http_port], capture_output=True, text=True,
                           timeout=10)
        self.assertEqual(p.returncode, 0)
        self.assertIn("# TYPE sedmon_decisions_total counter", p.stdout)


if __name__ == "__main__":
    unittest.main()
