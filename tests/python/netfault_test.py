"""Network faults (issue 26, part 9), inside network namespaces this test makes and always deletes:
sed_daemon runs in one (`srv`), the robot the fault hits in a second (`bad`), a fleet of robots in a
third (`good`); veth pairs srv<->bad (169.254.71.0/30) and srv<->good (169.254.72.0/30) with
link-local addresses that exist only there, so nothing leaves the namespaces. The faults:

- the bad robot's link goes down mid-session (`ip link set DEV down`: every packet dropped, no FIN,
  no RST): the daemon closes that session within its idle timeout and frees it (sessions_open, its
  file descriptors);
- the daemon's packets to the bad robot are dropped (an nftables rule in srv, third_party/packages.txt):
  the Python client notices within its ack_timeout (TCP_USER_TIMEOUT), reconnects once the rule is
  gone, and gets decisions again; sed_stream (the C++ sed::Client, its default ack timeout) does the
  same and, with its replay buffer, loses no decision of predict's;
- slow-loris: six connections from bad each trickle a hello a byte a second: the daemon takes at
  most --max-sessions-per-peer of them and closes each at --frame-timeout-s from its first byte
  (bytes restart the idle timeout, not the frame's).

In each, the fleet streams corpus interactions beside the fault, and its decisions equal `train_sed
predict`'s within 1e-6; its delay (decision received minus when the message closing its block was
sent) is measured before, during and after the fault. The figures are printed (NETFAULT lines on stderr)
and recorded in docs/reliability.md. Needs root (namespaces) and nft; skipped, saying why, without
root or without network namespaces."""

import bisect
import ctypes
import json
import math
import os
import re
import select
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
import unittest
import urllib.request

BIN = os.environ.get("SED_BINARY_DIR", "build")
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.environ.get("SED_PYTHON_DIR", os.path.join(BIN, "python")))

import raw_values_test as rv  # noqa: E402  (the samples a robot sends for an interaction)
import restart_test as rt  # noqa: E402  (the tools' files written as they would be, for sed_stream)
import sedtest  # noqa: E402
import sedmon  # noqa: E402
from sedmon import sed_pb2  # noqa: E402

TRAIN_SED = os.path.join(BIN, "bin", "train_sed")
NS_PREFIX = "sednf-"  # every namespace of this test: sednf-<pid>-<role>
CLONE_NEWNET = 0x40000000
SRV_BAD, BAD_ADDR = "169.254.71.1", "169.254.71.2"
SRV_GOOD, GOOD_ADDR = "169.254.72.1", "169.254.72.2"
FLEET = 3             # robots beside the fault, streaming the three longest interactions
FLEET_SPEED = 4.0     # the fleet's robot time runs this much faster than wall time (14-24 s of wall time)
TOLERANCE = 1e-6      # |p_sed - predict's|
_libc = ctypes.CDLL(None, use_errno=True)


def ip(*args, check=True):
    p = subprocess.run(["ip", *args], capture_output=True, text=True)
    if check and p.returncode != 0:
        raise RuntimeError("ip %s: %s" % (" ".join(args), p.stderr.strip()))
    return p


def nft(ns, *args):
    if shutil.which("nft") is None:
        raise RuntimeError("no `nft` command: install nftables (third_party/packages.txt; tools/setup.sh does)")
    p = subprocess.run(["ip", "netns", "exec", ns, "nft", *args], capture_output=True, text=True)
    if p.returncode != 0:
        raise RuntimeError("nft %s in %s: %s" % (" ".join(args), ns, p.stderr.strip()))


def delete_leftovers():
    """Namespaces of this test left by a run that died (its pid is gone)."""
    for line in ip("netns", "list", check=False).stdout.splitlines():
        name = line.split()[0] if line.split() else ""
        m = re.match(re.escape(NS_PREFIX) + r"(\d+)-", name)
        if m and not os.path.exists("/proc/%s" % m.group(1)):
            ip("netns", "del", name, check=False)


