#!/usr/bin/env bash
# Regenerates the results of docs/results.md with `--protocol paper` on the full synthetic corpus:
# the four models at tau 5 / eta 2, the paper's Table 2 (LSTM, tau 0-6 x eta 0-5, 27 cells) and its
# Figure 4 (four models, tau 5, eta 0-5: 24 cells, the 6 LSTM ones shared with Table 2).
# Resumable: each cell is a file in the state folder (train_sed sweep); run it again after a stop
# and it continues where it stopped. A cell file records its settings, the seed count among them,
# so a cell computed with other settings (fewer seeds than asked, say) is recomputed, not reused.
# Two workers, one LibTorch thread each (the machine's 2 cores).
#   bash tools/regenerate_results.sh [--build DIR] [--corpus DIR] [--state DIR] [--out DIR]
#                                    [--seeds-figure4 N] [--seeds-table2 M] [--quick]
#   --seeds-figure4 N  seeds of Figure 4's cells and of the four models at tau 5 / eta 2 (default 5)
#   --seeds-table2 M   seeds of Table 2's cells outside tau 5 (default 1); the LSTM's tau 5 row is
#                      shared by both and gets max(N, M)
#   --quick            a smoke test: 6 short interactions, 1 seed (unless given), 2 cells (LSTM and LR at tau 1 /
#                      eta 0), 2 folds, 2 epochs; corpus, state and out default to a new folder in
#                      /tmp, never to docs/results
# Writes into --out (default docs/results/paper): table2.json, figure4.json, cv_<model>.json (tau 5,
# eta 2), the pictures in img/, and time.json (wall time, seeds, cells computed and reused, commit,
# load averages at the start and end). The Table 2 merge writes the LSTM heat maps and the LSTM-only
# lines across eta per tau; the Figure 4 merge (one tau) writes no heat map and replaces tau 5's
# lines with the four models'. Pictures of earlier runs are removed first.
#
# The default M, estimated from the committed per-cell `seconds` of docs/results/paper/table2.json
# (one seed each, one LibTorch thread, the preset as it was then): the LSTM's tau 5 row 559 s, its
# 21 other cells 1242 s, DNN 270 s, GRU 457 s, LR 456 s (tau 5 rows). That run took 1771 s of wall
# time for 2983 s of cell time on two workers, 1.19 times a perfect split. Figure 4 at N = 5:
# 5 x (559 + 270 + 457 + 456) = 8710 s of cells, 8710 / 2 x 1.19 = 5180 s (86 min); each seed of
# Table 2's other cells adds 1242 / 2 x 1.19 = 740 s (12 min). So with N = 5 no M keeps the run
# within 90 minutes: M = 1, the least a Table 2 needs, gives about 99 min (N = 4, M = 1: about
# 81 min). The estimate does not know the preset's later changes (liblinear, one recurrent bias).
# Measured on 2026-12-21 with N = 5, M = 1 on a shared machine (docs/results/paper/time.json):
# 27,920 s of cells' seconds, 8,996 s of them the 5-seed liblinear row; no N = 5 run fits 90 min.
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
build="$root/build" corpus="" state="" out=""
seeds_figure4="" seeds_table2="" quick=0
usage() { echo "regenerate_results.sh: $1 (see the comment at the top)" >&2; exit 2; }
count() { [[ "$2" =~ ^[1-9][0-9]*$ ]] || usage "$1 '$2': expected a positive whole number"; }
while [ $# -gt 0 ]; do
  case "$1" in
    --build|--corpus|--state|--out|--seeds-figure4|--seeds-table2)
      [ $# -ge 2 ] || usage "$1 needs a value"
      case "$1" in
        --build) build="$2" ;;
        --corpus) corpus="$2" ;;
        --state) state="$2" ;;
        --out) out="$2" ;;
        --seeds-figure4) count "$1" "$2"; seeds_figure4="$2" ;;
        --seeds-table2) count "$1" "$2"; seeds_table2="$2" ;;
      esac
      shift 2 ;;
    --quick) quick=1; shift ;;
    *) usage "unknown argument '$1'" ;;
  esac
done
if [ $quick -eq 1 ]; then
  if [ -z "$corpus" ] || [ -z "$state" ] || [ -z "$out" ]; then
    scratch="$(mktemp -d /tmp/sedmon_regenerate_quick.XXXXXX)"
    corpus="${corpus:-$scratch/corpus}" state="${state:-$scratch/state}" out="${out:-$scratch/out}"
  fi
  synth=(--interactions 6 --duration-scale 0.1 --seed 1 --threads 1)
  table2_taus=1 figure_tau=1 etas=0 cv_eta=0 figure_models=(lr lstm)
  small=(--folds 2 --draws 1 --max-epochs 2)
  seeds_figure4="${seeds_figure4:-1}"
else
  corpus="${corpus:-/tmp/sedmon_full_corpus}" state="${state:-/tmp/sedmon_paper_sweep}"
  out="${out:-$root/docs/results/paper}"
  synth=(--interactions 278 --seed 1)
  table2_taus=0-6 figure_tau=5 etas=0-5 cv_eta=2 figure_models=(lr dnn gru lstm)
  small=()
  seeds_figure4="${seeds_figure4:-5}"
