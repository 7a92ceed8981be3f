#!/usr/bin/env bash
# The main job, end to end on the built-in synthetic corpus: installs what is missing, builds,
# generates the full-size synthetic corpus, checks it, cross-validates the paper's LSTM (tau 5 s,
# eta 2 s), exports it (fitted without the replayed interaction) with Platt calibration, starts
# sed_daemon on loopback, replays that held-out interaction through it in real time with live
# decisions, the summary and the base rate, and stops the daemon.
# Output goes to out/demo/ (SED_DEMO_OUT). Stages whose output is already there are skipped, so a
# second run only replays.
#
# Environment: SED_DEMO_INTERACTIONS (278), SED_DEMO_INTERACTION (the replayed one), SED_DEMO_PORT
# (7450), SED_DEMO_SPEED (1 = real time), SED_DEMO_BATCH (mini-batch size, 256 to be quick; the paper
# gives none, our default is 32, and whether the two give the same figures is not measured),
# SED_DEMO_FRESH=1 to redo every stage. The demo runs our schedule (--protocol sedmon); the paper's
# reading is tools/regenerate_results.sh.
# Usage: bash tools/demo.sh [--help]; it takes no other argument (exit 2 for one).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
case "${1:-}" in
  "") ;;
  -h | --help) sed -n '2,15p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
  *) echo "demo.sh: error: unknown argument '$1' (see --help)" >&2; exit 2 ;;
esac
bash "$root/tools/setup.sh"
build_dir="${SED_BUILD_DIR:-$root/build}"
out="${SED_DEMO_OUT:-$root/out/demo}"
train_sed="$build_dir/bin/train_sed"
sed_daemon="$build_dir/bin/sed_daemon"
sed_replay="$build_dir/bin/sed_replay"
port="${SED_DEMO_PORT:-7450}"
interaction="${SED_DEMO_INTERACTION:-u0035}"
batch="${SED_DEMO_BATCH:-256}"
if [ "${SED_DEMO_FRESH:-0}" = 1 ]; then rm -rf "$out"; fi
mkdir -p "$out"

step() { printf '\n== %s\n' "$*" >&2; }
start_s=$SECONDS

step "runtime"
"$train_sed" info

corpus="$out/corpus"
if [ ! -f "$corpus/.complete" ]; then
  step "synthetic corpus shaped like UE-HRI (${SED_DEMO_INTERACTIONS:-278} interactions, about 15 s)"
  rm -rf "$corpus"
  "$train_sed" corpus synth --out "$corpus" --interactions "${SED_DEMO_INTERACTIONS:-278}" --seed 1
  touch "$corpus/.complete"
else
  step "synthetic corpus already in $corpus"
fi

step "corpus check"
"$train_sed" corpus check --corpus "$corpus" --json "$out/corpus_check.json"

if [ ! -f "$out/cv_lstm.json" ] || [ ! -f "$out/cv_lstm.txt" ]; then
  step "3-fold cross-validation of the LSTM, tau 5 s, eta 2 s (about 10 minutes here)"
  "$train_sed" cv --corpus "$corpus" --model lstm --tau 5 --eta 2 --batch-size "$batch" \
    --json "$out/cv_lstm.json.tmp" --predictions "$out/cv_lstm_predictions.csv" \
    --plots "$out/cv_lstm" | tee "$out/cv_lstm.txt"
  mv "$out/cv_lstm.json.tmp" "$out/cv_lstm.json"
else
  step "cross-validation of the LSTM, tau 5 s, eta 2 s: done before, its report ($out/cv_lstm.txt)"
  cat "$out/cv_lstm.txt"
fi

# The served model never saw the replayed interaction: its agreement is a held-out figure.
model="$out/lstm_tau5_eta2_without_$interaction.pt"
# A model exported before robots sent raw tool values has no input mapping: the daemon refuses it.
if [ -f "$model" ] && ! /usr/bin/python3 -c 'import json, sys, zipfile
z = zipfile.ZipFile(sys.argv[1])
sys.exit(0 if "input" in json.loads(z.read([n for n in z.namelist() if n.endswith("extra/metadata.json")][0])) else 1)' "$model"; then
  step "model in $model predates the raw-value contract: fitting it again"
  rm -f "$model"
fi
if [ ! -f "$model" ]; then
  step "fit on every interaction but $interaction and export $model (Platt calibration on the validation split)"
  "$train_sed" fit --corpus "$corpus" --exclude "$interaction" --model lstm --tau 5 --eta 2 \
    --batch-size "$batch" --out "$model"
else
  step "model already in $model"
fi

step "offline decisions for $interaction (train_sed predict), with the timeline picture"
"$train_sed" predict --model "$model" --corpus "$corpus" --interaction "$interaction" \
  --out "$out/predict_$interaction.csv" --plot "$out/timeline_$interaction.png"

step "sed_daemon on 127.0.0.1:$port"
# Ready when it says so on a pipe (--ready-fd: READY=1, PORT=..., then the pipe closes), not when
# a line appears in its log.
ready_fifo="$out/daemon.ready"
rm -f "$ready_fifo"
mkfifo "$ready_fifo"
"$sed_daemon" --model "$model" --listen "127.0.0.1:$port" --ready-fd 3 3> "$ready_fifo" 2> "$out/daemon.log" &
daemon_pid=$!
trap 'kill "$daemon_pid" 2>/dev/null || true' EXIT
if ! ready=$(timeout 60 cat "$ready_fifo") || [[ "$ready" != READY=1* ]]; then
  cat "$out/daemon.log" >&2
  exit 1
fi
rm -f "$ready_fifo"

step "replay of $interaction, which the model did not train on, through the daemon (speed ${SED_DEMO_SPEED:-1}): live decisions beside both annotators"
"$sed_replay" --corpus "$corpus" --interaction "$interaction" --speed "${SED_DEMO_SPEED:-1}" \
  --connect "127.0.0.1:$port" --out "$out/replay_$interaction.csv"

step "online equals offline: the daemon's decisions against train_sed predict's"
awk -F, 'NR == FNR { if (FNR > 1) { p[$2] = $5; n_off++ } next }
  FNR > 1 { n++; if (!($1 in p)) { miss++; next } d = $3 - p[$1]; if (d < 0) d = -d; if (d > m) m = d }
  END { printf "%d online decisions, %d offline, %d without an offline twin, max |dp| %.2g\n", n, n_off, miss, m
        exit (n == n_off && miss == 0 && m <= 1e-5) ? 0 : 1 }' \
  "$out/predict_$interaction.csv" "$out/replay_$interaction.csv"

step "clean stop (SIGTERM)"
kill -TERM "$daemon_pid"
wait "$daemon_pid"
trap - EXIT
tail -n 2 "$out/daemon.log" >&2

step "done in $((SECONDS - start_s)) s; outputs in $out"
