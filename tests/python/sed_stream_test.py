"""sed_stream, the live bridge (issue 14, item 1), end to end: a writer process of this test's own
(not the project's parser) appends an interaction's openface.csv, opensmile.csv, robot.csv and
dialog.csv (the one `train_sed corpus synth` wrote, docs/corpus.md "dialog.csv"; checked against
`train_sed dialog-csv` here and against a derivation of the test's own in raw_values_test.py) at 20x
real rate, in chunks that cut lines in half, some files starting later; sed_stream follows all four
into a real sed_daemon. Its decisions equal `train_sed predict`'s on
the finished files; a daemon killed and restarted mid-interaction loses no decision (the window is
sent again, restart_test.py); SIGINT ends with EndSession and the Goodbye's counts; one stream can come through a pipe
(`--openface -`); a tool chain restarted mid-run (the files truncated and written again, as
FeatureExtraction and SMILExtract do) begins a new session whose decisions are predict's on the new
files.

Run as `sed_stream_test.py --write SRC DST SPEED DELAYS_JSON SEED [OPTIONS_JSON]` it is the writer
process; OPTIONS_JSON may name a stream written to stdout instead of its file ({"stdout": "openface"})
or a restart ({"until": T, "pause": S, "then": SRC2}: SRC's rows up to t=T, S s of silence, then
SRC2's files written over them from their first byte)."""

import csv
import json
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
import unittest

BIN = os.environ.get("SED_BINARY_DIR", "build")
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.environ.get("SED_PYTHON_DIR", os.path.join(BIN, "python")))  # the sedmon package

FILES = {"openface": ("openface.csv", ",", "timestamp"), "opensmile": ("opensmile.csv", ";", "frameTime"),
         "robot": ("robot.csv", ",", "timestamp"), "dialog": ("dialog.csv", ",", "timestamp")}


def write_files(src, dst, speed, delays, seed, to_stdout=None, until=None):
    """Appends each file of src to dst as its tool would: row t at wall time t / speed after the start
    (a file is created delays[name] s late and then catches up), in chunks every 20-80 ms, most of them
    ending inside a line. The stream named by to_stdout goes to stdout (closed at the end); with until,
    only the rows up to t=until are written."""
    rng = random.Random(seed)
    plans = []
    for name, (fname, delim, tcol) in FILES.items():
        if not os.path.exists(os.path.join(src, fname)):
            continue  # a source without that stream (a measurement of three files)
        with open(os.path.join(src, fname), "rb") as f:
            lines = f.read().splitlines(keepends=True)
        header = [h.strip() for h in lines[0].decode().rstrip("\r\n").split(delim)]
        col = header.index(tcol)
        if until is not None:
            lines = lines[:1] + [x for x in lines[1:] if float(x.decode().split(delim)[col]) <= until]
        ends, due, offset = [], [], len(lines[0])
        for line in lines[1:]:
            offset += len(line)
            ends.append(offset)
            due.append(float(line.decode().split(delim)[col]) / speed)
        plans.append({"path": None if name == to_stdout else os.path.join(dst, fname),
                      "data": b"".join(lines), "header": len(lines[0]),
                      "ends": ends, "due": due, "delay": delays.get(name, 0.0), "written": 0, "f": None, "i": 0})
    start = time.monotonic()
    while any(p["written"] < len(p["data"]) for p in plans):
        now = time.monotonic() - start
        for p in plans:
            if now < p["delay"] or p["written"] == len(p["data"]):
                continue
            if p["f"] is None:
                p["f"] = sys.stdout.buffer if p["path"] is None else open(p["path"], "wb")
            while p["i"] < len(p["due"]) and p["due"][p["i"]] <= now:
                p["i"] += 1
            target = p["ends"][p["i"] - 1] if p["i"] else p["header"]
            if p["i"] < len(p["ends"]) and rng.random() < 0.7:  # cut the next line somewhere
                nxt = p["ends"][p["i"]]
                target += rng.randint(1, max(1, nxt - target - 1))
            target = max(target, p["written"])
            if target > p["written"]:
                p["f"].write(p["data"][p["written"]:target])
                p["f"].flush()
                p["written"] = target
        time.sleep(rng.uniform(0.02, 0.08))
    for p in plans:
        p["f"].close()