class Net:
    """The three namespaces and two veth pairs; down() deletes them (the veths go with them)."""

    def __init__(self):
        tag = "%s%d-" % (NS_PREFIX, os.getpid())
        self.srv, self.bad, self.good = tag + "srv", tag + "bad", tag + "good"
        self.bad_dev = "vbad"  # bad's end of srv<->bad

    def up(self):
        for ns in (self.srv, self.bad, self.good):
            ip("netns", "add", ns)
            ip("-n", ns, "link", "set", "lo", "up")
        for peer, dev, srv_addr, addr in ((self.bad, self.bad_dev, SRV_BAD, BAD_ADDR),
                                          (self.good, "vgood", SRV_GOOD, GOOD_ADDR)):
            ip("-n", self.srv, "link", "add", "s" + dev, "type", "veth", "peer", "name", dev, "netns", peer)
            ip("-n", self.srv, "addr", "add", srv_addr + "/30", "dev", "s" + dev)
            ip("-n", peer, "addr", "add", addr + "/30", "dev", dev)
            ip("-n", self.srv, "link", "set", "s" + dev, "up")
            ip("-n", peer, "link", "set", dev, "up")

    def down(self):
        for ns in (self.srv, self.bad, self.good):
            ip("netns", "del", ns, check=False)


def enter_netns(name):
    """Moves the calling thread (only it: a network namespace is per thread) into namespace name."""
    fd = os.open("/run/netns/" + name, os.O_RDONLY)
    try:
        if _libc.setns(fd, CLONE_NEWNET) != 0:
            e = ctypes.get_errno()
            raise OSError(e, "setns %s: %s" % (name, os.strerror(e)))
    finally:
        os.close(fd)


class InNetns(threading.Thread):
    """fn(*args) on a thread of its own inside namespace ns; value() joins and returns or re-raises."""

    def __init__(self, ns, fn, *args):
        super().__init__(daemon=True)
        self.ns, self.fn, self.args = ns, fn, args
        self.result, self.error = None, None

    def run(self):
        try:
            enter_netns(self.ns)
            self.result = self.fn(*self.args)
        except BaseException as e:  # the test reads it: a robot that died is no silent pass
            self.error = e

    def value(self, timeout):
        self.join(timeout)
        if self.is_alive():
            raise AssertionError("%s did not finish within %.0f s" % (self.fn.__name__, timeout))
        if self.error is not None:
            raise self.error
        return self.result


def call_in(ns, fn, *args, timeout=10):
    t = InNetns(ns, fn, *args)
    t.start()
    return t.value(timeout)


def metrics(ns, http_port):
    """The daemon's /metrics (its HTTP side listens on 127.0.0.1 of its namespace) as {name: value}."""
    def get():
        with urllib.request.urlopen("http://127.0.0.1:%d/metrics" % http_port, timeout=5) as r:
            return r.read().decode()
    out = {}
    for line in call_in(ns, get).splitlines():
        if line and not line.startswith("#") and "{" not in line:
            name, value = line.rsplit(" ", 1)
            out[name] = float(value)
    return out


def open_fds(pid):
    return len(os.listdir("/proc/%d/fd" % pid))


def percentile(values, q):
    if not values:
        return float("nan")
    v = sorted(values)
    return v[min(len(v) - 1, int(math.ceil(q * len(v))) - 1)]


