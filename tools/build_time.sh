#!/usr/bin/env bash
# Cold Release build time of one commit, for the build-time figures of docs/performance.md: clones
# the commit into a temporary folder, configures it with Ninja and builds everything with -j JOBS,
# then prints (and with --json writes) the wall time, the CPU seconds of the whole build (user +
# system, children included), the number of steps, the load average at the start and the slowest
# steps (.ninja_log). Meaningful only with nothing else running: the figure is the machine's too.
#   bash tools/build_time.sh [--commit REV] [--jobs N] [--json F] [--keep]
# Exit status: 0, 1 when the build fails, 2 for a usage error.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
commit=HEAD jobs="$(nproc)" json="" keep=0
while [ "$#" -gt 0 ]; do
  case "$1" in
    --commit) commit="${2:?--commit needs a revision}"; shift 2 ;;
    --jobs) jobs="${2:?--jobs needs a number}"; shift 2 ;;
    --json) json="${2:?--json needs a file}"; shift 2 ;;
    --keep) keep=1; shift ;;
    -h | --help) sed -n '2,8p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "build_time.sh: error: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
rev="$(git -C "$root" rev-parse --short "$commit")" ||
  { echo "build_time.sh: error: '$commit' is not a commit of $root" >&2; exit 2; }
work="$(mktemp -d /tmp/sedmon_build_time.XXXXXX)"
if [ "$keep" = 0 ]; then trap 'rm -rf "$work"' EXIT; fi
git clone -q "$root" "$work/src"
git -C "$work/src" checkout -q "$rev"
cmake -S "$work/src" -B "$work/build" -G Ninja -DCMAKE_BUILD_TYPE=Release >"$work/configure.log"
load="$(cut -d' ' -f1-3 /proc/loadavg)"
start="$(date +%s.%N)"
if ! /usr/bin/time -f '%U %S' -o "$work/cpu" ninja -C "$work/build" -j "$jobs" >"$work/build.log" 2>&1; then
  echo "build_time.sh: the build of $rev failed; see $work/build.log" >&2
  trap - EXIT
  exit 1
fi
end="$(date +%s.%N)"
/usr/bin/python3 - "$work" "$rev" "$jobs" "$start" "$end" "$load" "$json" <<'PY'
import json, sys
work, rev, jobs, start, end, load, out = sys.argv[1:]
user, system = (float(x) for x in open(f"{work}/cpu").read().split()[-2:])
steps = []
for line in open(f"{work}/build/.ninja_log").read().splitlines()[1:]:
    b, e, _, target, _ = line.split("\t")
    steps.append(((int(e) - int(b)) / 1000.0, target))
steps.sort(reverse=True)
r = {"commit": rev, "jobs": int(jobs), "wall_s": round(float(end) - float(start), 1),
     "cpu_s": round(user + system, 1), "user_s": user, "system_s": system, "steps": len(steps),
     "load_average_start": load,
     "slowest_steps": [{"seconds": s, "target": t} for s, t in steps[:15]]}
print(f"{rev}: {r['wall_s']} s wall, {r['cpu_s']} CPU-s (user {user:.0f}, system {system:.0f}), "
      f"{r['steps']} steps, -j{jobs}, load at start {load}")
for s, t in steps[:10]:
    print(f"  {s:6.1f} s  {t}")
if out:
    with open(out, "w") as f:
        json.dump(r, f, indent=1)
        f.write("\n")
PY