if __name__ == "__main__" and sys.argv[1:2] == ["--write"]:
    opts = json.loads(sys.argv[7]) if len(sys.argv) > 7 else {}
    write_files(sys.argv[2], sys.argv[3], float(sys.argv[4]), json.loads(sys.argv[5]), int(sys.argv[6]),
                opts.get("stdout"), opts.get("until"))
    if "then" in opts:
        time.sleep(opts["pause"])  # the tools stopped; then they start again on the same files
        write_files(opts["then"], sys.argv[3], float(sys.argv[4]), {}, int(sys.argv[6]) + 1)
    sys.exit(0)

import sedtest  # noqa: E402
import sedmon  # noqa: E402
from sedmon import sed_pb2  # noqa: E402

SED_STREAM = os.path.join(BIN, "bin", "sed_stream")
TAU = 2.0
SESSION = r"live-\d{8}T\d{6}\.\d{3}Z"  # a run's own session id: live-<its UTC start time>


def run(*argv):
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)


def slurp(path):
    with open(path) as f:
        return f.read()


def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


class SedStreamTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.dir = tempfile.mkdtemp(prefix="sedmon_stream_test_")
        train_sed = os.path.join(BIN, "bin", "train_sed")
        cls.corpus, cls.model = sedtest.small_lstm(cls.dir, tau=TAU)
        predictions = os.path.join(cls.dir, "offline.csv")
        run(train_sed, "predict", "--model", cls.model, "--corpus", cls.corpus, "--out", predictions)
        cls.offline = {}
        cls.offline_rows = {}
        for r in read_csv(predictions):
            cls.offline.setdefault(r["interaction"], []).append((float(r["t"]), float(r["p_sed"])))
            cls.offline_rows.setdefault(r["interaction"], []).append(r)
        cls.daemon, cls.port, cls.log = sedtest.start_daemon(cls.model, os.path.join(cls.dir, "daemon.log"))
        c = sedmon.Client.connect("127.0.0.1", cls.port)
        cls.columns = sedmon.schema_columns(c.welcome)
        cls.dialog_features = c.welcome.dialog_features
        c.close()

    @classmethod
    def tearDownClass(cls):
        sedtest.stop_daemon_and_clean(cls)

    def source(self, interaction):
        """A folder with the interaction's four files as the corpus holds them: the three tools' and
        the dialog.csv corpus synth wrote."""
        src = os.path.join(self.dir, "src_" + interaction)
        if os.path.isdir(src):
            return src
        os.makedirs(src)
        folder = os.path.join(self.corpus, interaction)
        for name in ("openface.csv", "opensmile.csv", "robot.csv", "dialog.csv"):
            shutil.copy(os.path.join(folder, name), src)
        return src

    def test_dialog_csv_of_corpus_synth_is_the_converters(self):
        """Both producers of dialog.csv write the same bytes: corpus synth, and train_sed dialog-csv
        from the interaction's ELAN file (folder or file named), in the definition the model reads."""
        folder = os.path.join(self.corpus, "u0001")
        with open(os.path.join(folder, "dialog.csv")) as f:
            synth = f.read()
        header = synth.split("\n", 1)[0].split(",")
        self.assertEqual(header, ["timestamp"] + self.columns[sed_pb2.STREAM_DIALOG])
        self.assertEqual(self.dialog_features, "turn-elapsed")
        for how in (["--interaction", folder], ["--interaction", folder, "--eaf", os.path.join(folder, "annotator1.eaf")]):
            out = os.path.join(self.dir, "dialog_converted.csv")
            run(os.path.join(BIN, "bin", "train_sed"), "dialog-csv", *how, "--dialog", self.dialog_features,
                "--out", out)
            self.assertEqual(slurp(out), synth, how)
        bad = subprocess.run([os.path.join(BIN, "bin", "train_sed"), "dialog-csv", "--interaction", folder, "--out",
                              os.path.join(self.dir, "no_such_folder", "dialog.csv")], capture_output=True, text=True)
        self.assertEqual(bad.returncode, 1)
        self.assertIn("no_such_folder does not exist", bad.stderr)

    def start(self, interaction, port, speed, delays, *flags, writer_options=None, src=None):
        """Starts the writer and sed_stream on a fresh folder; returns (writer, bridge, dst, csv path,
        stderr path, writer start time). writer_options: the writer's OPTIONS_JSON; its "stdout"
        stream reaches sed_stream through a pipe, as `-`."""
        # The source folders first: deriving one takes a second or more on a loaded machine, longer
        # than a short --idle-ms lets sed_stream wait for files that do not exist yet.
        src = src or self.source(interaction)
        writer_options = dict(writer_options or {})
        piped = writer_options.get("stdout")
        if "then" in writer_options:
            writer_options["then"] = self.source(writer_options["then"])
        dst = tempfile.mkdtemp(prefix="live_", dir=self.dir)
        out = os.path.join(dst, "decisions.csv")
        err_path = os.path.join(dst, "sed_stream.err")
        err = open(err_path, "w")
        read_end, write_end = os.pipe() if piped else (None, None)
        bridge = subprocess.Popen([SED_STREAM, "--daemon", "127.0.0.1:%d" % port, "--csv", out, "--quiet",
                                   *["--%s=%s" % (n, "-" if n == piped else os.path.join(dst, FILES[n][0]))
                                     for n in FILES], *flags],
                                  stderr=err, stdin=read_end)
        err.close()
        time.sleep(0.2)
        t0 = time.monotonic()
        writer = subprocess.Popen([sys.executable, os.path.abspath(__file__), "--write", src,
                                   dst, str(speed), json.dumps(delays), "7", json.dumps(writer_options)],
                                  stdout=write_end)
        if piped:
            # Only the two children hold the pipe: sed_stream sees its end when the writer exits.
            os.close(read_end)
            os.close(write_end)
        return writer, bridge, dst, out, err_path, t0

    def assert_predicts(self, rows, interaction, stderr):
        """rows are predict's decisions on the finished files of `interaction`, all of them."""
        offline = self.offline[interaction]
        self.assertEqual(len(rows), len(offline), stderr)
        for r, (t, p) in zip(rows, offline):
            self.assertAlmostEqual(float(r["t"]), t, places=6)
            self.assertLessEqual(abs(float(r["p_sed"]) - p), 1e-5, "t=%g" % t)
        return max(abs(float(r["p_sed"]) - p) for r, (_, p) in zip(rows, offline))

    def test_decisions_equal_predict_on_the_finished_files(self):
        writer, bridge, _, out, err, _ = self.start("u0001", self.port, 20, {"openface": 0.4, "dialog": 0.2},
                                                    "--exit-at-eof", "--idle-ms", "1000")
        self.assertEqual(writer.wait(timeout=60), 0)
        self.assertEqual(bridge.wait(timeout=60), 0, slurp(err))
        stderr = slurp(err)
        rows = read_csv(out)
        offline = self.offline["u0001"]
        self.assertEqual(len(rows), len(offline), stderr)
        for r, (t, p) in zip(rows, offline):
            self.assertAlmostEqual(float(r["t"]), t, places=6)
            self.assertLessEqual(abs(float(r["p_sed"]) - p), 1e-5, "t=%g" % t)
        # Provenance: the same columns, the same values as predict's (the files begin at a block's start, so no
        # window is partial; no sample is late; the synthetic face is lost for seconds at a time, so its coverage varies).
        provenance = ["coverage_robot", "coverage_openface", "coverage_opensmile", "coverage_dialog", "partial",
                      "late_samples"]
        for r, o in zip(rows, self.offline_rows["u0001"]):
            self.assertEqual([r[k] for k in provenance], [o[k] for k in provenance], "t=%s" % r["t"])
        self.assertEqual({r["partial"] for r in rows}, {"0"})
        self.assertGreater(len({r["coverage_openface"] for r in rows}), 1)
        self.assertEqual(len({r["session"] for r in rows}), 1)
        self.assertRegex(rows[0]["session"], "^%s$" % SESSION)
        self.assertRegex(stderr, r"goodbye \(session %s\): end of session \(%d decisions, \d+ samples, "
                                 r"0 rejected, 0 of them late\)" % (SESSION, len(rows)))
        self.assertIn("0 bad rows dropped", stderr)
        # The dialog stream was followed, every row a sample (the model reads DIALOG).
        dialog = re.search(r"dialog \S+dialog.csv: (\d+) rows, (\d+) samples, 0 bad rows dropped", stderr)
        self.assertIsNotNone(dialog, stderr)
        self.assertGreater(int(dialog.group(1)), 0)
        self.assertEqual(dialog.group(1), dialog.group(2))
        print("[live 20x] %d decisions = predict's, max |dp| %.2g" % (
            len(rows), max(abs(float(r["p_sed"]) - p) for r, (_, p) in zip(rows, offline))), file=sys.stderr)

    def test_daemon_killed_and_restarted_loses_no_decision(self):
        # sed_stream sends the new daemon the window of the next decision again (its replay buffer,
        # docs/daemon.md "Reconnect policy"): every decision is predict's, none twice, one session id.
        # tests/python/restart_test.py has SIGTERM, the idle tools and --resume.
        log1 = os.path.join(self.dir, "restart1.log")
        daemon, port, log = sedtest.start_daemon(self.model, log1)
        speed = 10
        writer, bridge, _, out, err, t0 = self.start("u0004", port, speed, {}, "--exit-at-eof", "--idle-ms", "1000")
        time.sleep(3.0)
        daemon.kill()
        daemon.wait()
        log.close()
        killed = (time.monotonic() - t0) * speed
        daemon, _, log2 = sedtest.start_daemon(self.model, os.path.join(self.dir, "restart2.log"),
                                               listen="127.0.0.1:%d" % port)
        try:
            restarted = (time.monotonic() - t0) * speed
            self.assertEqual(writer.wait(timeout=60), 0)
            self.assertEqual(bridge.wait(timeout=60), 0, slurp(err))
        finally:
            daemon.terminate()
            daemon.wait(timeout=10)
            log2.close()
        stderr = slurp(err)
        rows = read_csv(out)
        dp = self.assert_predicts(rows, "u0004", stderr)
        ts = [float(r["t"]) for r in rows]
        self.assertEqual(ts, sorted(set(ts)))
        self.assertEqual(len({r["session"] for r in rows}), 1, stderr)
        self.assertIn("lost session live-", stderr)
        lost = re.search(r"no decision lost: t=([\d.]+) follows t=([\d.]+)", stderr)
        self.assertIsNotNone(lost, stderr)
        self.assertNotIn("gap: no decisions", stderr)
        print("[restart] killed at t=%.1f, listening again at t=%.1f; %s; %d decisions = predict's, max |dp| "
              "%.2g" % (killed, restarted, lost.group(0), len(rows), dp), file=sys.stderr)

    def test_one_stream_through_a_pipe_gives_predicts_decisions(self):
        writer, bridge, _, out, err, _ = self.start("u0003", self.port, 20, {"opensmile": 0.3}, "--exit-at-eof",
                                                    "--idle-ms", "1000", writer_options={"stdout": "openface"})
        self.assertEqual(writer.wait(timeout=60), 0)
        self.assertEqual(bridge.wait(timeout=60), 0, slurp(err))
        stderr = slurp(err)
        rows = read_csv(out)
        dp = self.assert_predicts(rows, "u0003", stderr)
        self.assertEqual(len({r["session"] for r in rows}), 1)
        self.assertRegex(stderr, r"openface -: \d+ rows, \d+ samples, 0 bad rows dropped")
        print("[stdin] openface through a pipe: %d decisions = predict's, max |dp| %.2g" % (len(rows), dp),
              file=sys.stderr)

    def test_a_restarted_tool_chain_begins_a_new_session_with_predicts_decisions(self):
        # u0002's first 8 s, the tools stop for 0.3 s, then they start again and write u0005 over the
        # same files (truncated in place, the inode kept: what FeatureExtraction and SMILExtract do).
        writer, bridge, _, out, err, _ = self.start(
            "u0002", self.port, 20, {}, "--exit-at-eof", "--idle-ms", "1000",
            writer_options={"until": 8.0, "pause": 0.3, "then": "u0005"})
        self.assertEqual(writer.wait(timeout=60), 0)
        self.assertEqual(bridge.wait(timeout=60), 0, slurp(err))
        stderr = slurp(err)
        rows = read_csv(out)
        self.assertIn("was truncated or replaced (the tool restarted): a new session begins", stderr)
        self.assertEqual(stderr.count("a new session begins"), 1, stderr)
        self.assertRegex(stderr, r"goodbye \(session %s\): end of session" % SESSION)
        base = rows[0]["session"]
        first = [r for r in rows if r["session"] == base]
        second = [r for r in rows if r["session"] == base + ".2"]
        self.assertEqual(len(first) + len(second), len(rows), stderr)
        self.assertTrue(first, stderr)
        dp = self.assert_predicts(second, "u0005", stderr)
        self.assertRegex(stderr, r"goodbye \(session %s\.2\): end of session \(%d decisions, \d+ samples, "
                                 r"0 rejected, 0 of them late\)" % (re.escape(base), len(second)))
        print("[tool restart] %d decisions before, then %d = predict's on the new files, max |dp| %.2g" % (
            len(first), len(second), dp), file=sys.stderr)

    def test_predict_skip_bad_rows_gives_sed_streams_decisions_on_files_with_a_bad_row(self):
        """Issue 24 item 7: one rule for a bad row (sedmon/bad_rows.h). robot.csv gets a row with a field
        that is not a number, opensmile.csv a row whose time goes backwards: predict refuses them by
        default, `predict --skip-bad-rows` drops and counts each, and its decisions are predict's on the
        files without those rows and sed_stream's on the same files."""
        corpus = os.path.join(self.dir, "bad_rows_corpus")
        folder = os.path.join(corpus, "u0003")
        shutil.copytree(os.path.join(self.corpus, "u0003"), folder)
        inserted = {}
        for name, delim, column, value in (("robot.csv", ",", 1, "x"), ("opensmile.csv", ";", 1, "0.5")):
            path = os.path.join(folder, name)
            with open(path) as f:
                lines = f.read().splitlines(keepends=True)
            k = len(lines) // 2
            fields = lines[k].rstrip("\n").split(delim)
            fields[column] = value
            lines.insert(k + 1, delim.join(fields) + "\n")
            inserted[name] = k + 2  # its line number
            with open(path, "w") as f:
                f.writelines(lines)
        train_sed = os.path.join(BIN, "bin", "train_sed")
        out = os.path.join(self.dir, "bad_rows_predict.csv")
        strict = subprocess.run([train_sed, "predict", "--model", self.model, "--corpus", corpus, "--out", out],
                                capture_output=True, text=True)
        self.assertEqual(strict.returncode, 1, strict.stderr)
        # robot.csv is read first: its bad row is the error, named with its line and field.
        self.assertIn("robot.csv:%d: column 'sonar_front' (field 2)" % inserted["robot.csv"], strict.stderr)
        skip = subprocess.run([train_sed, "predict", "--model", self.model, "--corpus", corpus, "--out", out,
                               "--skip-bad-rows"], capture_output=True, text=True)
        self.assertEqual(skip.returncode, 0, skip.stderr)
        self.assertIn("robot.csv: 1 bad row(s) skipped; first: %s:%d: column 'sonar_front' (field 2): expected a "
                      "number, found 'x'" % (os.path.join(folder, "robot.csv"), inserted["robot.csv"]), skip.stderr)
        self.assertIn("opensmile.csv: 1 bad row(s) skipped; first: %s:%d: column 'frameTime': timestamp 0.500000 is "
                      "before the previous row's" % (os.path.join(folder, "opensmile.csv"), inserted["opensmile.csv"]),
                      skip.stderr)
        self.assertIn("--skip-bad-rows: 2 bad row(s) skipped in all", skip.stderr)
        rows = read_csv(out)
        self.assertEqual(list(rows[0].keys())[:5], ["interaction", "t", "t_label", "annotated", "p_sed"])
        skipped = [(float(r["t"]), float(r["p_sed"])) for r in rows]
        self.assertEqual(skipped, self.offline["u0003"])  # the files without those rows: the same bytes out
        # sed_stream on the same four files, as the tools would have written them.
        src = os.path.join(self.dir, "src_bad_rows")
        os.makedirs(src)
        for name in ("openface.csv", "opensmile.csv", "robot.csv", "dialog.csv"):
            shutil.copy(os.path.join(folder, name), src)
        writer, bridge, _, csv_out, err, _ = self.start("u0003", self.port, 20, {}, "--exit-at-eof", "--idle-ms",
                                                        "1000", src=src)
        self.assertEqual(writer.wait(timeout=60), 0)
        self.assertEqual(bridge.wait(timeout=60), 0, slurp(err))
        stderr = slurp(err)
        self.assertRegex(stderr, r"robot \S+: \d+ rows, \d+ samples, 1 bad rows dropped")
        self.assertRegex(stderr, r"opensmile \S+: \d+ rows, \d+ samples, 1 bad rows dropped")
        dp = self.assert_predicts(read_csv(csv_out), "u0003", stderr)
        print("[bad rows] predict --skip-bad-rows = predict without the rows; sed_stream: %d decisions, max |dp| %.2g"
              % (len(skipped), dp), file=sys.stderr)

    def test_sigint_ends_the_session_with_the_goodbye_counts(self):
        writer, bridge, _, out, err, _ = self.start("u0002", self.port, 20, {"robot": 0.3})
        time.sleep(1.5)
        bridge.send_signal(signal.SIGINT)
        self.assertEqual(bridge.wait(timeout=30), 0, slurp(err))
        writer.wait(timeout=60)
        stderr = slurp(err)
        self.assertIn("SIGINT: ending the session", stderr)
        m = re.search(r"goodbye \(session %s\): end of session \((\d+) decisions, (\d+) samples" % SESSION, stderr)
        self.assertIsNotNone(m, stderr)
        self.assertEqual(int(m.group(1)), len(read_csv(out)))
        self.assertGreater(int(m.group(2)), 0)


if __name__ == "__main__":
    unittest.main()
