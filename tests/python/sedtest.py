"""Helpers shared by the Python-side tests: paths from the environment ctest sets, running
train_sed, and reading `train_sed blocks` CSVs into windows exactly as docs/corpus.md defines them."""
import csv
import json
import math
import os
import select
import shutil
import subprocess
import tempfile
import time
import zipfile

BINARY_DIR = os.environ.get("SED_BINARY_DIR", os.path.join(os.path.dirname(__file__), "../../build"))
TRAIN_SED = os.path.join(BINARY_DIR, "bin", "train_sed")


def interactions(corpus):
    """The interaction folders of a corpus, sorted (the corpus folder also holds corpus.json)."""
    return sorted(d for d in os.listdir(corpus) if os.path.isdir(os.path.join(corpus, d)))


def run(*args):
    """Runs train_sed with args; raises with its stderr on failure."""
    p = subprocess.run([TRAIN_SED, *map(str, args)], capture_output=True, text=True)
    if p.returncode != 0:
        raise RuntimeError(f"train_sed {' '.join(map(str, args))} failed ({p.returncode}):\n{p.stderr}")
    return p.stdout


def start_daemon(model, log_path, *flags, timeout=30, listen="127.0.0.1:0", wrapper=()):
    """Starts sed_daemon on listen (a free port of 127.0.0.1 by default) with model and flags, its
    log in log_path, and waits for its readiness block on a pipe (--ready-fd), not for a log line.
    Returns (process, port, log file); stop it with process.terminate(). The HTTP port, with
    --http, is process.http_port. wrapper: a command that execs the daemon (`ip netns exec NS`)."""
    log = open(log_path, "w+")
    read_end, write_end = os.pipe()
    process = subprocess.Popen([*wrapper, os.path.join(BINARY_DIR, "bin", "sed_daemon"), "--model", model,
                                "--listen", listen, "--ready-fd", str(write_end), *map(str, flags)],
                               stderr=log, pass_fds=(write_end,))
    os.close(write_end)
    block = b""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        ready, _, _ = select.select([read_end], [], [], 0.1)
        if not ready:
            continue
        chunk = os.read(read_end, 256)
        if not chunk:
            break
        block += chunk
    os.close(read_end)
    fields = dict(line.split("=", 1) for line in block.decode().splitlines() if "=" in line)
    if fields.get("READY") == "1":
        process.http_port = int(fields["HTTP_PORT"])
        return process, int(fields["PORT"]), log
    process.kill()
    with open(log_path) as f:
        raise RuntimeError("sed_daemon was not ready:\n" + f.read())


def stop_daemon_and_clean(cls):
    """The tearDownClass of a test class that started one daemon (cls.daemon, cls.log) in cls.dir: stops it,
    closes its log, removes the folder."""
    cls.daemon.terminate()
    cls.daemon.wait(timeout=10)
    cls.log.close()
    shutil.rmtree(cls.dir, ignore_errors=True)


def lr_daemon_with_http(cls, prefix, token):
    """The set-up of the HTTP-side tests, on the test class cls: a 6-interaction corpus (cls.corpus),
    a small LR (cls.model), a token file holding token (cls.token_file), and a daemon serving it
    with --http (cls.daemon, cls.port, cls.http_port, cls.log) in a fresh folder cls.dir."""
    cls.dir = tempfile.mkdtemp(prefix=prefix)
    cls.corpus = os.path.join(cls.dir, "corpus")
    run("corpus", "synth", "--out", cls.corpus, "--interactions", 6, "--seed", 3, "--duration-scale", 0.15)
    cls.model = os.path.join(cls.dir, "lr.pt")
    run("fit", "--corpus", cls.corpus, "--model", "lr", "--tau", 2, "--eta", 1, "--calibration", "temperature",
        "--lbfgs-max-iter", 30, "--threads", 1, "--out", cls.model)
    cls.token_file = os.path.join(cls.dir, "token")
    with open(cls.token_file, "w") as f:
        f.write(token + "\n")
    os.chmod(cls.token_file, 0o600)
    cls.daemon, cls.port, cls.log = start_daemon(cls.model, os.path.join(cls.dir, "daemon.log"), "--http",
                                                 "127.0.0.1:0", "--auth-token-file", cls.token_file)
    cls.http_port = cls.daemon.http_port  # from its readiness block