fi
seeds_table2="${seeds_table2:-1}"
train_sed="$build/bin/train_sed"
[ -x "$train_sed" ] || { echo "regenerate_results.sh: no $train_sed (build first: bash tools/test.sh)" >&2; exit 1; }
loadavg() { cut -d' ' -f1-3 /proc/loadavg | tr ' ' ','; }
start=$(date +%s) started_utc=$(date -u +%Y-%m-%dT%H:%M:%SZ) load_start=$(loadavg)
if [ ! -f "$corpus/.complete" ]; then
  rm -rf "$corpus"
  "$train_sed" corpus synth --out "$corpus" "${synth[@]}"
  touch "$corpus/.complete"
fi
mkdir -p "$state" "$out/img"
seeds_shared=$(( seeds_figure4 > seeds_table2 ? seeds_figure4 : seeds_table2 ))
# Table 2's taus other than Figure 4's, in the order of their cost (longest windows first).
other_taus=$(for t in $("$train_sed" sweep --model lstm --tau "$table2_taus" --eta 0 --list-cells |
                        cut -d' ' -f3); do [ "$t" = "$figure_tau" ] || echo "$t"; done | sort -rn | paste -sd,)
has() { local m; for m in "${figure_models[@]}"; do [ "$m" = "$1" ] && return 0; done; return 1; }
common=(--corpus "$corpus" --protocol paper --state "$state" --train-threads 1 "${small[@]}")
# The cells' costs split in two about equal halves (for N = 5, M = 1: 5076 s and 4870 s of cells).
(
  "$train_sed" sweep "${common[@]}" --model lstm --tau "$figure_tau" --eta "$etas" --seeds "$seeds_shared"
  if has gru; then "$train_sed" sweep "${common[@]}" --model gru --tau "$figure_tau" --eta "$etas" --seeds "$seeds_figure4"; fi
) > "$state/worker1.log" 2>&1 &
w1=$!
(
  if [ -n "$other_taus" ]; then "$train_sed" sweep "${common[@]}" --model lstm --tau "$other_taus" --eta "$etas" --seeds "$seeds_table2"; fi
  rest=$(for m in dnn lr; do has $m && echo $m; done | paste -sd,)
  if [ -n "$rest" ]; then "$train_sed" sweep "${common[@]}" --model "$rest" --tau "$figure_tau" --eta "$etas" --seeds "$seeds_figure4"; fi
) > "$state/worker2.log" 2>&1 &
w2=$!
status=0
wait $w1 || status=1
wait $w2 || status=1
if [ $status -ne 0 ]; then
  echo "regenerate_results.sh: a worker failed; its log:" >&2
  tail -n 20 "$state"/worker*.log >&2
  exit 1
fi
rm -f "$out"/img/heatmap_*.png "$out"/img/across_eta_*.png "$out"/img/roc_tau*.png
"$train_sed" sweep --merge --state "$state" --protocol paper --model lstm --tau "$table2_taus" --eta "$etas" \
  --json "$out/table2.json" --plots "$out/img" > "$out/table2.txt"
models_list=$(IFS=,; echo "${figure_models[*]}")
"$train_sed" sweep --merge --state "$state" --protocol paper --model "$models_list" --tau "$figure_tau" --eta "$etas" \
  --json "$out/figure4.json" --plots "$out/img" > "$out/figure4.txt"
for m in "${figure_models[@]}"; do
  cp "$state/cell_${m}_tau${figure_tau}_eta${cv_eta}.json" "$out/cv_${m}_tau${figure_tau}_eta${cv_eta}.json"
done
end=$(date +%s) load_end=$(loadavg)
computed=$(cat "$state"/worker*.log | grep -c '^\[sweep\]   done:' || true)
reused=$(cat "$state"/worker*.log | grep -c '^\[sweep\]   reused' || true)
commit=$(git -C "$root" rev-parse --short HEAD 2>/dev/null || echo unknown)
if [ "$commit" != unknown ] && [ -n "$(git -C "$root" status --porcelain --untracked-files=no)" ]; then
  commit="$commit-dirty"
fi
cat > "$out/time.json" <<JSON
{"wall_seconds": $((end - start)), "started_utc": "$started_utc", "quick": $([ $quick -eq 1 ] && echo true || echo false),
 "seeds_figure4": $seeds_figure4, "seeds_table2": $seeds_table2, "seeds_lstm_tau${figure_tau}": $seeds_shared,
 "cells_computed": $computed, "cells_reused": $reused,
 "load_average": {"minutes": [1, 5, 15], "start": [$load_start], "end": [$load_end]},
 "machine": "$(nproc) cores", "commit": "$commit",
 "note": "each cell's run object (cell files, table2.json and figure4.json) records the commit train_sed was built from"}
JSON
echo "regenerate_results.sh: $computed cells computed, $reused reused in $state, wall $((end - start)) s; results in $out"
