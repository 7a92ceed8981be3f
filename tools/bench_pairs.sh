#!/usr/bin/env bash
# Interleaved before/after figures of `sed_bench --quick --parts a,c` for two builds, for the
# "nothing slower" checks of docs/performance.md. Runs alternate (base, new), then (new, base), so
# that a drift of the machine's load does not favour one side; each build uses its own sed_daemon.
#   bash tools/bench_pairs.sh BASE_BUILD_DIR NEW_BUILD_DIR [PAIRS=12] [OUT=/tmp/sedmon_bench_pairs]
# Prints, per figure, both medians and the median of the pairwise new/base ratios, and writes
# every run's JSON into OUT. Meaningful only on a machine with nothing else running.
# SED_BENCH_PAIRS_ARGS replaces the runs' "--quick --parts a,c" (e.g. "--parts a,c": 5 s of
# saturation instead of 2, and 15 x 300 model calls, for figures closer than --quick's spread;
# "--parts p,c": the session pipeline in process beside the daemon's saturation; "--parts o": the
# observers' cost, each run's median of its own pairs).
set -euo pipefail
base="${1:?base build dir}" new="${2:?new build dir}" pairs="${3:-12}" out="${4:-/tmp/sedmon_bench_pairs}"
# A build folder has its binaries in bin/ (since the tree became a folder per target) or, for a
# build of an older commit, in tools/ and infer/.
bench_of() { if [ -x "$1/bin/sed_bench" ]; then echo "$1/bin/sed_bench"; else echo "$1/tools/sed_bench"; fi; }
daemon_of() { if [ -x "$1/bin/sed_daemon" ]; then echo "$1/bin/sed_daemon"; else echo "$1/infer/sed_daemon"; fi; }
for b in "$base" "$new"; do
  [ -x "$(bench_of "$b")" ] && [ -x "$(daemon_of "$b")" ] ||
    { echo "bench_pairs.sh: $b has no sed_bench or sed_daemon in bin/ (or tools/, infer/): build both targets" >&2; exit 1; }
done
rm -rf "$out"; mkdir -p "$out"
for i in $(seq 1 "$pairs"); do
  if [ $((i % 2)) = 0 ]; then order="new base"; else order="base new"; fi
  for side in $order; do
    if [ "$side" = base ]; then dir="$base"; else dir="$new"; fi
    # shellcheck disable=SC2086  # the arguments are words on purpose
    "$(bench_of "$dir")" ${SED_BENCH_PAIRS_ARGS:---quick --parts a,c} --daemon "$(daemon_of "$dir")" \
      --json "$out/$side.$i.json" > "$out/$side.$i.log" 2>&1 ||
      { echo "bench_pairs.sh: run $side $i failed, see $out/$side.$i.log" >&2; exit 1; }
    echo "pair $i/$pairs $side done, load $(cut -d' ' -f1-3 /proc/loadavg)" >&2
  done
done
/usr/bin/python3 - "$out" "$pairs" <<'PY'
import json, statistics as st, sys
out, pairs = sys.argv[1], int(sys.argv[2])
runs = [{s: json.load(open(f"{out}/{s}.{i}.json")) for s in ("base", "new")} for i in range(1, pairs + 1)]
figures = [("(a) fast path, stateless, us/decision", lambda j: j["model"]["fast_us"], "lower"),
           ("(a) fast path, sliding, us/decision", lambda j: j["model"]["fast_sliding_us"], "lower"),
           ("(c) saturation, decisions per CPU-second", lambda j: j["saturation"]["decisions_per_cpu_s"], "higher"),
           ("(c) saturation, decisions per second", lambda j: j["saturation"]["decisions_per_s"], "higher"),
           ("(p) pipeline, us of CPU per decision", lambda j: j["pipeline"]["us_per_decision"], "lower"),
           ("(p) pipeline, fastest repeat, us", lambda j: j["pipeline"]["us_per_decision_min"], "lower"),
           ("(o) daemon CPU, observers / plain, median", lambda j: j["observers"]["cost"]["median"], "lower")]
print(f"{pairs} interleaved pairs; load at the starts: "
      f"{min(float(r['base']['load_average_start'].split()[0]) for r in runs):.2f} - "
      f"{max(float(r['base']['load_average_start'].split()[0]) for r in runs):.2f}")
print(f"{'figure':44s} {'base median':>12s} {'new median':>12s} {'new/base pairwise median [min, max]':>38s}")
for name, get, better in figures:
    try:  # a figure of a part these runs did not run is left out
        [get(r[s]) for r in runs for s in ("base", "new")]
    except KeyError:
        continue
    b = [get(r["base"]) for r in runs]
    n = [get(r["new"]) for r in runs]
    ratio = [x / y for x, y in zip(n, b)]
    print(f"{name:44s} {st.median(b):12.2f} {st.median(n):12.2f} "
          f"{st.median(ratio):10.3f} [{min(ratio):.3f}, {max(ratio):.3f}] ({better} is better)")
PY
