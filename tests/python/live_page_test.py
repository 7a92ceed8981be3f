"""The live page (GET / of sed_daemon --http, infer/server/live_page.h) in a real headless browser: Debian's
chromium driven by chromedriver through Debian's python3-selenium, in order (the tests share one daemon):

1. A fresh daemon's page says "no sessions yet", and not "live".
2. With two sessions replayed at 8x real time, the page shows two rows whose timelines are drawn
   (pixels of the p(SED) line on each canvas), a screenshot is taken while both stream, and once both
   sessions end each row is greyed out ("ended") and its last decision, read through the DOM, equals the
   last decision the replaying client received; so does its count of decisions.
3. A page opened late in a session (more decisions made than a catch-up replays) counts the session's
   every decision, not the catch-up's.
4. A page opened after every session ended shows each of them (the daemon keeps the last
   --keep-ended-sessions) greyed, with how it ended, its true decision and SED counts and its last
   decision; its status says no session is open, not "live". A screenshot is taken.
5. A robot that sends only its own topics (no camera, microphone or dialog) from mid-block: its row
   names the three streams absent (struck through), its timeline is hatched where they were, and the
   first decisions, whose window holds the block the session began inside, are drawn as partial.

SED_SCREENSHOT_OUT=path also writes test 2's screenshot there (docs/img/live_page.png),
SED_SCREENSHOT_ENDED_OUT=path test 4's (docs/img/live_page_ended.png)."""
import csv
import http.client
import os
import shutil
import subprocess
import sys
import time
import unittest

from selenium import webdriver
from selenium.webdriver.chrome.service import Service

BIN = os.environ.get("SED_BINARY_DIR", "build")
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import sedtest  # noqa: E402
sys.path.insert(0, os.environ.get("SED_PYTHON_DIR", os.path.join(BIN, "python")))  # the sedmon package
import sedmon  # noqa: E402
from sedmon import sed_pb2  # noqa: E402

TOKEN = "live-page-test-token"
CHROMIUM, CHROMEDRIVER = "/usr/bin/chromium", "/usr/bin/chromedriver"

# The pixels of the page's p(SED) line (#2c6fbb) on one row's canvas.
COUNT_LINE_PIXELS = """
const c = document.querySelector(arguments[0] + " canvas"), g = c.getContext("2d");
const d = g.getImageData(0, 0, c.width, c.height).data;
let n = 0;
for (let i = 0; i < d.length; i += 4)
  if (Math.abs(d[i] - 0x2c) < 40 && Math.abs(d[i + 1] - 0x6f) < 40 && Math.abs(d[i + 2] - 0xbb) < 40 && d[i + 3] > 128) n++;
return n;"""


def label_of(row):
    """A decision's label in sed_replay's --out CSV: the `decision` column (`label` before it was renamed)."""
    return int(row["decision"] if "decision" in row else row["label"])


