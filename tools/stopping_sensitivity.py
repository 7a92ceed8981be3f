#!/usr/bin/env python3
"""Stopping sensitivity (issue 25, part 5): the paper preset at one tau / eta with several early-
stopping patiences, for lr, dnn, gru and lstm, one `train_sed cv` report per run and a summary.

The paper says only "an early stopping callback to stop the training once the validation accuracy
started to decrease. In general, the models converge after a maximum of 35 epochs" (section 5.3);
this shows how the results and the epochs reached move with that reading.

  python3 tools/stopping_sensitivity.py --corpus DIR --out DIR [--state DIR] [--build DIR]
      [--models lr,dnn,gru,lstm] [--patience 0,1,3,10] [--seeds 1] [--seed 1] [--tau 5] [--eta 2]
      [--max-epochs N] [--workers 2] [--restore-best-weights]

Each run is `train_sed cv --protocol paper --patience P --train-threads 1 --threads 1 --seeds N`;
`--workers` of them at a time (two workers of one LibTorch thread: this machine's 2 cores). Logistic
regression runs once: patience is a setting of the networks' training and does not apply to it
(its row in the summary has patience null and says so). Resumable: a finished run is
STATE/<model>_p<P>.json (lr: lr.json), renamed into place only when cv exits 0, beside
<name>.run.json (its cv arguments, wall time, load average); running again skips finished runs, and
refuses a finished run that other arguments (another corpus, seeds, tau, ...) made. At the end OUT holds a copy of every run's report and summary.json: per run the
epochs reached and the kept epoch per seed and fold, balanced accuracy and AUC (mean, fold sd, seed
sd), the seeds, the wall time, and, once, the git commit, the machine and its load average.
Patience 0 and 1 are one rule here (sedmon stops as Keras 2.2 does: at an epoch without improvement
once `wait >= patience`, and wait is 1 at the first such epoch); both are run, as asked, and the
patience-1 row says whether its report matched patience 0's (`same_as_patience_0`).
`--restore-best-weights` runs the networks with `--restore-best-weights true` (the preset keeps the
last epoch's weights, Keras' default): the same training, kept at its best validation epoch instead;
its runs are named <model>_p<P>_restore, so one state folder can hold both.
Exit status 0 only when every run finished; a failed run is named with the tail of its log."""
import argparse
import concurrent.futures
import datetime
import json
import os
import shutil
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MODELS = ("lr", "dnn", "gru", "lstm")
# Longest first, so that two workers finish at about the same time.
COST = {"lstm": 4, "gru": 3, "dnn": 2, "lr": 1}
PAPER_QUOTE = ("We trained each model with 100 epochs, using an early stopping callback to stop the training "
               "once the validation accuracy started to decrease. In general, the models converge after a "
               "maximum of 35 epochs. (Ben-Youssef et al., section 5.3)")


def fail(message, code=1):
    print(f"stopping_sensitivity.py: {message}", file=sys.stderr)
    sys.exit(code)


def int_list(text, what):
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        fail(f"{what} '{text}': expected a comma list of integers, e.g. 0,1,3,10", 2)
    if not values or any(v < 0 for v in values):
        fail(f"{what} '{text}': expected a comma list of integers >= 0", 2)
    return values


