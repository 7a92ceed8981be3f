"""The live page (GET / of sed_daemon --http, infer/server/live_page.h) in a real headless browser: Debian's
chromium driven by chromedriver through Debian's python3-selenium. With two sessions replayed at 8x
real time, the page shows two rows whose timelines are drawn (pixels of the p(SED) line on each
canvas), a screenshot is taken while both stream, and once both sessions end each row is greyed
out ("ended") and its last decision, read through the DOM, equals the last decision the replaying
client received; so does its count of decisions.

SED_SCREENSHOT_OUT=path also writes the screenshot there (docs/img/live_page.png is this test's)."""
import csv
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
                     "--disable-dev-shm-usage", "--window-size=1100,560",
                     "--user-data-dir=" + os.path.join(cls.dir, "profile")):
            options.add_argument(flag)
        cls.browser = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)

    @classmethod
    def tearDownClass(cls):
        cls.browser.quit()
        cls.daemon.terminate()
        cls.daemon.wait(timeout=10)
        cls.log.close()
        shutil.rmtree(cls.dir, True)

    def wait_for(self, script, what, timeout=60):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            value = self.browser.execute_script(script)
            if value:
                return value
            time.sleep(0.2)
        self.fail("the page never showed " + what + "; it shows: " +
                  self.browser.find_element("tag name", "body").text)

    def test_two_sessions_live_then_ended(self):
        self.browser.get("http://127.0.0.1:%d/#token=%s" % (self.http_port, TOKEN))
        self.wait_for("return document.getElementById('status').textContent === 'live'", "its stream open")
        # The two longest interactions, so that both stream long enough to fill a timeline.
        def length(iid):
            with open(os.path.join(self.corpus, iid, "robot.csv")) as f:
                return sum(1 for _ in f)
        interactions = sorted(sorted(os.listdir(self.corpus)), key=length)[-2:]
        replays = []
        for robot, iid in zip(("pepper-lobby", "pepper-desk"), interactions):
            out = os.path.join(self.dir, robot + ".csv")
            p = subprocess.Popen([os.path.join(BIN, "bin", "sed_replay"), "--corpus", self.corpus, "--interaction",
                                  iid, "--speed", "8", "--connect", "127.0.0.1:%d" % self.port, "--robot-id", robot,
                                  "--auth-token-file", self.token_file, "--quiet", "--out", out],
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            replays.append((robot, p, out))
        # While both stream: two rows, each timeline drawn with a few tens of decisions.
        self.wait_for("const r = document.querySelectorAll('tr.session');"
                      "return r.length === 2 && [...r].every(x => x.dataset.state === 'open' && +x.dataset.drawn >= 80)",
                      "two open sessions with drawn timelines")
        rows = self.browser.execute_script(
            "return [...document.querySelectorAll('tr.session')].map(r => r.dataset.robot)")
        self.assertEqual(sorted(rows), ["pepper-desk", "pepper-lobby"])
        for robot, _, _ in replays:
            selector = "tr.session[data-robot='%s']" % robot
            self.assertGreater(self.browser.execute_script(COUNT_LINE_PIXELS, selector), 100, robot)
        screenshot = os.path.join(BIN, "live_page.png")
        self.assertTrue(self.browser.save_screenshot(screenshot))
        if os.environ.get("SED_SCREENSHOT_OUT"):
            shutil.copyfile(screenshot, os.environ["SED_SCREENSHOT_OUT"])
        for robot, p, out in replays:
            stderr = p.communicate(timeout=120)[1]
            self.assertEqual(p.returncode, 0, stderr)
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


if __name__ == "__main__":
    unittest.main()