def last_decision(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return rows, (float(rows[-1]["t"]), float(rows[-1]["p_sed"]), int(rows[-1]["decision"]))


class LivePageTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        for path in (CHROMIUM, CHROMEDRIVER):
            if not os.path.exists(path):
                raise RuntimeError(path + " is missing: tools/setup.sh installs chromium and chromium-driver")
        sedtest.lr_daemon_with_http(cls, "sedmon_live_", TOKEN)
        options = webdriver.ChromeOptions()
        options.binary_location = CHROMIUM
        # As the machine notes advise for a closed network: no background connections, no sandbox
        # as root, a fresh profile.
        for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                     "--disable-background-networking", "--disable-component-update", "--disable-sync",
                     "--disable-dev-shm-usage", "--window-size=1366,640",
                     "--user-data-dir=" + os.path.join(cls.dir, "profile")):
            options.add_argument(flag)
        cls.browser = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
        cls.sent = {}  # robot id -> the decisions its replay received, of every test so far

    @classmethod
    def tearDownClass(cls):
        cls.browser.quit()
        sedtest.stop_daemon_and_clean(cls)

    def wait_for(self, script, what, timeout=60):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            value = self.browser.execute_script(script)
            if value:
                return value
            time.sleep(0.2)
        self.fail("the page never showed " + what + "; it shows: " +
                  self.browser.find_element("tag name", "body").text)

    def open_page(self):
        """Opens the page anew: the same URL again would only be a move to its #fragment, no reload."""
        self.browser.get("about:blank")
        self.browser.get("http://127.0.0.1:%d/#token=%s" % (self.http_port, TOKEN))
        self.wait_for("const s = document.getElementById('status').dataset.state;"
                      "return s !== 'connecting' && s !== 'down'", "its stream open")

    def longest_interactions(self, n):
        def length(iid):
            with open(os.path.join(self.corpus, iid, "robot.csv")) as f:
                return sum(1 for _ in f)
        return sorted(sedtest.interactions(self.corpus), key=length)[-n:]

    def replay(self, robot, iid, speed):
        out = os.path.join(self.dir, robot + ".csv")
        p = subprocess.Popen([os.path.join(BIN, "bin", "sed_replay"), "--corpus", self.corpus, "--interaction",
                              iid, "--speed", speed, "--connect", "127.0.0.1:%d" % self.port, "--robot-id", robot,
                              "--auth-token-file", self.token_file, "--quiet", "--out", out],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        return robot, p, out

    def finish(self, replays):
        for robot, p, out in replays:
            stderr = p.communicate(timeout=180)[1]
            self.assertEqual(p.returncode, 0, stderr)
            self.sent[robot] = last_decision(out)[0]

    def row(self, robot):
        return self.browser.execute_script(
            "const r = document.querySelector(\"tr.session[data-robot='\" + arguments[0] + \"']\");"
            "return r && {state: r.dataset.state, decisions: +r.dataset.decisions, sed: +r.dataset.sed,"
            " lastT: r.dataset.lastT, lastP: r.dataset.lastP, lastLabel: r.dataset.lastLabel,"
            " reason: r.dataset.reason, opacity: getComputedStyle(r).opacity,"
            " text: r.querySelector('.state').textContent};", robot)

    def decisions_made(self):
        c = http.client.HTTPConnection("127.0.0.1", self.http_port, timeout=10)
        c.request("GET", "/metrics", headers={"Authorization": "Bearer " + TOKEN})
        body = c.getresponse().read().decode()
        c.close()
        return int(next(l.split()[1] for l in body.splitlines() if l.startswith("sedmon_decisions_total ")))

    def test_1_a_fresh_daemon_says_no_sessions_yet(self):
        self.open_page()
        self.wait_for("return document.getElementById('status').dataset.state === 'empty'", "no sessions")
        status = self.browser.execute_script("return document.getElementById('status').textContent")
        self.assertIn("no sessions yet", status)
        self.assertNotIn("live", status)
        self.assertTrue(self.browser.find_element("id", "empty").is_displayed())
        self.assertEqual(self.browser.execute_script("return document.querySelectorAll('tr.session').length"), 0)

    def test_2_two_sessions_live_then_ended(self):
        self.open_page()
        # The two longest interactions, so that both stream long enough to fill a timeline.
        replays = [self.replay(robot, iid, "8")
                   for robot, iid in zip(("pepper-lobby", "pepper-desk"), self.longest_interactions(2))]
        # While both stream: two rows, each timeline drawn with a few tens of decisions.
        self.wait_for("const r = document.querySelectorAll('tr.session[data-state=open]');"
                      "return r.length === 2 && [...r].every(x => +x.dataset.drawn >= 80) &&"
                      " document.getElementById('status').dataset.state === 'live'",
                      "two open sessions with drawn timelines")
        rows = self.browser.execute_script(
            "return [...document.querySelectorAll('tr.session[data-state=open]')].map(r => r.dataset.robot)")
        self.assertEqual(sorted(rows), ["pepper-desk", "pepper-lobby"])
        for robot, _, _ in replays:
            selector = "tr.session[data-robot='%s']" % robot
            self.assertGreater(self.browser.execute_script(COUNT_LINE_PIXELS, selector), 100, robot)
        screenshot = os.path.join(BIN, "live_page.png")
        self.assertTrue(self.browser.save_screenshot(screenshot))
        if os.environ.get("SED_SCREENSHOT_OUT"):
            shutil.copyfile(screenshot, os.environ["SED_SCREENSHOT_OUT"])
        self.finish(replays)
        self.wait_for("return [...document.querySelectorAll('tr.session')].every(r => r.dataset.state === 'ended')",
                      "both sessions ended")
        for robot, _, out in replays:
            sent, (t, p, label) = last_decision(out)
            row = self.browser.execute_script(
                "const r = document.querySelector(\"tr.session[data-robot='\" + arguments[0] + \"']\");"
                "return [r.dataset.lastT, r.dataset.lastP, r.dataset.lastLabel, r.dataset.decisions,"
                " getComputedStyle(r).opacity];", robot)
            self.assertAlmostEqual(float(row[0]), t, places=4)
            self.assertAlmostEqual(float(row[1]), p, delta=1e-6)
            self.assertEqual(int(row[2]), label)
            self.assertEqual(int(row[3]), len(sent))
            self.assertLess(float(row[4]), 1.0)  # greyed out

    def test_3_a_page_opened_late_counts_every_decision(self):
        robot, iid = "pepper-late", self.longest_interactions(1)[0]
        before = self.decisions_made()
        replay = self.replay(robot, iid, "4")
        # More decisions made than a catch-up replays (120, the last minute), then the page opens.
        deadline = time.monotonic() + 120
        while self.decisions_made() - before < 150 and time.monotonic() < deadline:
            time.sleep(0.2)
        made = self.decisions_made() - before
        self.assertGreaterEqual(made, 150)
        self.open_page()
        self.wait_for("const r = document.querySelector(\"tr.session[data-robot='pepper-late']\");"
                      "return r && r.dataset.state === 'open' && +r.dataset.decisions >= %d" % made,
                      "the running session with its true count")
        self.finish([replay])
        self.wait_for("const r = document.querySelector(\"tr.session[data-robot='pepper-late']\");"
                      "return r && r.dataset.state === 'ended'", "the session ended")
        self.assertEqual(self.row(robot)["decisions"], len(self.sent[robot]))

    def test_4_a_page_opened_after_the_sessions_ended_shows_them(self):
        replays = [self.replay(robot, iid, "max")
                   for robot, iid in zip(("pepper-hall", "pepper-door"), sedtest.interactions(self.corpus)[:2])]
        self.finish(replays)
        self.open_page()  # a new page: everything it knows comes from the catch-up
        robots = sorted(self.sent)
        self.wait_for("return document.querySelectorAll('tr.session[data-state=ended]').length === %d" % len(robots),
                      "the %d ended sessions" % len(robots))
        self.wait_for("return document.getElementById('status').dataset.state === 'idle'", "no session open")
        status = self.browser.execute_script("return document.getElementById('status').textContent")
        self.assertNotIn("live", status)
        self.assertIn("%d ended" % len(robots), status)
        self.assertFalse(self.browser.find_element("id", "empty").is_displayed())
        for robot in robots:
            sent, row = self.sent[robot], self.row(robot)
            self.assertEqual(row["state"], "ended", robot)
            self.assertEqual(row["decisions"], len(sent), robot)  # the true count, not a replay's
            self.assertEqual(row["sed"], sum(label_of(r) for r in sent), robot)
            self.assertAlmostEqual(float(row["lastT"]), float(sent[-1]["t"]), places=4)
            self.assertAlmostEqual(float(row["lastP"]), float(sent[-1]["p_sed"]), delta=1e-6)
            self.assertEqual(int(row["lastLabel"]), label_of(sent[-1]))
            self.assertEqual(row["reason"], "end of session")
            self.assertEqual(row["text"], "ended (end of session)")
            self.assertLess(float(row["opacity"]), 1.0)  # greyed out
        self.browser.set_window_size(1366, 720)  # room for the five rows
        screenshot = os.path.join(BIN, "live_page_ended.png")
        self.assertTrue(self.browser.save_screenshot(screenshot))
        if os.environ.get("SED_SCREENSHOT_ENDED_OUT"):
            shutil.copyfile(screenshot, os.environ["SED_SCREENSHOT_ENDED_OUT"])


    def test_5_absent_streams_and_partial_windows_are_shown(self):
        self.open_page()
        c = sedmon.Client.connect("127.0.0.1", self.port, robot_id="pepper-blind", session_id="no-camera",
                                  auth_token=TOKEN)
        # 10 s of the robot's topics only, from t = 0.2 (inside block 0), at 10 Hz.
        c.send_samples([(sed_pb2.STREAM_ROBOT, 0.2 + 0.1 * k, [1.0, 1.2, 0.0, 0.0, 1.1, 1.0, 1.0], 0)
                        for k in range(100)])
        decisions, errors, goodbye = c.end()
        c.close()
        self.assertEqual([e.message for e in errors], [])
        self.assertGreater(len(decisions), 5)
        self.assertEqual(list(decisions[0].coverage), [1.0, 0.0, 0.0, 0.0])
        self.assertTrue(decisions[0].partial)
        self.assertFalse(decisions[-1].partial)
        self.wait_for("const r = document.querySelector(\"tr.session[data-robot='pepper-blind']\");"
                      "return r && +r.dataset.decisions === %d" % len(decisions), "the robot's decisions")
        row = self.browser.execute_script(
            "const r = document.querySelector(\"tr.session[data-robot='pepper-blind']\");"
            "return {absent: r.dataset.absent, hatched: +r.dataset.hatched,"
            " struck: [...r.querySelectorAll('td.streams span.absent')].map(x => x.textContent),"
            " partial: window.sedLive.sessions.get(+r.dataset.conn).points.filter(d => d.partial).length};")
        self.assertEqual(row["absent"], "face,voice,dialog")
        self.assertEqual(row["struck"], ["face 0%", "voice 0%", "dialog 0%"])
        self.assertEqual(row["hatched"], len(decisions))  # every window had none of them
        self.assertEqual(row["partial"], sum(1 for d in decisions if d.partial))
        self.assertGreater(row["partial"], 0)


    def test_6_a_robots_sessions_are_rows_together(self):
        """sed_stream --per-face: one robot, a session per person; the page keeps that robot's open
        rows together, in the order they began, whichever other robot began in between."""
        self.open_page()
        clients = [sedmon.Client.connect("127.0.0.1", self.port, robot_id=robot, session_id=session,
                                         auth_token=TOKEN)
                   for robot, session in (("pepper-pair", "lab-face0"), ("pepper-solo", "solo"),
                                          ("pepper-pair", "lab-face1"))]
        try:
            rows = ("[...document.querySelectorAll('#rows tr.session')]"
                    ".filter(r => ['pepper-pair', 'pepper-solo'].includes(r.dataset.robot))"
                    ".map(r => r.dataset.robot + '/' + r.querySelector('.sid').textContent)")
            self.wait_for("return %s.length === 3" % rows, "the three open sessions")
            self.assertEqual(self.browser.execute_script("return " + rows),
                             ["pepper-pair/lab-face0", "pepper-pair/lab-face1", "pepper-solo/solo"])
        finally:
            for c in clients:
                c.end()
                c.close()


if __name__ == "__main__":
    unittest.main()
