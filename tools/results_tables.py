#!/usr/bin/env python3
"""Markdown tables for docs/results.md, read from the JSON that `train_sed sweep --merge` and `train_sed
cv` / sweep cells write, each table preceded by the `<!-- from: FILE -->` marker that
tests/python/results_doc_test.py checks it against. Printing the tables from the JSON, rather than
typing them, is what keeps the page and the files equal; the test is what proves it.

  python3 tools/results_tables.py sweep FILE.json            # per metric: tau x eta, or model x eta
  python3 tools/results_tables.py models FILE.json...        # one row per cv report / sweep cell
  python3 tools/results_tables.py seeds FILE.json            # one row per seed of one report
  python3 tools/results_tables.py stopping summary.json      # tools/stopping_sensitivity.py's runs

A cell of several seeds prints `mean +- seed sd` (the sd of the seeds' means over folds); a cell of
one seed prints its mean alone, since it has no seed sd. Paths are cited as given: run from the
repository's root with paths under docs/. Exit status 2 on a bad argument, 1 on a file that is not
such a JSON, naming the file and the key that was expected."""
import argparse
import json
import os
import sys

METRICS = (("accuracy", "balanced accuracy, %", True, 2), ("f1", "macro F1", False, 3), ("auc", "AUC", False, 3))


def fail(message, code=1):
    print(f"results_tables.py: {message}", file=sys.stderr)
    sys.exit(code)


def load(path):
    try:
        with open(path) as f:
            return json.load(f)
    except OSError as e:
        fail(f"{path}: cannot read: {e.strerror}")
    except json.JSONDecodeError as e:
        fail(f"{path}: line {e.lineno}: not JSON: {e.msg}")


def need(doc, key, path):
    if key not in doc:
        fail(f"{path}: no '{key}' (expected a `train_sed sweep --merge` or `cv --json` report)")
    return doc[key]


def number(value, percent, decimals):
    return f"{value * (100.0 if percent else 1.0):.{decimals}f}"


def figure(stat, percent, decimals, sd_key, seeds=None):
    """`mean +- sd` of a {mean, sd, seed_sd} object, the sd left out when it is absent (a seed sd
    of one seed is 0 in the JSON, and printing it would claim a spread that was never measured)."""
    text = number(stat["mean"], percent, decimals)
    sd = stat.get(sd_key) if not (sd_key == "seed_sd" and seeds is not None and seeds < 2) else None
    if sd is not None:
        text += " +- " + number(sd, percent, decimals)
    return text


def with_fold_sd(stat, percent, decimals):
    """`mean (fold sd)`, or the mean alone when the report has no fold sd."""
    text = number(stat["mean"], percent, decimals)
    if stat.get("sd") is not None:
        text += f" ({number(stat['sd'], percent, decimals)})"
    return text


def label(value):
    return f"{value:g}"


def caption_seeds(low, high):
    if low == high:
        return f"{low} seed{'s' if low > 1 else ''} per cell" + (": mean +- seed sd" if low > 1 else "")
    return f"{low} to {high} seeds per cell: mean +- seed sd where a cell has more than one"


def sweep_tables(path):
    doc = load(path)
    cells = need(doc, "cells", path)
    models = sorted({need(c, "settings", path)["model"] for c in cells})
    taus = need(doc, "taus", path)
    etas = need(doc, "etas", path)
    by_key = {(c["settings"]["model"], c["settings"]["tau"], c["settings"]["eta"]): c for c in cells}
    seeds = [c.get("seeds_count", 1) for c in cells]
    caption = doc.get("caption", "")
    out = []
    rows_are_models = len(taus) == 1
    for key, name, percent, decimals in METRICS:
        if rows_are_models:
            title = f"tau = {label(taus[0])} s, {name}"
            rows = [(m, [by_key.get((m, taus[0], e)) for e in etas]) for m in models]
            corner = "model \\ eta"
        else:
            if len(models) != 1:
                fail(f"{path}: {len(models)} models over {len(taus)} taus: print one tau or one model per file")
            title = f"{models[0].upper()}, {name}"
            rows = [(label(t), [by_key.get((models[0], t, e)) for e in etas]) for t in taus]
            corner = "tau \\ eta"
        facts = "; ".join(x for x in (caption, caption_seeds(min(seeds), max(seeds))) if x)
        out.append(f"**{title}** ({facts})")
        out.append("")
        out.append(f"<!-- from: {path} -->")
        out.append("")
        out.append("| " + corner + " | " + " | ".join(label(e) for e in etas) + " |")
        out.append("|---" * (len(etas) + 1) + "|")
        for row_label, row in rows:
            texts = ["-" if c is None else figure(c[key], percent, decimals, "seed_sd", c.get("seeds_count", 1))
                     for c in row]
            out.append(f"| {row_label} | " + " | ".join(texts) + " |")
        out.append("")
    if not any("collapse" in c for c in cells):
        out.append("Collapsed folds: not recorded (these cells are older than the measure).")
        out.append("")
        return out
    out.append("**Collapsed folds** (folds with at least 10 % of their test windows on one p(SED), of all "
               "folds of all seeds)")
    out.append("")
    out.append(f"<!-- from: {path} -->")
    out.append("")
    if rows_are_models:
        out.append("| model \\ eta | " + " | ".join(label(e) for e in etas) + " |")
        rows = [(m, [by_key.get((m, taus[0], e)) for e in etas]) for m in models]
    else:
        out.append("| tau \\ eta | " + " | ".join(label(e) for e in etas) + " |")
        rows = [(label(t), [by_key.get((models[0], t, e)) for e in etas]) for t in taus]
    out.append("|---" * (len(etas) + 1) + "|")
    for row_label, row in rows:
        texts = ["-" if c is None else
                 "not recorded" if "collapse" not in c else  # cells older than the measure
                 f"{c['collapse']['collapsed_folds']} of {c['collapse']['folds']}" for c in row]
        out.append(f"| {row_label} | " + " | ".join(texts) + " |")
    out.append("")
    return out


