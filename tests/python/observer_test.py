"""Observers (proto/sed.proto Observe, docs/daemon.md "Observers") against a real sed_daemon: while
two robots replay at 20x, an observer of every session gets each one's start, every decision the
robot got (the same t and p) and its end; an observer of one robot_id gets only that robot's; one
that joins mid-session catches up on the open session and misses nothing after; one that asks for
ended sessions gets those that ended before it came, with their true totals; the live page's
/events stream carries the same decisions as Server-Sent Events. An observer that sends samples,
or has the wrong token, is refused."""
import csv
import http.client
import json
import os
import subprocess
import sys
import time
import unittest

BIN = os.environ.get("SED_BINARY_DIR", "build")
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.environ.get("SED_PYTHON_DIR", os.path.join(BIN, "python")))  # the sedmon package

import sedtest  # noqa: E402
import sedmon  # noqa: E402
from sedmon import sed_pb2  # noqa: E402

TOKEN = "observer-test-token"


def read_decisions(path):
    with open(path, newline="") as f:
        return [(float(r["t"]), float(r["p_sed"]), int(r["decision"])) for r in csv.DictReader(f)]


class ObserverTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        sedtest.lr_daemon_with_http(cls, "sedmon_observer_", TOKEN)
        cls.interactions = sedtest.interactions(cls.corpus)[:2]

    @classmethod
    def tearDownClass(cls):
        sedtest.stop_daemon_and_clean(cls)

    def replay(self, iid, robot, speed="20"):
        out = os.path.join(self.dir, "%s_%s.csv" % (robot, iid))
        p = subprocess.Popen([os.path.join(BIN, "bin", "sed_replay"), "--corpus", self.corpus, "--interaction",
                              iid, "--speed", speed, "--connect", "127.0.0.1:%d" % self.port, "--robot-id", robot,
                              "--auth-token-file", self.token_file, "--quiet", "--out", out],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        return p, out

    def finish(self, replay):
        p, out = replay
        stderr = p.communicate(timeout=120)[1]
        self.assertEqual(p.returncode, 0, stderr)
        return read_decisions(out)

    @staticmethod
    def collect(observer, until, events):
        """Reads events into the list until until(events) or 60 s."""
        deadline = time.monotonic() + 60
        while not until(events) and time.monotonic() < deadline:
            for e in observer.events(timeout=0.5):
                events.append(e)
                if until(events):
                    return

    def assertSameDecisions(self, seen, sent):
        self.assertEqual(len(seen), len(sent))
        for (t, p, label), (t2, p2, label2) in zip(seen, sent):
            self.assertAlmostEqual(t, t2, places=4)
            self.assertAlmostEqual(p, p2, delta=1e-6)
            self.assertEqual(label, label2)

    @staticmethod
    def by_session(events):
        sessions = {}
        for e in events:
            s = sessions.setdefault(e.connection, {"robot": e.robot_id, "kinds": [], "decisions": []})
            s["kinds"].append(e.kind)
            if e.kind == sed_pb2.SessionEvent.DECISION:
                s["decisions"].append((e.decision.t, e.decision.p_sed, e.decision.label))
            if e.kind == sed_pb2.SessionEvent.ENDED:
                s["goodbye"] = e.goodbye
        return sessions

    def test_observers_see_every_decision_of_the_sessions_they_watch(self):
        everyone = sedmon.Client.observe("127.0.0.1", self.port, auth_token=TOKEN, observer_id="all")
        only_b = sedmon.Client.observe("127.0.0.1", self.port, auth_token=TOKEN, robot_id="robot-b")
        self.assertEqual(everyone.welcome.protocol_version, 1)
        self.assertGreater(everyone.welcome.tau, 0)
        a = self.replay(self.interactions[0], "robot-a")
        b = self.replay(self.interactions[1], "robot-b")
        sent_a, sent_b = self.finish(a), self.finish(b)
        ended = lambda n: lambda ev: sum(e.kind == sed_pb2.SessionEvent.ENDED for e in ev) >= n  # noqa: E731
        all_events, b_events = [], []
        self.collect(everyone, ended(2), all_events)
        self.collect(only_b, ended(1), b_events)
        sessions = self.by_session(all_events)
        robots = {s["robot"]: s for s in sessions.values()}
        self.assertEqual(sorted(robots), ["robot-a", "robot-b"])
        for robot, sent in (("robot-a", sent_a), ("robot-b", sent_b)):
            s = robots[robot]
            self.assertEqual(s["kinds"][0], sed_pb2.SessionEvent.STARTED)
            self.assertEqual(s["kinds"][-1], sed_pb2.SessionEvent.ENDED)
            self.assertSameDecisions(s["decisions"], sent)
            self.assertEqual(s["goodbye"].decisions_sent, len(sent))
            self.assertEqual(s["goodbye"].reason, "end of session")
        b_sessions = self.by_session(b_events)
        self.assertEqual([s["robot"] for s in b_sessions.values()], ["robot-b"])
        self.assertSameDecisions(list(b_sessions.values())[0]["decisions"], sent_b)
        everyone.close()
        only_b.close()

    def test_a_late_observer_catches_up_and_misses_nothing_after(self):
        a = self.replay(self.interactions[0], "robot-late", speed="10")
        # Wait for the session's first decisions, then join.
        first = sedmon.Client.observe("127.0.0.1", self.port, auth_token=TOKEN)
        early = []
        self.collect(first, lambda ev: sum(e.kind == sed_pb2.SessionEvent.DECISION for e in ev) >= 5, early)
        late = sedmon.Client.observe("127.0.0.1", self.port, auth_token=TOKEN)
        sent = self.finish(a)
        events = []
        self.collect(late, lambda ev: any(e.kind == sed_pb2.SessionEvent.ENDED for e in ev), events)
        s = [v for v in self.by_session(events).values() if v["robot"] == "robot-late"][0]
        self.assertEqual(s["kinds"][0], sed_pb2.SessionEvent.STARTED)  # the catch-up's
        seen = s["decisions"]
        self.assertGreaterEqual(len(seen), 5)  # the catch-up has the decisions made before it came
        self.assertSameDecisions(seen, sent[len(sent) - len(seen):])  # a suffix: nothing missing
        first.close()
        late.close()

    def test_ended_sessions_come_to_a_late_observer_that_asks(self):
        sent = self.finish(self.replay(self.interactions[0], "robot-gone", speed="max"))
        asks = sedmon.Client.observe("127.0.0.1", self.port, auth_token=TOKEN, ended_sessions=True)
        events = list(asks.events(timeout=1.0))
        gone = [e for e in events if e.robot_id == "robot-gone"]
        self.assertEqual([e.kind for e in gone], [sed_pb2.SessionEvent.STARTED, sed_pb2.SessionEvent.ENDED])
        self.assertTrue(all(e.catch_up for e in gone))
        ended = gone[1]
        self.assertEqual(ended.goodbye.reason, "end of session")
        self.assertEqual(ended.totals.decisions, len(sent))
        self.assertEqual(ended.totals.sed_decisions, sum(label for _, _, label in sent))
        self.assertAlmostEqual(ended.totals.last_decision.t, sent[-1][0], places=4)
        self.assertGreaterEqual(ended.unix_time, ended.totals.started_unix_time)
        asks.close()
        # An observer that does not ask (as every observer before the field) gets open sessions only.
        plain = sedmon.Client.observe("127.0.0.1", self.port, auth_token=TOKEN)
        self.assertEqual([e for e in plain.events(timeout=1.0) if e.robot_id == "robot-gone"], [])
        plain.close()

    def test_the_event_stream_carries_the_same_decisions(self):
        c = http.client.HTTPConnection("127.0.0.1", self.http_port, timeout=30)
        c.request("GET", "/events")
        self.assertEqual(c.getresponse().status, 401)
        c.close()
        c = http.client.HTTPConnection("127.0.0.1", self.http_port, timeout=30)
        c.request("GET", "/events?token=" + TOKEN)
        r = c.getresponse()
        self.assertEqual(r.status, 200)
        self.assertEqual(r.getheader("Content-Type"), "text/event-stream")
        sent = self.finish(self.replay(self.interactions[1], "robot-sse"))
        decisions = []
        while True:
            line = r.fp.readline().decode()
            self.assertTrue(line, "the stream ended early")
            if not line.startswith("data: "):
                continue
            e = json.loads(line[6:])
            if e["robot"] != "robot-sse":
                continue
            if e["kind"] == "decision":
                decisions.append((e["t"], e["p"], e["label"]))
            if e["kind"] == "ended":
                self.assertEqual(e["decisions"], len(sent))
                break
        c.close()
        self.assertSameDecisions(decisions, sent)
        status, page = self.get_page()
        self.assertEqual(status, 200)
        self.assertIn("EventSource", page)
        self.assertNotRegex(page, r"(src|href)=\"?https?:")  # no external assets

    def get_page(self):
        c = http.client.HTTPConnection("127.0.0.1", self.http_port, timeout=10)
        c.request("GET", "/")
        r = c.getresponse()
        body = r.read().decode()
        c.close()
        return r.status, body

    def test_an_observer_is_read_only_and_needs_the_token(self):
        with self.assertRaisesRegex(sedmon.ProtocolError, "UNAUTHENTICATED"):
            sedmon.Client.observe("127.0.0.1", self.port, auth_token="wrong")
        o = sedmon.Client.observe("127.0.0.1", self.port, auth_token=TOKEN)
        o.send_samples([(sed_pb2.STREAM_ROBOT, 0.0, [0.0] * 7, 0)])
        with self.assertRaisesRegex(sedmon.ProtocolError, "BAD_MESSAGE: .*samples from an observer"):
            list(o.events(timeout=2.0))
        o.close()
        # EndSession ends an observer politely.
        o = sedmon.Client.observe("127.0.0.1", self.port, auth_token=TOKEN)
        _, errors, goodbye = o.end()
        self.assertEqual(errors, [])
        self.assertEqual(goodbye.reason, "observer left")
        o.close()


if __name__ == "__main__":
    unittest.main()
