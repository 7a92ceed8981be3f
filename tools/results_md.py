#!/usr/bin/env python3
"""Markdown tables for docs/results.md from `train_sed sweep --json` output. Ours (measured on the
synthetic corpus) and the paper's (Ben-Youssef et al., Table 2, measured on UE-HRI) are printed as
separate tables: they are measurements of two different datasets, and one does not check the other.
Prints to stdout.
  results_md.py table2 SWEEP.json            LSTM Table 2 (accuracy %, F1, AUC), ours
  results_md.py paper-table2                 the paper's Table 2 (UE-HRI), for the reader's reference
  results_md.py across-eta SWEEP.json TAU    every model across eta at one tau (Figure 4)"""
import json
import sys

# Table 2 of the paper: rows tau 0..6, columns eta 0..5 (None where eta > tau).
PAPER_TABLE2 = {
    "accuracy": [
        [73.42], [74.03, 76.97], [73.70, 76.73, 77.26], [73.74, 77.25, 78.06, 78.32],
        [72.11, 75.60, 77.43, 77.97, 77.02], [72.62, 76.88, 78.56, 78.83, 77.65, 76.07],
        [71.52, 76.28, 74.95, 78.23, 77.67, 75.75]],
    "f1": [
        [0.732], [0.738, 0.768], [0.734, 0.765, 0.771], [0.734, 0.770, 0.779, 0.782],
        [0.716, 0.752, 0.772, 0.777, 0.767], [0.721, 0.766, 0.784, 0.787, 0.774, 0.739],
        [0.708, 0.759, 0.744, 0.780, 0.774, 0.732]],
    "auc": [
        [0.820], [0.827, 0.851], [0.823, 0.850, 0.849], [0.826, 0.860, 0.863, 0.862],
        [0.815, 0.844, 0.860, 0.861, 0.850], [0.817, 0.859, 0.869, 0.865, 0.859, 0.863],
        [0.818, 0.847, 0.847, 0.865, 0.861, 0.856]],
}


def fmt(metric, v):
    if v is None:
        return "-"
    return f"{100 * v:.2f}" if metric == "accuracy" else f"{v:.3f}"


def paper_fmt(metric, v):
    return f"{v:.2f}" if metric == "accuracy" else f"{v:.3f}"


def grid(title, taus, etas, value):
    print(f"\n**{title}**\n")
    print("| tau \\ eta | " + " | ".join(f"{e:g}" for e in etas) + " |")
    print("|---" * (len(etas) + 1) + "|")
    for i, tau in enumerate(taus):
        print(f"| {tau:g} | " + " | ".join(value(i, j) for j in range(len(etas))) + " |")


def table2(sweep):
    taus, etas = sweep["taus"], sweep["etas"]
    tables = sweep["models"]["lstm"]
    for metric, title in (("accuracy", "balanced accuracy, %"), ("f1", "macro F1"), ("auc", "AUC")):
        grid(f"LSTM, {title}: synthetic corpus", taus, etas,
             lambda i, j: fmt(metric, tables[metric][i][j]))


def paper_table2():
    taus, etas = list(range(7)), list(range(6))
    for metric, title in (("accuracy", "balanced accuracy, %"), ("f1", "macro F1"), ("auc", "AUC")):
        rows = PAPER_TABLE2[metric]
        grid(f"The paper's LSTM, {title}: UE-HRI (another dataset; not comparable cell by cell)",
             taus, etas,
             lambda i, j: paper_fmt(metric, rows[i][j]) if j < len(rows[i]) else "-")


def across_eta(sweep, tau):
    taus, etas = sweep["taus"], sweep["etas"]
    i = taus.index(tau)
    for metric, title in (("accuracy", "balanced accuracy, %"), ("f1", "macro F1"), ("auc", "AUC")):
        print(f"\n**tau = {tau:g} s, {title}**\n")
        print("| model \\ eta | " + " | ".join(f"{e:g}" for e in etas) + " |")
        print("|---" * (len(etas) + 1) + "|")
        for m, tables in sweep["models"].items():
            print(f"| {m} | " + " | ".join(fmt(metric, v) for v in tables[metric][i]) + " |")


def main():
    if len(sys.argv) == 2 and sys.argv[1] == "paper-table2":
        paper_table2()
        return
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    with open(sys.argv[2]) as f:
        sweep = json.load(f)
    if sys.argv[1] == "table2":
        table2(sweep)
    elif sys.argv[1] == "across-eta" and len(sys.argv) == 4:
        across_eta(sweep, float(sys.argv[3]))
    else:
        sys.exit(__doc__)


if __name__ == "__main__":
    main()
