#!/bin/sh
# Soak test (issue 7): N sessions streaming at real rate for M minutes against a real sed_daemon,
# a new session per robot every --round-s seconds (so the daemon opens and closes N sessions per
# round while N stay open). Checks, exit 1 when one fails:
#   - every closed block gave exactly one decision, counted on both sides: the robots' received
#     decisions against the daemon's Goodbye.decisions_sent per robot, and against its /metrics
#     (decisions, sessions) in total;
#   - the daemon's RSS (/proc/PID/status VmRSS) after the warm-up grows by at most
#     --rss-tolerance-mb over its value at the end of the warm-up;
#   - its open fds (/proc/PID/fd) with no session open (between rounds) grow by at most
#     --fd-tolerance, and never exceed that count + N.
# The samples (every --sample-s) go to stdout as they are taken, the figures to --json.
# Usage: tools/soak.sh [--minutes 10] [--sessions 1000] [--round-s 120] [--sample-s 10]
#                      [--warmup-s 60] [--rss-tolerance-mb 20] [--fd-tolerance 2]
#                      [--json FILE] [--build DIR]
set -eu

minutes=10 sessions=1000 round_s=120 sample_s=10 warmup_s=60 rss_tol=20 fd_tol=2
json=soak.json
build=${SED_BUILD_DIR:-$(dirname "$0")/../build}
while [ $# -gt 0 ]; do
  case $1 in
    --minutes) minutes=$2; shift 2 ;;
    --sessions) sessions=$2; shift 2 ;;
    --round-s) round_s=$2; shift 2 ;;
    --sample-s) sample_s=$2; shift 2 ;;
    --warmup-s) warmup_s=$2; shift 2 ;;
    --rss-tolerance-mb) rss_tol=$2; shift 2 ;;
    --fd-tolerance) fd_tol=$2; shift 2 ;;
    --json) json=$2; shift 2 ;;
    --build) build=$2; shift 2 ;;
    -h|--help) sed -n '2,17p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "soak.sh: error: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done

bench=$build/bin/sed_bench
if [ ! -x "$bench" ]; then
  echo "soak.sh: error: $bench not found: build first (ninja -C $build sed_bench sed_daemon)" >&2
  exit 2
fi
# The random LSTM of sed_bench (tau 5: 11 blocks a window, the paper's sizes), one daemon I/O
# thread as deployed, two bench I/O threads.
exec "$bench" --parts soak --kind lstm --tau 5 --soak-minutes "$minutes" \
  --soak-sessions "$sessions" --soak-round-s "$round_s" --soak-sample-s "$sample_s" \
  --soak-warmup-s "$warmup_s" --soak-rss-tolerance-mb "$rss_tol" --soak-fd-tolerance "$fd_tol" \
  --json "$json"