def model_metadata(model_path):
    """metadata.json of a model file written by train_sed fit (a TorchScript zip)."""
    with zipfile.ZipFile(model_path) as z:
        name = [n for n in z.namelist() if n.endswith("extra/metadata.json")][0]
        return json.loads(z.read(name))


def small_corpus(interactions=12, seed=7, scale=0.3):
    d = tempfile.mkdtemp(prefix="sedmon_py_")
    corpus = os.path.join(d, "corpus")
    run("corpus", "synth", "--out", corpus, "--interactions", interactions, "--seed", seed,
        "--duration-scale", scale)
    return d, corpus


def tiny_dnn(directory, interactions=3):
    """A corpus of `interactions` very short synthetic interactions and a DNN fitted on it in one
    epoch (8 then 4 units, no calibration) in `directory`: a model for tests of the clients and the
    protocol, where the decisions' values do not matter. Returns (corpus, model)."""
    corpus = os.path.join(directory, "corpus")
    run("corpus", "synth", "--out", corpus, "--interactions", interactions, "--duration-scale", 0.1,
        "--threads", 1)
    model = os.path.join(directory, "dnn.pt")
    run("fit", "--corpus", corpus, "--threads", 1, "--model", "dnn", "--max-epochs", 1, "--hidden1", 8,
        "--hidden2", 4, "--calibration", "none", "--out", model)
    return corpus, model


def small_lstm(directory, tau=2):
    """A 5-interaction corpus (short ones, seed 3) and a tiny LSTM fitted on it (2 epochs, 8 then 2
    units, tau `tau`, eta 1, temperature calibration) in `directory`: what the daemon-side tests
    stream. Returns (corpus, model)."""
    corpus = os.path.join(directory, "corpus")
    run("corpus", "synth", "--out", corpus, "--interactions", 5, "--duration-scale", 0.15, "--threads", 1,
        "--seed", 3)
    model = os.path.join(directory, "lstm.pt")
    run("fit", "--corpus", corpus, "--threads", 1, "--model", "lstm", "--max-epochs", 2, "--hidden1", 8,
        "--hidden2", 2, "--tau", tau, "--eta", 1, "--calibration", "temperature", "--out", model)
    return corpus, model


def read_blocks(path):
    """{interaction: [(t, usable, label or None, [96 floats, nan where missing])]} in block order."""
    out = {}
    with open(path, newline="") as f:
        r = csv.reader(f)
        header = next(r)
        assert header[:6] == ["interaction", "t", "usable", "label_a1", "label_a2", "annotated"], header
        assert len(header) == 6 + 96
        for row in r:
            feats = [float(x) if x != "" else math.nan for x in row[6:]]
            out.setdefault(row[0], []).append(
                (float(row[1]), row[2] == "1", int(row[5]) if row[5] != "" else None, feats))
    return out


def labelled_windows(blocks, T, E):
    """Windows of T blocks, all usable, labelled by block end - E: [(end_t, label, [T x 96])]."""
    out = []
    run_len = 0
    for k, (t, usable, _, _) in enumerate(blocks):
        run_len = run_len + 1 if usable else 0
        if run_len < T:
            continue
        label = blocks[k - E][2]
        if label is None:
            continue
        out.append((t, label, [b[3] for b in blocks[k - T + 1:k + 1]]))
    return out


def all_windows(blocks, T):
    """Every full window (what predict and the daemon score): [(end_t, [T x 96])]."""
    return [(blocks[k][0], [b[3] for b in blocks[k - T + 1:k + 1]]) for k in range(T - 1, len(blocks))]
