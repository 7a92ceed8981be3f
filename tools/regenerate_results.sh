#!/usr/bin/env bash
# Regenerates the results of docs/results.md with `--protocol paper` on the full synthetic corpus:
# the four models at tau 5 / eta 2, the paper's Table 2 (LSTM, tau 0-6 x eta 0-5, 27 cells) and its
# Figure 4 (four models, tau 5, eta 0-5: 24 cells, the 6 LSTM ones shared with Table 2).
# Resumable: each cell is a file in the state folder (train_sed sweep); run it again after a stop
# and it continues where it stopped. Two workers, one LibTorch thread each (the machine's 2 cores).
#   bash tools/regenerate_results.sh [--build DIR] [--corpus DIR] [--state DIR] [--out DIR]
# Writes into --out (default docs/results/paper): table2.json, figure4.json, cv_<model>.json (tau 5,
# eta 2), the pictures in img/, and time.json (wall time of this run, cells computed and reused).
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="$root/build" corpus=/tmp/sedmon_full_corpus state=/tmp/sedmon_paper_sweep out="$root/docs/results/paper"
while [ $# -gt 0 ]; do
  case "$1" in
    --build) build="$2"; shift 2 ;;
    --corpus) corpus="$2"; shift 2 ;;
    --state) state="$2"; shift 2 ;;
    --out) out="$2"; shift 2 ;;
    *) echo "regenerate_results.sh: unknown argument '$1' (see the comment at the top)" >&2; exit 2 ;;
  esac
done
train_sed="$build/bin/train_sed"
[ -x "$train_sed" ] || { echo "regenerate_results.sh: no $train_sed (build first: bash tools/test.sh)" >&2; exit 1; }
start=$(date +%s)
if [ ! -f "$corpus/.complete" ]; then
  rm -rf "$corpus"
  "$train_sed" corpus synth --out "$corpus" --interactions 278 --seed 1
  touch "$corpus/.complete"
fi
mkdir -p "$state" "$out/img"
before=$(find "$state" -maxdepth 1 -name 'cell_*.json' | wc -l)
common=(--corpus "$corpus" --protocol paper --state "$state" --train-threads 1)
# The cells' costs (window length x cells) split in two about equal halves.
( "$train_sed" sweep "${common[@]}" --model lstm --tau 6,4,3,2,1,0 --eta 0-5 ) > "$state/worker1.log" 2>&1 &
w1=$!
( "$train_sed" sweep "${common[@]}" --model lstm --tau 5 --eta 0-5 &&
  "$train_sed" sweep "${common[@]}" --model gru,dnn,lr --tau 5 --eta 0-5 ) > "$state/worker2.log" 2>&1 &
w2=$!
status=0
wait $w1 || status=1
wait $w2 || status=1
if [ $status -ne 0 ]; then
  echo "regenerate_results.sh: a worker failed; its log:" >&2
  tail -n 20 "$state"/worker*.log >&2
  exit 1
fi
"$train_sed" sweep --merge --state "$state" --protocol paper --model lstm --tau 0-6 --eta 0-5 \
  --json "$out/table2.json" --plots "$out/img" > "$out/table2.txt"
"$train_sed" sweep --merge --state "$state" --protocol paper --model lr,dnn,gru,lstm --tau 5 --eta 0-5 \
  --json "$out/figure4.json" --plots "$out/img" > "$out/figure4.txt"
for m in lr dnn gru lstm; do cp "$state/cell_${m}_tau5_eta2.json" "$out/cv_${m}_tau5_eta2.json"; done
end=$(date +%s)
after=$(find "$state" -maxdepth 1 -name 'cell_*.json' | wc -l)
cat > "$out/time.json" <<JSON
{"wall_seconds": $((end - start)), "cells": $after, "cell_files_before_this_run": $before,
 "machine": "$(nproc) cores", "date": "$(date -u +%Y-%m-%dT%H:%MZ)", "git": "$(git -C "$root" rev-parse --short HEAD)"}
JSON
echo "regenerate_results.sh: $after cells in $state, wall $((end - start)) s; results in $out"