class Robot:
    """One robot streaming an interaction's samples (raw_values_test.interaction_samples) in one message
    per 0.1 s of robot time, robot time running `speed` times faster than wall time, reading its
    decisions between messages, then ending its session; or, once stop is set, closing its socket
    without a word (a robot the fault left for dead). Run on a thread inside a namespace
    (InNetns(ns, robot.run)). Records (robot.out, also returned), per decision, (t, p_sed, wall time
    received, delay s = received - when the message holding the first sample at or after t + 0.5 +
    lateness, the one that closes its block, was sent)."""

    def __init__(self, host, port, folder, speed, robot_id, **connect):
        self.host, self.port, self.folder, self.speed, self.robot_id = host, port, folder, speed, robot_id
        self.connect = connect
        self.stop = threading.Event()
        self.streaming = threading.Event()  # connected, samples read: the first message goes out now
        self.out = {"decisions": [], "goodbye": None, "gaps": [], "errors": []}
        self.client = None

    def run(self):
        c = sedmon.Client.connect(self.host, self.port, robot_id=self.robot_id, session_id=self.robot_id,
                                  **self.connect)
        self.client = c
        lateness = c.welcome.lateness_s
        samples = sorted(rv.interaction_samples(self.folder, sedmon.schema_columns(c.welcome)), key=lambda s: s.t)
        out = self.out
        t0 = samples[0].t
        start = time.monotonic()
        self.streaming.set()

        sent_t, sent_at = [], []  # per message sent: its last sample's t, when it went

        def take(m, now):
            if isinstance(m, sedmon.Gap):
                out["gaps"].append(m)
            elif m.HasField("decision"):
                d = m.decision
                k = bisect.bisect_left(sent_t, d.t + 0.5 + lateness - 1e-9)
                delay = now - sent_at[k] if k < len(sent_at) else math.nan
                out["decisions"].append((d.t, d.p_sed, now, delay))
            elif m.HasField("error"):
                out["errors"].append(m.error)
            elif m.HasField("goodbye"):
                out["goodbye"] = m.goodbye

        i = 0
        batch_end = t0 + 0.1
        while i < len(samples) and not self.stop.is_set():
            batch = []
            while i < len(samples) and samples[i].t < batch_end:
                batch.append(samples[i])
                i += 1
            due = start + (batch_end - t0) / self.speed
            while True:  # read until the batch is due (its samples' time has come)
                left = due - time.monotonic()
                m = c.read(max(0.0, left))
                if m is not None:
                    take(m, time.monotonic())
                if left <= 0 and m is None:
                    break
            if batch:
                c.send_samples(batch)
                sent_t.append(batch[-1].t)
                sent_at.append(time.monotonic())
            batch_end += 0.1
        if self.stop.is_set():
            c.close()
            return out
        message = sed_pb2.ClientMessage()
        message.end.SetInParent()
        c.send(message)
        for m in c.messages(timeout=10.0):
            take(m, time.monotonic())
        c.close()
        return out


class NetFaultTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        if os.geteuid() != 0:
            raise unittest.SkipTest("network namespaces need root (ip netns add); run the suite as root")
        if shutil.which("ip") is None:
            raise unittest.SkipTest("no `ip` command (iproute2)")
        probe = "%s%d-probe" % (NS_PREFIX, os.getpid())
        p = ip("netns", "add", probe, check=False)
        if p.returncode != 0:
            raise unittest.SkipTest("network namespaces are unavailable here: ip netns add: " + p.stderr.strip())
        ip("netns", "del", probe, check=False)
        delete_leftovers()
        cls.dir = tempfile.mkdtemp(prefix="sedmon_netfault_test_")
        cls.corpus, cls.model = sedtest.small_lstm(cls.dir, tau=2)
        predictions = os.path.join(cls.dir, "offline.csv")
        subprocess.run([TRAIN_SED, "predict", "--model", cls.model, "--corpus", cls.corpus, "--out", predictions],
                       check=True, stdout=subprocess.DEVNULL)
        cls.offline = {}
        for r in rv.read_rows(predictions, ","):
            cls.offline.setdefault(r["interaction"], []).append((float(r["t"]), float(r["p_sed"])))
        cls.by_length = sorted(cls.offline, key=lambda i: (cls.offline[i][-1][0], i))  # the shortest first

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.dir, ignore_errors=True)

    def setUp(self):
        self.started = time.monotonic()
        self.net = Net()
        self.addCleanup(self.net.down)  # also when up() or the test fails half-way
        self.net.up()
        self.figures = {}

    def tearDown(self):
        self.figures["test_wall_s"] = round(time.monotonic() - self.started, 2)
        print("NETFAULT %s %s" % (self.id().rsplit(".", 1)[-1], json.dumps(self.figures, sort_keys=True)),
              file=sys.stderr)
        self.assertLess(time.monotonic() - self.started, 60, "a network-fault scenario must take under a minute")

    def start_daemon(self, *flags):
        log_path = os.path.join(self.dir, self.id().rsplit(".", 1)[-1] + ".log")
        daemon, port, log = sedtest.start_daemon(self.model, log_path, "--http", "127.0.0.1:0", *flags,
                                                 listen="0.0.0.0:0", wrapper=("ip", "netns", "exec", self.net.srv))

        def stop():
            daemon.terminate()
            daemon.wait(timeout=10)
            log.close()
        self.addCleanup(stop)
        self.daemon, self.port, self.log_path = daemon, port, log_path
        return daemon

    def log(self):
        with open(self.log_path) as f:
            return f.read()

    def closes(self, robot_id):
        """The daemon's connection_close events of robot_id's sessions."""
        return [line for line in self.log().splitlines()
                if "event=connection_close" in line and "robot=%s " % robot_id in line + " "]

    def wait_for(self, pred, timeout, what):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if pred():
                return time.monotonic()
            time.sleep(0.02)
        self.fail("%s: not within %.1f s\n%s" % (what, timeout, self.log()[-3000:]))

    # -- the fleet --------------------------------------------------------------------------------
    def start_fleet(self):
        """FLEET robots in the good namespace, each streaming one of the longest interactions once."""
        self.fleet = []
        for k in range(FLEET):
            interaction = self.by_length[-1 - k]
            robot = Robot(SRV_GOOD, self.port, os.path.join(self.corpus, interaction), FLEET_SPEED,
                          "fleet%d" % k, timeout=5.0)
            robot.interaction = interaction
            thread = InNetns(self.net.good, robot.run)
            thread.start()
            self.fleet.append((robot, thread))
        self.wait_for(lambda: all(r.streaming.is_set() for r, _ in self.fleet), 15, "the fleet streaming")

    def finish_fleet(self, phases):
        """Waits for the fleet to finish; checks its decisions against predict's; figures: the fleet's
        delays in each phase {name: (from, to)} of wall time."""
        delays = {name: [] for name in phases}
        worst, count = 0.0, 0
        for robot, thread in self.fleet:
            s = thread.value(timeout=45)
            offline = self.offline[robot.interaction]
            self.assertEqual([e.message for e in s["errors"]], [], robot.robot_id)
            self.assertIsNotNone(s["goodbye"], robot.robot_id)
            self.assertEqual(s["gaps"], [], robot.robot_id)
            got = s["decisions"]
            self.assertEqual([round(t, 6) for t, *_ in got], [round(t, 6) for t, _ in offline], robot.robot_id)
            for (t, p, received, delay), (_, q) in zip(got, offline):
                worst = max(worst, abs(p - q))
                for name, (a, b) in phases.items():
                    if a <= received < b and not math.isnan(delay):  # nan: closed by the end
                        delays[name].append(delay)
            count += len(got)
        self.assertLessEqual(worst, TOLERANCE, "the fleet's decisions moved from predict's")
        self.figures["fleet_decisions"] = count
        self.figures["fleet_max_abs_dp_vs_predict"] = float("%.3g" % worst)
        for name, values in delays.items():
            self.figures["fleet_delay_ms_%s" % name] = {
                "n": len(values), "min": round(1000 * min(values), 1) if values else None,
                "p50": round(1000 * percentile(values, 0.5), 1),
                "p99": round(1000 * percentile(values, 0.99), 1),
                "max": round(1000 * max(values), 1) if values else None}
        return delays

    # -- the scenarios ----------------------------------------------------------------------------
    def sessions_and_fds(self):
        sessions = metrics(self.net.srv, self.daemon.http_port)["sedmon_sessions_open"]
        # The scrape's own HTTP connection can still hold a descriptor in the daemon for a moment after
        # the response (more so on a loaded machine): the fewest over 300 ms, since it only ever adds one.
        fds = []
        for _ in range(7):
            fds.append(open_fds(self.daemon.pid))
            time.sleep(0.05)
        return sessions, min(fds)

    def start_bad_robot(self, robot_id, **connect):
        """A robot in the bad namespace streaming the shortest interaction at real rate (longer than
        any scenario), once its session is open and it has streamed a second."""
        bad = Robot(SRV_BAD, self.port, os.path.join(self.corpus, self.by_length[0]), 1.0, robot_id, **connect)
        thread = InNetns(self.net.bad, bad.run)
        thread.start()
        self.wait_for(bad.streaming.is_set, 10, "the bad robot streaming")
        time.sleep(1.0)  # samples and decisions in flight
        return bad, thread

    def test_robot_whose_link_goes_down_is_closed_within_the_idle_timeout_and_freed(self):
        idle_s = 2.0
        self.start_daemon("--idle-timeout-s", idle_s)
        fds_idle = open_fds(self.daemon.pid)
        self.start_fleet()
        bad, bad_thread = self.start_bad_robot("badlink")
        with_bad = self.sessions_and_fds()
        down = time.monotonic()
        ip("-n", self.net.bad, "link", "set", self.net.bad_dev, "down")
        closed = self.wait_for(lambda: self.closes("badlink"), idle_s + 3, "the daemon closed the dead robot")
        fleet_alive = all(t.is_alive() for _, t in self.fleet)
        after = self.sessions_and_fds()
        idle_timeouts = metrics(self.net.srv, self.daemon.http_port)["sedmon_idle_timeouts_total"]
        bad.stop.set()
        self.assertTrue(fleet_alive, "the fleet must stream beside the fault")
        self.assertIn("idle timeout", self.closes("badlink")[0] + self.log())
        detection = closed - down
        self.assertGreaterEqual(detection, idle_s - 0.3)  # its last bytes came just before the fault
        self.assertLessEqual(detection, idle_s + 1.0)
        self.assertEqual(with_bad, (FLEET + 1, fds_idle + FLEET + 1))
        self.assertEqual(after, (FLEET, fds_idle + FLEET))  # its session and descriptor freed, the fleet's kept
        self.assertEqual(idle_timeouts, 1)
        self.finish_fleet({"before": (0, down), "during": (down, closed), "after": (closed, math.inf)})
        # The dead robot's own client may fail or not (its sends fill a buffer that nobody acknowledges):
        # what it sees is the next test's business.
        bad_thread.join(timeout=15)
        self.assertFalse(bad_thread.is_alive())
        if bad_thread.error is not None and not isinstance(bad_thread.error, OSError):
            raise bad_thread.error
        self.wait_for(lambda: self.sessions_and_fds() == (0, fds_idle), 5, "every session closed, fds back")
        self.figures.update({"idle_timeout_s": idle_s, "detection_s": round(detection, 3),
                             "daemon_fds_idle_with_after": [fds_idle, with_bad[1], after[1]],
                             "sessions_open_with_after": [with_bad[0], after[0]]})

    def test_client_whose_daemon_packets_are_dropped_notices_and_reconnects(self):
        ack_s, outage_s = 2.0, 5.0
        self.start_daemon("--idle-timeout-s", 3)
        self.start_fleet()
        policy = sedmon.ReconnectPolicy(max_attempts=100, initial_backoff=0.1, max_backoff=0.5, jitter=0.0)
        bad, bad_thread = self.start_bad_robot("dropped", timeout=1.0, ack_timeout=ack_s, reconnect=policy)
        nft(self.net.srv, "add", "table", "inet", "fault")
        nft(self.net.srv, "add", "chain", "inet", "fault", "out",
            "{ type filter hook output priority 0; policy accept; }")
        dropped = time.monotonic()
        nft(self.net.srv, "add", "rule", "inet", "fault", "out", "ip", "daddr", BAD_ADDR, "tcp", "sport",
            str(self.port), "drop")
        self.wait_for(lambda: bad.client.reconnecting, ack_s + 3, "the client noticed")
        gap = bad.client.last_gap
        fleet_alive = all(t.is_alive() for _, t in self.fleet)
        time.sleep(max(0.0, dropped + outage_s - time.monotonic()))
        restored = time.monotonic()
        nft(self.net.srv, "delete", "table", "inet", "fault")
        self.wait_for(lambda: gap.restored, 5, "the client reconnected")
        # The new session's decisions come a full window (tau 2 s + lateness) of samples after its Welcome.
        self.wait_for(lambda: any(d[2] > gap.restored_at for d in bad.out["decisions"]), 8,
                      "decisions again after the reconnect")
        bad.stop.set()
        self.assertTrue(fleet_alive, "the fleet must stream beside the fault")
        self.finish_fleet({"before": (0, dropped), "during": (dropped, gap.restored_at),
                           "after": (gap.restored_at, math.inf)})
        out = bad_thread.value(timeout=20)
        self.assertEqual(out["gaps"], [gap])  # yielded once, by read()
        self.assertEqual(bad.client.reconnects, 1)
        self.assertIn("timed out", gap.reason)
        self.assertGreater(gap.samples_dropped, 0)
        detection = gap.lost_at - dropped
        reconnect = gap.restored_at - restored
        self.assertGreaterEqual(detection, ack_s - 0.3)
        self.assertLessEqual(detection, ack_s + 1.5)
        self.assertLessEqual(reconnect, 2.5)  # the next attempt: a backoff of 0.5 s, a connect timeout of 1 s
        after = [d for d in out["decisions"] if d[2] > gap.restored_at]
        # The daemon side: the lost connection idled out (3 s), the new one closed when the robot stopped.
        self.wait_for(lambda: len(self.closes("dropped")) == 2, 10, "both of the robot's connections closed")
        self.wait_for(lambda: self.sessions_and_fds()[0] == 0, 5, "every session closed")
        self.figures.update({"ack_timeout_s": ack_s, "outage_s": outage_s, "detection_s": round(detection, 3),
                             "reconnect_after_link_back_s": round(reconnect, 3), "attempts": gap.attempts,
                             "samples_dropped": gap.samples_dropped, "reason": gap.reason,
                             "decisions_after_reconnect": len(after),
                             "daemon_closes": [c.split("reason=", 1)[-1][:60] for c in self.closes("dropped")]})

    def test_sed_stream_whose_daemon_packets_are_dropped_notices_and_loses_no_decision(self):
        """The C++ client (sed::Client inside sed_stream) with its default ack timeout, following files
        written at real rate: the outage is noticed, and once the link is back the replay buffer
        rebuilds the window, so the CSV holds every decision predict makes, once each."""
        ack_s, outage_s = 10.0, 15.0  # sed::kDefaultAckTimeoutMs (sed_stream has no flag for it)
        self.start_daemon("--idle-timeout-s", 3)
        interaction = self.by_length[0]

        def columns():
            c = sedmon.Client.connect(SRV_GOOD, self.port)
            c.close()
            return sedmon.schema_columns(c.welcome)
        cols = call_in(self.net.good, columns)
        folder = os.path.join(self.corpus, interaction)
        src = tempfile.mkdtemp(prefix="src_", dir=self.dir)
        for name in ("openface.csv", "opensmile.csv", "robot.csv"):
            shutil.copy(os.path.join(folder, name), src)
        dialog = [x for x in rv.interaction_samples(folder, cols) if x.stream == sed_pb2.STREAM_DIALOG]
        with open(os.path.join(src, "dialog.csv"), "w") as f:
            f.write("timestamp," + ",".join(cols[sed_pb2.STREAM_DIALOG]) + "\n")
            for _, t, values, _ in dialog:
                f.write(",".join(repr(x) for x in [t] + list(values)) + "\n")
        dst = tempfile.mkdtemp(prefix="live_", dir=self.dir)
        out, err_path = os.path.join(dst, "decisions.csv"), os.path.join(dst, "sed_stream.err")
        writer = rt.Writer(src, dst, speed=1.0)
        writer.start()
        self.addCleanup(writer.join, 60)
        self.wait_for(lambda: all(os.path.exists(os.path.join(dst, f)) for f, _, _ in rt.FILES.values()), 5,
                      "the tools' files")
        with open(err_path, "w") as err:
            bridge = subprocess.Popen(["ip", "netns", "exec", self.net.bad, rt.SED_STREAM, "--daemon",
                                       "%s:%d" % (SRV_BAD, self.port), "--csv", out, "--quiet", "--exit-at-eof",
                                       "--idle-ms", "1500",
                                       *["--%s=%s" % (n, os.path.join(dst, rt.FILES[n][0])) for n in rt.FILES]],
                                      stderr=err)
        self.addCleanup(lambda: bridge.poll() is not None or (bridge.kill(), bridge.wait()))
        self.start_fleet()

        def stderr():
            return rt.slurp(err_path)

        def rows():
            return len(rt.read_csv(out)) if os.path.exists(out) else 0
        try:
            self.wait_for(lambda: rows() >= 3, 15, "sed_stream's first decisions")
        except AssertionError as e:
            raise AssertionError("%s\nsed_stream's stderr:\n%s" % (e, stderr()))
        nft(self.net.srv, "add", "table", "inet", "fault")
        nft(self.net.srv, "add", "chain", "inet", "fault", "out",
            "{ type filter hook output priority 0; policy accept; }")
        dropped = time.monotonic()
        nft(self.net.srv, "add", "rule", "inet", "fault", "out", "ip", "daddr", BAD_ADDR, "tcp", "sport",
            str(self.port), "drop")
        fleet_alive = all(t.is_alive() for _, t in self.fleet)
        noticed = self.wait_for(lambda: "lost session" in stderr(), ack_s + 6, "sed_stream noticed")
        fleet_alive = fleet_alive and any(t.is_alive() for _, t in self.fleet)  # the longest still streams
        time.sleep(max(0.0, dropped + outage_s - time.monotonic()))
        restored = time.monotonic()
        nft(self.net.srv, "delete", "table", "inet", "fault")
        back = self.wait_for(lambda: len(re.findall(r"sed_stream: session \S+: model ", stderr())) >= 2, 10,
                             "sed_stream reconnected")
        self.finish_fleet({"before": (0, dropped), "during": (dropped, back), "after": (back, math.inf)})
        writer.finish(self)
        self.assertEqual(bridge.wait(timeout=30), 0, stderr())
        text = stderr()
        self.assertTrue(fleet_alive, "the fleet must stream beside the fault")
        lost = re.search(r"lost session \S+: (.*); reconnecting", text).group(1)
        self.assertIn("timed out", lost)
        detection, reconnect = noticed - dropped, back - restored
        self.assertGreaterEqual(detection, ack_s - 0.3)
        self.assertLessEqual(detection, ack_s + 4.0)  # the kernel's retransmission timer, then sed_stream's next send
        self.assertLessEqual(reconnect, 4.0)  # sed_stream's backoff (kReconnectMaxMs) and a 1 s connect
        self.assertRegex(text, r"no decision lost: t=[\d.]+ follows t=[\d.]+")
        got = rt.read_csv(out)
        ts = [float(r["t"]) for r in got]
        self.assertEqual(len(ts), len(set(ts)), "a decision twice:\n" + text)
        offline = self.offline[interaction]
        self.assertEqual([round(t, 6) for t in ts], [round(t, 6) for t, _ in offline], text)
        dp = max(abs(float(r["p_sed"]) - p) for r, (_, p) in zip(got, offline))
        self.assertLessEqual(dp, TOLERANCE, text)
        self.figures.update({"ack_timeout_s": ack_s, "outage_s": outage_s, "detection_s": round(detection, 3),
                             "reconnect_after_link_back_s": round(reconnect, 3), "reason": lost,
                             "decisions": len(ts), "max_abs_dp_vs_predict": float("%.3g" % dp),
                             "sed_stream_says": re.findall(r"no decision lost: [^\n]*", text)[:1]})

    def test_slow_loris_holds_at_most_its_share_and_is_closed_at_the_frame_timeout(self):
        frame_s, per_peer, conns = 3.0, 4, 6
        self.start_daemon("--idle-timeout-s", 2, "--frame-timeout-s", frame_s, "--max-sessions-per-peer", per_peer)
        fds_idle = open_fds(self.daemon.pid)
        self.start_fleet()
        time.sleep(1.5)  # the fleet's delays before
        hello = sed_pb2.ClientMessage()
        hello.hello.protocol_version = 1
        hello.hello.robot_id = "slowloris-" + "x" * 40
        frame = sedmon.encode_frame(hello)
        samples = []  # (sessions open, daemon fds) while the trickles are held

        def trickle():
            """conns connections, each sending frame a byte a second, reading what the daemon sends;
            per connection: when it was opened, its first byte, the bytes sent, when the daemon ended it
            (end of stream) and the Error it sent first."""
            cs = []
            for _ in range(conns):
                s = socket.create_connection((SRV_BAD, self.port), timeout=5)
                s.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
                s.setblocking(False)
                cs.append({"sock": s, "opened": time.monotonic(), "sent": 0, "first": None, "ended": None,
                           "error": None, "buf": bytearray()})
            next_byte = time.monotonic() + 0.3  # the daemon has accepted or refused them all by then
            deadline = next_byte + frame_s + 6
            while time.monotonic() < deadline and any(c["ended"] is None for c in cs):
                ready, _, _ = select.select([c["sock"] for c in cs if c["ended"] is None], [], [], 0.05)
                for c in cs:
                    if c["sock"] not in ready:
                        continue
                    try:
                        chunk = c["sock"].recv(4096)
                    except OSError:
                        chunk = b""
                    c["buf"].extend(chunk)
                    status, payload, used = sedmon.decode_frame(c["buf"])
                    while status == sedmon.GOOD:
                        m = sed_pb2.ServerMessage()
                        m.ParseFromString(payload)
                        if m.HasField("error") and c["error"] is None:
                            c["error"] = (sed_pb2.Error.Code.Name(m.error.code), m.error.message)
                        del c["buf"][:used]
                        status, payload, used = sedmon.decode_frame(c["buf"])
                    if not chunk:
                        c["ended"] = time.monotonic()
                if time.monotonic() < next_byte:
                    continue
                next_byte += 1.0
                for c in cs:
                    if c["ended"] is None and c["error"] is None and c["sent"] < len(frame):
                        c["sock"].send(frame[c["sent"]:c["sent"] + 1])
                        c["first"] = c["first"] or time.monotonic()
                        c["sent"] += 1
                if 1 <= max(c["sent"] for c in cs) <= frame_s - 0.5:  # after the first byte, before the timeout
                    samples.append(self.sessions_and_fds())
            for c in cs:
                c["sock"].close()
                del c["sock"], c["buf"]
            return cs

        begun = time.monotonic()
        cs = call_in(self.net.bad, trickle, timeout=frame_s + 15)
        ended = time.monotonic()
        fleet_alive = all(t.is_alive() for _, t in self.fleet)
        time.sleep(1.5)  # the fleet's delays after
        delays = self.finish_fleet({"before": (0, begun), "during": (begun, ended), "after": (ended, math.inf)})
        self.assertTrue(fleet_alive, "the fleet must stream beside the fault")
        refused = [c for c in cs if c["first"] is None]
        held = [c for c in cs if c["first"] is not None]
        self.assertEqual(len(refused), conns - per_peer, cs)
        for c in refused:
            self.assertEqual(c["error"][0], "RESOURCE_EXHAUSTED", c)
            self.assertIn("at most %d" % per_peer, c["error"][1])
            self.assertLess(c["ended"] - c["opened"], 1.0, c)
        self.assertEqual(len(held), per_peer, cs)
        lives = []
        for c in held:
            self.assertEqual(c["error"][0], "RESOURCE_EXHAUSTED", c)
            self.assertIn("frame timeout", c["error"][1])
            self.assertLess(c["sent"], len(frame))  # bytes kept coming: the 2 s idle timeout never fired
            lives.append(c["ended"] - c["first"])
            self.assertGreaterEqual(lives[-1], frame_s - 0.2, c)
            self.assertLessEqual(lives[-1], frame_s + 1.2, c)
        # Held: one session and one descriptor each, no more.
        self.assertIn((FLEET + per_peer, fds_idle + FLEET + per_peer), samples)
        final = metrics(self.net.srv, self.daemon.http_port)
        self.assertEqual(final["sedmon_frame_timeouts_total"], per_peer)
        self.assertEqual(final["sedmon_idle_timeouts_total"], 0)
        self.wait_for(lambda: self.sessions_and_fds() == (0, fds_idle), 5, "every session closed, fds back")
        # A trickle costs the daemon next to nothing: the fleet's delays while it runs stay near those
        # of before (a generous bound, on a machine shared with builds).
        during, before = delays["during"], delays["before"]
        self.assertGreater(len(during), 10)
        self.assertLess(percentile(during, 0.99), max(2 * percentile(before, 0.99), percentile(before, 0.99) + 0.25))
        self.figures.update({"frame_timeout_s": frame_s, "max_sessions_per_peer": per_peer, "connections": conns,
                             "refused_within_s": round(max(c["ended"] - c["opened"] for c in refused), 3),
                             "held_s": [round(x, 3) for x in sorted(lives)],
                             "bytes_sent_each": sorted(c["sent"] for c in held), "frame_bytes": len(frame),
                             "sessions_fds_while_held": sorted(set(samples)), "daemon_fds_idle": fds_idle})


if __name__ == "__main__":
    unittest.main()
