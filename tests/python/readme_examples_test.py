"""The docs' examples run as written.

Clients: the fenced blocks after each `<!-- tested by tests/python/readme_examples_test.py: NAME -->`
marker in README.md are written out unchanged as NAME, robot.py runs with the sedmon package installed
into a temporary prefix (`cmake --install --component python`) on its path, and robot.cc is built
against the client installed into a temporary prefix (`cmake --install --component client`) with the
README's CMakeLists.txt. Both stream the same robot.csv to a real daemon; each must print decisions,
and the same ones.

Shell blocks (DocShellBlocksTest): every fenced or indented block of README.md and docs/*.md with a
line that runs a project command (train_sed, sed_daemon, sed_stream, sed_replay, sed_bench,
bench_train, bench_ingest, tools/ or tests/ scripts, cmake, cpack, sbatch) carries, on the line before
it, either `<!-- run by tests/python/readme_examples_test.py: NAME -->` (RUNNERS below runs it with
bash) or `<!-- not run: REASON -->`; a block with neither fails the test, and so does a runner whose
block is gone. The flags of every train_sed/sed_* line of a block not run must appear in that
binary's (subcommand's) --help. Each runner runs its block in a fresh folder whose `corpus` is a tiny
synthetic corpus (4 interactions at a tenth of their length), build/bin first on PATH, after these
text substitutions, each of which must match (so that a changed block fails rather than runs
something else):
  - the grid `--tau 0-6 --eta 0-5` -> `--tau 1 --eta 0,1` (2 cells instead of 27);
  - `--protocol paper` -> the same plus `--folds 2 --draws 1 --max-epochs 1 --hidden1 4 --hidden2 2`
    (SMALL_TRAINING: one epoch of a tiny LSTM);
  - corpus.md's check: `--interactions 278` -> `--interactions 3 --duration-scale 0.1 --threads 1`,
    `/tmp/synth_full` -> a folder of the test; results.md's four models: 6 such interactions (3 folds
    need more than 3) and the model placeholder `M` -> `lr`;
  - the Slurm script runs as `bash sweep_cells.sbatch` once per task id of the substituted grid with
    SLURM_ARRAY_TASK_ID and SLURM_CPUS_PER_TASK=1 set (its #SBATCH lines are comments to bash; its
    `--array` range is checked against the doc's own grid's --list-cells), then the `--wrap` command
    of the submit block, the merge.
"""

import functools
import glob
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import unittest

BIN = os.environ.get("SED_BINARY_DIR", "build")
SOURCE = os.environ.get("SED_SOURCE_DIR", ".")
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import sedtest  # noqa: E402  (test plumbing: paths, starting the daemon)

MARKER = re.compile(r"<!-- tested by tests/python/readme_examples_test.py: (\S+) -->\n```\w*\n(.*?)\n```", re.S)
DECISION = re.compile(r"^t=(\S+) p_sed=(\S+) label=(\d)$")


SHELL_LANGS = {"", "bash", "sh", "shell", "console"}
MARK_RE = re.compile(r"<!--\s*(not run|run by tests/python/readme_examples_test\.py|tested by "
                     r"tests/python/readme_examples_test\.py):\s*(.*?)\s*-->\s*$")
PROGRAMS = ("train_sed", "sed_daemon", "sed_stream", "sed_replay", "sed_bench", "bench_train", "bench_ingest")
# Before a command's first word: sudo, nice -n N, /usr/bin/time -v, VAR=value (value quoted, or $( ).
PREFIX = re.compile(r"""^\s*(?:sudo\s+|nice\s+-n\s+-?\d+\s+|/usr/bin/time\s+-v\s+|\w+=(?:"[^"]*"|'[^']*'|\$\(|\S*)\s*)""")
FIRST = re.compile(r"^(?:(?:\./)?build/bin/)?(%s)(?=\s|$)"
                   r"|^(?:bash\s+|sh\s+|python3\s+)?\.?/?(?:tools|tests)/[\w./-]+\.(?:sh|py)(?=\s|$)"
                   r"|^(?:cmake|cpack|sbatch)(?=\s|$)" % "|".join(PROGRAMS))


def doc_files():
    return ["README.md"] + sorted(os.path.relpath(p, SOURCE) for p in glob.glob(os.path.join(SOURCE, "docs", "*.md")))