def models_table(paths):
    out = [f"<!-- from: {', '.join(paths)}; exempt: model; why: names the model -->", "",
           "| model | seeds | balanced accuracy (fold sd), % | seed sd, % | macro F1 (fold sd) | seed sd | AUC (fold sd) "
           "| seed sd | collapsed folds | ECE |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for path in paths:
        doc = load(path)
        settings = need(doc, "settings", path)
        row = [settings["model"], str(doc.get("seeds_count", 1))]
        for key, _, percent, decimals in METRICS:
            stat = need(doc, key, path)
            row.append(with_fold_sd(stat, percent, decimals))
            sd = stat.get("seed_sd") if doc.get("seeds_count", 1) > 1 else None
            row.append("-" if sd is None else number(sd, percent, decimals))
        collapse = need(doc, "collapse", path)
        row.append(f"{collapse['collapsed_folds']} of {collapse['folds']}")
        row.append(f"{need(doc, 'ece', path):.3f}")
        out.append("| " + " | ".join(row) + " |")
    out.append("")
    return out


def seeds_table(path):
    doc = load(path)
    settings = doc.get("settings", doc)
    out = [f"**{str(settings.get('model', '?')).upper()}, tau {label(settings.get('tau', 0))} / eta "
           f"{label(settings.get('eta', 0))}, every seed**", "",
           f"<!-- from: {path} -->", "",
           "| seed | balanced accuracy (fold sd), % | AUC (fold sd) | collapsed folds | AUC [95 %, this seed's "
           "test interactions] | model - best baseline, AUC [95 %] |",
           "|---|---|---|---|---|---|"]
    for run in need(doc, "seeds", path):
        intervals = run.get("intervals", {})
        model = intervals.get("model", {}).get("auc")
        diff = intervals.get("model_minus_best_baseline", {})
        row = [str(run["seed"]),
               with_fold_sd(run["accuracy"], True, 2),
               with_fold_sd(run["auc"], False, 3),
               str(run.get("collapsed_folds", "-"))]
        row.append("-" if not model else f"{model['estimate']:.3f} [{model['lo']:.3f}, {model['hi']:.3f}]")
        if diff.get("auc"):
            d = diff["auc"]
            row.append(f"{d['estimate']:+.3f} [{d['lo']:+.3f}, {d['hi']:+.3f}] vs {diff.get('baseline', '?')}")
        else:
            row.append("-")
        out.append("| " + " | ".join(row) + " |")
    out.append("")
    return out


def span(values):
    values = [v for v in values if v is not None]
    if not values:
        return "-"
    return str(min(values)) if min(values) == max(values) else f"{min(values)}-{max(values)}"


def stopping_table(path):
    doc = load(path)
    out = [f"<!-- from: {path}; exempt: model; why: names the model -->", "",
           "| model | patience | epochs run (folds) | best validation epoch (folds) | weights kept from epoch "
           "| balanced accuracy (fold sd), % | AUC (fold sd) | collapsed folds | wall, s |",
           "|---|---|---|---|---|---|---|---|---|"]
    for run in need(doc, "runs", path):
        folds = run.get("folds", [])
        acc, auc = run.get("balanced_accuracy") or {}, run.get("auc") or {}
        row = [run["model"], "-" if run["patience"] is None else str(run["patience"]),
               span([f.get("epochs_run") for f in folds]), span([f.get("best_epoch") for f in folds]),
               span([f.get("epoch_kept") for f in folds]),
               with_fold_sd(acc, True, 2) if acc else "-",
               with_fold_sd(auc, False, 3) if auc else "-",
               "-" if run.get("collapsed_folds") is None else str(run["collapsed_folds"]),
               "-" if run.get("wall_seconds") is None else f"{run['wall_seconds']:.1f}"]
        out.append("| " + " | ".join(row) + " |")
    out.append("")
    return out


def main(argv):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("kind", choices=("sweep", "models", "seeds", "stopping"))
    parser.add_argument("files", nargs="+")
    args = parser.parse_args(argv)
    for path in args.files:
        if not os.path.isfile(path):
            fail(f"{path}: no such file", 2)
    if args.kind == "sweep":
        lines = [line for path in args.files for line in sweep_tables(path)]
    elif args.kind == "models":
        lines = models_table(args.files)
    elif args.kind == "seeds":
        lines = [line for path in args.files for line in seeds_table(path)]
    else:
        lines = [line for path in args.files for line in stopping_table(path)]
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
