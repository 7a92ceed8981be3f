"""The README's client examples run as written: the fenced blocks after each
`<!-- tested by tests/python/readme_examples_test.py: NAME -->` marker are written out unchanged as NAME,
robot.py runs with the sedmon package installed into a temporary prefix (`cmake --install --component
python`) on its path, and robot.cc is built against the client installed
into a temporary prefix (`cmake --install --component client`) with the README's CMakeLists.txt. Both
stream the same robot.csv to a real daemon; each must print decisions, and the same ones."""

import os
import re
import subprocess
import sys
import tempfile
import unittest

BIN = os.environ.get("SED_BINARY_DIR", "build")
SOURCE = os.environ.get("SED_SOURCE_DIR", ".")
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import sedtest  # noqa: E402  (test plumbing: paths, starting the daemon)

MARKER = re.compile(r"<!-- tested by tests/python/readme_examples_test.py: (\S+) -->\n```\w*\n(.*?)\n```", re.S)
DECISION = re.compile(r"^t=(\S+) p_sed=(\S+) label=(\d)$")


def readme_blocks():
    with open(os.path.join(SOURCE, "README.md")) as f:
        return {name: code + "\n" for name, code in MARKER.findall(f.read())}


def decisions(stdout):
    """[(t, p_sed, label)] of the lines the examples print; any other line is a failure."""
    out = []
    for line in stdout.splitlines():
        m = DECISION.match(line)
        assert m, "unexpected output line %r" % line
        out.append((float(m.group(1)), float(m.group(2)), int(m.group(3))))
    return out


def run(argv, **kw):
    p = subprocess.run(argv, capture_output=True, text=True, **kw)
    if p.returncode != 0:
        raise AssertionError("%s failed (%d):\n%s\n%s" % (" ".join(argv), p.returncode, p.stdout, p.stderr))
    return p.stdout


class ReadmeExamplesTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.dir = tempfile.mkdtemp(prefix="sedmon_readme_")
        cls.blocks = readme_blocks()
        corpus, cls.model = sedtest.tiny_dnn(cls.dir)
        cls.robot_csv = os.path.join(corpus, sorted(os.listdir(corpus))[0], "robot.csv")
        cls.daemon, cls.port, cls.log = sedtest.start_daemon(cls.model, os.path.join(cls.dir, "daemon.log"))

    @classmethod
    def tearDownClass(cls):
        sedtest.stop_daemon_and_clean(cls)

    def test_the_readme_has_the_three_blocks(self):
        self.assertEqual(sorted(self.blocks), ["CMakeLists.txt", "robot.cc", "robot.py"])
        self.assertIn("find_package(sedmon", self.blocks["CMakeLists.txt"])
        self.assertIn("sedmon::client", self.blocks["CMakeLists.txt"])

    def python_example(self):
        """robot.py with the package as `cmake --install --component python` puts it (the .deb's too)."""
        prefix = os.path.join(self.dir, "python_prefix")
        run(["cmake", "--install", BIN, "--prefix", prefix, "--component", "python"])
        site = os.path.join(prefix, "lib", "python3", "dist-packages")
        installed = sorted(os.listdir(os.path.join(site, "sedmon")))
        for name in ("__init__.py", "client.py", "py.typed", "sed_pb2.py"):
            self.assertIn(name, installed)
        self.assertNotIn("__pycache__", installed)
        self.assertEqual(os.listdir(site), ["sedmon"])  # no top-level sed_pb2
        path = os.path.join(self.dir, "robot.py")
        with open(path, "w") as f:
            f.write(self.blocks["robot.py"])
        env = dict(os.environ, PYTHONPATH=site)
        return decisions(run([sys.executable, path, "127.0.0.1", str(self.port), self.robot_csv], env=env))

    def cpp_example(self):
        prefix = os.path.join(self.dir, "prefix")
        run(["cmake", "--install", BIN, "--prefix", prefix, "--component", "client"])
        project = os.path.join(self.dir, "project")
        os.makedirs(project)
        for name in ("CMakeLists.txt", "robot.cc"):
            with open(os.path.join(project, name), "w") as f:
                f.write(self.blocks[name])
        build = os.path.join(project, "build")
        run(["cmake", "-S", project, "-B", build, "-G", "Ninja", "-DCMAKE_BUILD_TYPE=Release",
             "-DCMAKE_PREFIX_PATH=" + prefix])
        run(["cmake", "--build", build, "-j1"])
        return decisions(run([os.path.join(build, "robot"), "127.0.0.1", str(self.port), self.robot_csv]))

    def test_both_examples_run_as_written_and_print_the_same_decisions(self):
        py = self.python_example()
        self.assertGreater(len(py), 5)
        cc = self.cpp_example()
        self.assertEqual([(t, label) for t, _, label in cc], [(t, label) for t, _, label in py])
        for (t, p_cc, _), (_, p_py, _) in zip(cc, py):
            self.assertAlmostEqual(p_cc, p_py, delta=2e-6, msg="t=%g" % t)
        # Two sessions ended by EndSession, each printing every decision the daemon sent it.
        with open(os.path.join(self.dir, "daemon.log")) as f:
            log = f.read()
        sent = [int(n) for n in re.findall(r'reason="end of session" role=robot robot=pepper-3 .* decisions=(\d+)', log)]
        self.assertEqual(sent, [len(py), len(cc)], log)


if __name__ == "__main__":
    unittest.main()