def doc_blocks(path):
    """[(line, lang, text, marker)] of the fenced and indented code blocks of a Markdown file; marker is
    (kind, value) of the marker comment on the line before the block (blank lines between allowed), or None."""
    with open(path) as f:
        lines = f.read().split("\n")

    def marker(k):
        k -= 1
        while k >= 0 and not lines[k].strip():
            k -= 1
        m = MARK_RE.match(lines[k].strip()) if k >= 0 else None
        return (m.group(1), m.group(2)) if m else None

    out, i = [], 0
    while i < len(lines):
        fence = re.match(r"^(```+)(\w*)\s*$", lines[i])
        if fence:
            j = i + 1
            while j < len(lines) and not lines[j].startswith(fence.group(1)):
                j += 1
            out.append((i + 1, fence.group(2), "\n".join(lines[i + 1:j]) + "\n", marker(i)))
            i = j + 1
            continue
        if lines[i].startswith("    ") and lines[i].strip() and (i == 0 or not lines[i - 1].strip()):
            k = i - 1
            while k >= 0 and not lines[k].strip():
                k -= 1
            if k >= 0 and re.match(r"^\s*([-*+]|\d+\.)\s", lines[k]):  # a list item's continuation
                i += 1
                continue
            j = i
            while j < len(lines) and (lines[j].startswith("    ") or not lines[j].strip()):
                j += 1
            while not lines[j - 1].strip():
                j -= 1
            out.append((i + 1, "", "\n".join(x[4:] for x in lines[i:j]) + "\n", marker(i)))
            i = j
            continue
        i += 1
    return out


def command_words(line):
    """The words of a logical line from its command on (after sudo, nice, time and assignments; the value
    of a quoted assignment that is itself a command), or None when it runs no project command."""
    line = line.strip()
    while True:
        m = PREFIX.match(line)
        if not m or not m.group(0):
            break
        value = re.match(r"\s*\w+=[\"'](.*?)[\"']?\s*$", m.group(0))
        if value and FIRST.match(value.group(1)):
            return value.group(1).split()
        line = line[m.end():]
    return line.split() if FIRST.match(line) else None


def commands(text):
    """[words] of each logical line (backslash continuations joined) that runs a project command."""
    out = []
    for line in re.sub(r"\\\n", " ", text).split("\n"):
        words = command_words(line.split(" # ")[0] if not line.lstrip().startswith("#") else "")
        if words:
            out.append(words)
    return out


_HELP = {}


def help_text(words):
    """`PROGRAM [SUBCOMMAND...] --help` of a command line's words (train_sed's subcommands: the lower-case
    words after it), and the subcommand path."""
    program = os.path.basename(words[0])
    path = [program]
    if program == "train_sed":
        for w in words[1:3]:
            if not re.fullmatch(r"[a-z][a-z-]*", w):
                break
            path.append(w)
    key = tuple(path)
    while key not in _HELP:
        p = subprocess.run([os.path.join(BIN, "bin", program), *path[1:], "--help"], capture_output=True, text=True)
        if p.returncode == 0 or len(path) == 1:
            _HELP[key] = p.stdout
            break
        path.pop()  # `corpus synth` is a subcommand of a subcommand; `eaf-dump FILE` is not
    return _HELP.get(key, _HELP.get(tuple(path))), " ".join(key)


def unknown_flags(words):
    """The --flags of a command line that its binary's --help does not list."""
    text, _ = help_text(words)
    return [f for f in re.findall(r"(?<![\w-])--[a-z][\w-]*", " ".join(words))
            if not re.search(r"(?<![\w-])%s(?![\w-])" % re.escape(f), text)]


GRID = ("--tau 0-6 --eta 0-5", "--tau 1 --eta 0,1")
SMALL_TRAINING = "--folds 2 --draws 1 --max-epochs 1 --hidden1 4 --hidden2 2"
PAPER = ("--protocol paper", "--protocol paper " + SMALL_TRAINING)
SMALL_CORPUS = ("--interactions 278", "--interactions 3 --duration-scale 0.1 --threads 1")
RUN_BY = "run by tests/python/readme_examples_test.py"
# The blocks DocShellBlocksTest runs, by the name of their marker (one test method each).
RUNNERS = ("corpus-synth-check", "four-models", "gnu-parallel-sweep", "slurm-sbatch", "slurm-submit")