def parse_args(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--corpus", required=True, help="corpus folder (train_sed corpus synth --out ...)")
    p.add_argument("--out", required=True, help="folder for the run reports and summary.json")
    p.add_argument("--state", help="folder of finished runs, for resuming (default: OUT/state)")
    p.add_argument("--build", default=os.path.join(ROOT, "build"), help="build folder holding bin/train_sed")
    p.add_argument("--models", default=",".join(MODELS), help="comma list of lr, dnn, gru, lstm")
    p.add_argument("--patience", default="0,1,3,10", help="comma list of patiences for the networks")
    p.add_argument("--seeds", type=int, default=1, help="cv --seeds: seeds per run (default 1)")
    p.add_argument("--seed", type=int, default=1, help="cv --seed: the first seed (default 1)")
    p.add_argument("--tau", default="5", help="observation window, s (default 5)")
    p.add_argument("--eta", default="2", help="buffer, s (default 2)")
    p.add_argument("--max-epochs", type=int, help="cv --max-epochs (default: the paper preset's 100)")
    p.add_argument("--workers", type=int, default=2, help="runs at a time, one LibTorch thread each (default 2)")
    p.add_argument("--restore-best-weights", action="store_true",
                   help="networks keep their best validation epoch's weights (the preset keeps the last epoch's)")
    args = p.parse_args(argv)
    args.models = [m.strip() for m in args.models.split(",") if m.strip()]
    unknown = [m for m in args.models if m not in MODELS]
    if unknown or not args.models:
        fail(f"--models '{','.join(unknown) or '(none)'}': expected a comma list of {', '.join(MODELS)}", 2)
    args.patience = sorted(set(int_list(args.patience, "--patience")))
    if args.seeds < 1 or args.workers < 1:
        fail("--seeds and --workers must be at least 1", 2)
    if args.max_epochs is not None and args.max_epochs < 1:
        fail("--max-epochs must be at least 1", 2)
    args.state = args.state or os.path.join(args.out, "state")
    args.train_sed = os.path.join(args.build, "bin", "train_sed")
    if not os.access(args.train_sed, os.X_OK):
        fail(f"no {args.train_sed} (build it: ninja -C {args.build} train_sed, or give --build)")
    if not os.path.isdir(args.corpus):
        fail(f"--corpus {args.corpus}: not a folder (make one with train_sed corpus synth --out {args.corpus})")
    return args


def planned_runs(args):
    runs = []
    for model in args.models:
        if model == "lr":
            runs.append(("lr", None))
        else:
            runs.extend((model, p) for p in args.patience)
    return sorted(runs, key=lambda r: (-COST[r[0]], -(r[1] or 0)))


def run_name(model, patience, restore=False):
    if patience is None:
        return model
    return f"{model}_p{patience}" + ("_restore" if restore else "")


def cv_command(args, model, patience):
    """The cv command of one run, without its --json."""
    command = [args.train_sed, "cv", "--corpus", os.path.abspath(args.corpus), "--model", model, "--tau", args.tau, "--eta",
               args.eta, "--protocol", "paper", "--seed", str(args.seed), "--seeds", str(args.seeds),
               "--train-threads", "1", "--threads", "1"]
    if patience is not None:
        command += ["--patience", str(patience)]
        if args.max_epochs is not None:
            command += ["--max-epochs", str(args.max_epochs)]
        if args.restore_best_weights:
            command += ["--restore-best-weights", "true"]
    return command


def execute(args, model, patience):
    """Runs one cv unless its report is already in the state folder; returns (name, seconds or None)."""
    name = run_name(model, patience, args.restore_best_weights)
    final = os.path.join(args.state, name + ".json")
    run_file = os.path.join(args.state, name + ".run.json")
    partial = final + ".part"
    command = cv_command(args, model, patience)
    identity = command[1:]  # what identifies a run: its cv arguments, not the binary's path
    command += ["--json", partial]
    if os.path.isfile(final):
        made_by = None
        if os.path.isfile(run_file):
            with open(run_file) as f:
                made_by = json.load(f).get("cv_arguments")
        if made_by != identity:
            raise RuntimeError(f"{final} was made by other cv arguments ({' '.join(made_by or ['unknown'])}) than "
                               f"this invocation's ({' '.join(identity)}): give another --state, or remove it")
        return name, None
    log = os.path.join(args.state, name + ".log")
    start = time.monotonic()
    with open(log, "w") as err, open(os.path.join(args.state, name + ".txt"), "w") as out:
        code = subprocess.call(command, stdout=out, stderr=err)
    seconds = time.monotonic() - start
    if code != 0:
        with open(log) as f:
            tail = "".join(f.readlines()[-15:])
        raise RuntimeError(f"run {name} (train_sed cv exit {code}) failed; the end of {log}:\n{tail}")
    with open(partial) as f:
        json.load(f)  # a report that does not parse is a failed run, not a finished one
    with open(run_file, "w") as f:
        json.dump({"cv_arguments": identity, "wall_seconds": round(seconds, 1),
                   "load_average_after": list(os.getloadavg())}, f)
    os.replace(partial, final)
    return name, seconds


def fold_epochs(report):
    """Per seed and fold: epochs run, the best validation epoch and the epoch whose weights were kept
    (networks: the last one run unless restore_best_weights), or the solver's figures (lr)."""
    rows = []
    for fold in report.get("folds", []):
        history = fold.get("history") or {}
        row = {"seed": fold.get("seed"), "fold": fold.get("fold")}
        if "epochs" in history:
            row["epochs_run"] = len(history["epochs"])
            row["best_epoch"] = history.get("best_epoch")
            row["epoch_kept"] = history.get("kept_epoch")
        else:
            row["solver"] = history.get("solver")
            row["iterations"] = history.get("iterations")
            row["converged"] = history.get("converged")
        rows.append(row)
    return rows


def summarise(args, runs, started, load_before):
    summary_runs = []
    # The commit of train_sed that trained each run (its report's run.commit): runs reused from the
    # state folder may be older than this script's checkout.
    train_commits = set()
    for model, patience in sorted(runs, key=lambda r: (MODELS.index(r[0]), r[1] or 0)):
        name = run_name(model, patience, args.restore_best_weights)
        with open(os.path.join(args.state, name + ".json")) as f:
            report = json.load(f)
        train_commits.add((report.get("run") or {}).get("commit"))
        wall_path = os.path.join(args.state, name + ".run.json")
        wall = {}
        if os.path.isfile(wall_path):
            with open(wall_path) as f:
                wall = json.load(f)
        shutil.copyfile(os.path.join(args.state, name + ".json"), os.path.join(args.out, name + ".json"))
        hyper = report.get("hyper_parameters", {})
        folds = fold_epochs(report)
        epochs = [r["epochs_run"] for r in folds if "epochs_run" in r]
        entry = {
            "model": model, "patience": patience, "file": name + ".json",
            "seeds": [s.get("seed") for s in report.get("seeds", [])] or [report.get("seed")],
            "balanced_accuracy": report.get("accuracy"), "auc": report.get("auc"),
            "folds": folds,
            "epochs_run": {"min": min(epochs), "max": max(epochs)} if epochs else None,
            "max_epochs": hyper.get("max_epochs"), "restore_best_weights": hyper.get("restore_best_weights"),
            "collapsed_folds": (report.get("collapse") or {}).get("collapsed_folds"),
            "cv_arguments": wall.get("cv_arguments"),
            "wall_seconds": wall.get("wall_seconds"), "load_average_after": wall.get("load_average_after"),
        }
        if patience is None:
            entry["note"] = "patience does not apply: logistic regression is solved, not trained by epochs"
        elif hyper.get("patience") != patience:
            raise RuntimeError(f"{name}.json records patience {hyper.get('patience')}, not {patience}")
        elif bool(hyper.get("restore_best_weights")) != args.restore_best_weights:
            raise RuntimeError(f"{name}.json records restore_best_weights {hyper.get('restore_best_weights')}")
        summary_runs.append(entry)
    # sedmon stops when an epoch does not improve and `wait >= patience` (models/fit.cc), Keras 2.2's
    # rule: wait is 1 at the first such epoch, so patience 0 and 1 are one rule. Say whether they matched.
    by_key = {(r["model"], r["patience"]): r for r in summary_runs}
    for r in summary_runs:
        zero = by_key.get((r["model"], 0))
        if r["patience"] == 1 and zero is not None:
            r["same_as_patience_0"] = (r["folds"] == zero["folds"] and
                                       r["balanced_accuracy"] == zero["balanced_accuracy"] and r["auc"] == zero["auc"])
    try:
        git = subprocess.run(["git", "-C", ROOT, "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                             check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        git = None
    summary = {
        "what": "stopping sensitivity of the paper preset (issue 25, part 5); synthetic corpus unless --corpus "
                "says otherwise: a simulation, not UE-HRI",
        "paper": PAPER_QUOTE,
        "protocol": "paper", "tau": float(args.tau), "eta": float(args.eta),
        "patience": args.patience, "seed": args.seed, "seeds": args.seeds,
        "max_epochs_given": args.max_epochs, "restore_best_weights_given": args.restore_best_weights,
        "workers": args.workers, "train_threads": 1,
        "corpus": os.path.abspath(args.corpus), "script_commit": git,
        "train_sed_commits": sorted(c for c in train_commits if c) or None, "machine": f"{os.cpu_count()} cores",
        "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%MZ"),
        "wall_seconds_this_invocation": round(time.monotonic() - started, 1),
        "load_average_before": load_before, "load_average_after": list(os.getloadavg()),
        "runs": summary_runs,
    }
    with open(os.path.join(args.out, "summary.json"), "w") as f:
        json.dump(summary, f, indent=1)
    return summary


def main(argv):
    args = parse_args(argv)
    os.makedirs(args.state, exist_ok=True)
    os.makedirs(args.out, exist_ok=True)
    started = time.monotonic()
    load_before = list(os.getloadavg())
    runs = planned_runs(args)
    failures = []
    done = 0
    with concurrent.futures.ThreadPoolExecutor(max_workers=args.workers) as pool:
        futures = {pool.submit(execute, args, m, p): (m, p) for m, p in runs}
        for future in concurrent.futures.as_completed(futures):
            done += 1
            try:
                name, seconds = future.result()
                what = "reused from the state folder" if seconds is None else f"done in {seconds:.0f} s"
                print(f"[{done}/{len(runs)}] {name}: {what}", file=sys.stderr)
            except (RuntimeError, OSError, ValueError) as e:
                failures.append(str(e))
                print(f"[{done}/{len(runs)}] {e}", file=sys.stderr)
    if failures:
        fail(f"{len(failures)} of {len(runs)} runs failed (finished runs are kept in {args.state}; "
             f"run again to resume); no summary written")
    summary = summarise(args, runs, started, load_before)
    for r in summary["runs"]:
        acc, auc = r["balanced_accuracy"] or {}, r["auc"] or {}
        epochs = r["epochs_run"]
        reached = "-" if epochs is None else "%d-%d" % (epochs["min"], epochs["max"])
        patience = "-" if r["patience"] is None else r["patience"]
        print(f"{r['model']:5} patience {patience:>3}  balanced accuracy {100 * acc.get('mean', float('nan')):.2f} %"
              f"  AUC {auc.get('mean', float('nan')):.3f}  epochs run {reached}")
    print(f"stopping_sensitivity.py: {len(runs)} runs; reports and summary.json in {args.out}", file=sys.stderr)


if __name__ == "__main__":
    main(sys.argv[1:])