def substitute(text, substitutions, where):
    """text with each (old, new) replaced; each old must occur, else the doc changed under the test."""
    for old, new in substitutions:
        assert old in text, "%s: the test substitutes %r, which the block no longer has:\n%s" % (where, old, text)
        text = text.replace(old, new)
    return text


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
        cls.robot_csv = os.path.join(corpus, sedtest.interactions(corpus)[0], "robot.csv")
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
        # Two sessions ended by EndSession, each printing every decision the daemon sent it. The daemon
        # logs a close after the client has its last decision, and the client may exit first: wait for it.
        deadline = time.monotonic() + 10
        while True:
            with open(os.path.join(self.dir, "daemon.log")) as f:
                log = f.read()
            sent = [int(n) for n in re.findall(r'reason="end of session" role=robot robot=pepper-3 .* decisions=(\d+)',
                                               log)]
            if len(sent) >= 2 or time.monotonic() > deadline:
                break
            time.sleep(0.05)
        self.assertEqual(sent, [len(py), len(cc)], log)


class DocShellBlocksTest(unittest.TestCase):
    """Every shell block of the docs that runs a project command is run here or says why not."""

    @classmethod
    def setUpClass(cls):
        cls.dir = tempfile.mkdtemp(prefix="sedmon_doc_blocks_")
        cls.corpus = os.path.join(cls.dir, "corpus")
        sedtest.run("corpus", "synth", "--out", cls.corpus, "--interactions", 4, "--duration-scale", 0.1,
                    "--threads", 1, "--seed", 3)
        cls.blocks = {}  # (file, line) -> (text, marker)
        for doc in doc_files():
            for line, lang, text, mark in doc_blocks(os.path.join(SOURCE, doc)):
                if lang in SHELL_LANGS and commands(text):
                    if mark and mark[0] == RUN_BY:  # the runner's name, then any remark
                        mark = (RUN_BY, mark[1].split()[0] if mark[1] else "")
                    cls.blocks[(doc, line)] = (text, mark)

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.dir, True)

    def block(self, name):
        """(file:line, text) of the block marked `run by ...: name` (exactly one)."""
        found = [(k, text) for k, (text, mark) in self.blocks.items() if mark == (RUN_BY, name)]
        self.assertEqual(len(found), 1, "blocks marked %r: %s" % (name, [k for k, _ in found]))
        (doc, line), text = found[0]
        return "%s:%d" % (doc, line), text

    def run_bash(self, script, where, cwd, env=None, timeout=120):
        p = subprocess.run(["bash", "-euo", "pipefail", "-c", script], cwd=cwd, capture_output=True, text=True,
                           timeout=timeout, env=dict(self.env(), **(env or {})))
        self.assertEqual(p.returncode, 0, "%s exited %d:\n%s\n%s\n%s" % (where, p.returncode, script, p.stdout,
                                                                     p.stderr[-3000:]))
        return p

    def env(self):
        return dict(os.environ, PATH=os.path.abspath(os.path.join(BIN, "bin")) + os.pathsep + os.environ["PATH"])

    def workdir(self, name):
        """A fresh folder for one block, with `corpus` the tiny corpus."""
        d = os.path.join(self.dir, name)
        os.makedirs(d)
        os.symlink(self.corpus, os.path.join(d, "corpus"))
        return d

    def test_every_block_is_run_or_marked_not_run_with_a_reason(self):
        problems = []
        for (doc, line), (text, mark) in sorted(self.blocks.items()):
            where = "%s:%d" % (doc, line)
            if mark is None:
                problems.append("%s: runs %r but is neither run by this test (<!-- %s: NAME --> and a runner) "
                                "nor marked <!-- not run: REASON -->" % (where, " ".join(commands(text)[0]), RUN_BY))
            elif mark[0] == "not run" and len(mark[1]) < 10:
                problems.append("%s: `not run` gives no reason: %r" % (where, mark[1]))
            elif mark[0] == RUN_BY and mark[1] not in RUNNERS:
                problems.append("%s: marked %r, which no test of %s runs" % (where, mark[1], RUNNERS))
        marked = [mark[1] for text, mark in self.blocks.values() if mark and mark[0] == RUN_BY]
        for name in RUNNERS:
            if marked.count(name) != 1:
                problems.append("runner %r runs %d blocks (marked <!-- %s: %s -->), not 1" % (name, marked.count(name),
                                                                                             RUN_BY, name))
        self.assertEqual(problems, [], "\n".join(problems))
        self.assertGreaterEqual(len(self.blocks), 20)  # the scan finds the docs' commands at all

    def test_blocks_not_run_use_only_flags_their_binary_has(self):
        bad = []
        for (doc, line), (text, mark) in sorted(self.blocks.items()):
            if mark and mark[0] == "not run":
                for words in commands(text):
                    if os.path.basename(words[0]) in PROGRAMS:
                        unknown = unknown_flags(words)
                        if unknown:
                            bad.append("%s:%d: %s has no %s" % (doc, line, help_text(words)[1], ", ".join(unknown)))
        self.assertEqual(bad, [], "\n".join(bad))

    def test_unknown_flags_are_found(self):
        # The control of the check above: the Slurm script's old `--threads` on sweep.
        self.assertEqual(unknown_flags("train_sed sweep --corpus c --threads 2 --train-threads 2".split()),
                         ["--threads"])
        self.assertEqual(unknown_flags("train_sed corpus synth --out d --interactions 3".split()), [])

    # The runners: one per block marked `<!-- run by tests/python/readme_examples_test.py: NAME -->`.
    def test_corpus_synth_and_check(self):
        where, text = self.block("corpus-synth-check")
        d = self.workdir("synth_check")
        script = substitute(text, [SMALL_CORPUS, ("/tmp/synth_full", "synth_full")], where)
        p = self.run_bash(script, where, d)
        self.assertRegex(p.stdout, r"(?m)^interactions\s+3 ")
        self.assertEqual(len(sedtest.interactions(os.path.join(d, "synth_full"))), 3)

    def test_four_models_cv(self):
        where, text = self.block("four-models")
        d = self.workdir("four_models")
        os.unlink(os.path.join(d, "corpus"))  # the block makes its own
        script = substitute(text, [("--interactions 278", "--interactions 6 --duration-scale 0.1 --threads 1"),
                                   ("--model M", "--model lr"), ("M.json", "lr.json"),
                                   ("--plots M/", "--plots lr/")], where)
        self.run_bash(script, where, d)
        with open(os.path.join(d, "lr.json")) as f:
            report = json.load(f)
        self.assertIn("schema_version", report)
        self.assertTrue(any(n.endswith(".png") for n in os.listdir(os.path.join(d, "lr"))))

    @functools.lru_cache(maxsize=None)
    def cells(self, grid):
        out = subprocess.run([sedtest.TRAIN_SED, "sweep", "--model", "lstm", *grid.split(), "--list-cells"],
                             capture_output=True, text=True, check=True).stdout
        return [c for c in out.split("\n") if c]

    def check_table(self, path, cells):
        with open(path) as f:
            report = json.load(f)
        got = sorted((c["settings"]["tau"], c["settings"]["eta"]) for c in report["cells"])
        self.assertEqual(got, sorted((float(c.split()[2]), float(c.split()[3])) for c in cells))

    def test_gnu_parallel_sweep(self):
        where, text = self.block("gnu-parallel-sweep")
        if not shutil.which("parallel"):
            self.skipTest("GNU parallel is not installed (third_party/packages.txt)")
        d = self.workdir("parallel")
        self.run_bash(substitute(text, [GRID, PAPER], where), where, d)
        self.check_table(os.path.join(d, "table2.json"), self.cells(GRID[1]))
        self.assertTrue(os.listdir(os.path.join(d, "plots")))

    def test_slurm_array_then_merge(self):
        where, script = self.block("slurm-sbatch")
        submit_where, submit = self.block("slurm-submit")
        # The doc's --array covers exactly its grid's cells.
        array = re.search(r"^#SBATCH --array=0-(\d+)$", script, re.M)
        self.assertTrue(array, script)
        self.assertEqual(int(array.group(1)) + 1, len(self.cells(GRID[0])), "the --array range of " + where)
        d = self.workdir("slurm")
        with open(os.path.join(d, "sweep_cells.sbatch"), "w") as f:
            f.write(substitute(script, [GRID, PAPER], where))
        cells = self.cells(GRID[1])
        for task in range(len(cells)):
            p = self.run_bash("bash sweep_cells.sbatch", where, d,
                              env={"SLURM_ARRAY_TASK_ID": str(task), "SLURM_CPUS_PER_TASK": "1"})
            self.assertIn("cell 1/1: lstm tau=%s eta=%s" % tuple(cells[task].split()[2:4]), p.stderr)
        wrap = re.search(r'--wrap "(.*?)"', re.sub(r"\\\n\s*", " ", submit), re.S)
        self.assertTrue(wrap, submit)
        self.run_bash(substitute(wrap.group(1), [GRID], submit_where), submit_where, d)
        self.check_table(os.path.join(d, "table2.json"), cells)


if __name__ == "__main__":
    unittest.main()
