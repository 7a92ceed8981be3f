#!/usr/bin/env bash
# Several sed_daemon processes behind HAProxy on loopback (docs/deployment.md): HAProxy in TCP
# mode, leastconn, health checks on the daemons' /healthz, PROXY v2 to them
# (tools/haproxy/sedmon.cfg); robots are a sed_bench fleet (--parts s) with a reconnect policy.
# Three runs, each of --robots robots streaming --seconds at the real rate:
#   kill:    through HAProxy; one daemon is SIGKILLed a third of the way in. Its robots reconnect
#            (through HAProxy, to the others); reported: how many, and the time from the loss to
#            their first decision again (bounded by tau + 0.5 s block + lateness + the backoff);
#            robots on the surviving daemons must miss no decision.
#   latency: half the robots through HAProxy, half straight to one daemon, at once: the latency
#            HAProxy adds, p50 and p99, as a ratio to direct.
#   rolling: through HAProxy; a new model file is put in place and each daemon gets SIGHUP in
#            turn, each reload checked on its /metrics: no robot may see an error or lose its
#            connection.
# Exit 1 when a check fails: a robot that failed, decisions missing on survivors, no reconnect
# after the kill, a reconnected robot without a decision again, an error or a reconnect in the
# rolling update, a reload that did not take.
# Usage: tools/scaleout.sh [--daemons 3] [--robots 300] [--seconds 30] [--tau 5] [--json FILE]
#                          [--short] [--build DIR]
#   --short: 2 daemons, 20 robots, 12 s, tau 1 (the suite's version; counts, not timings).
set -euo pipefail

daemons=3 robots=300 seconds=30 tau=5 json=""
root=$(cd "$(dirname "$0")/.." && pwd)
build=${SED_BUILD_DIR:-$root/build}
while [ $# -gt 0 ]; do
  case $1 in
    --daemons) daemons=$2; shift 2 ;;
    --robots) robots=$2; shift 2 ;;
    --seconds) seconds=$2; shift 2 ;;
    --tau) tau=$2; shift 2 ;;
    --json) json=$2; shift 2 ;;
    --short) daemons=2 robots=20 seconds=12 tau=1; shift ;;
    --build) build=$2; shift 2 ;;
    -h|--help) sed -n '2,22p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "scaleout.sh: error: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
if [ "$daemons" -lt 2 ]; then
  echo "scaleout.sh: error: --daemons $daemons: one must survive the kill (2 or more)" >&2
  exit 2
fi
bench=$build/bin/sed_bench
daemon=$build/bin/sed_daemon
for b in "$bench" "$daemon"; do
  if [ ! -x "$b" ]; then
    echo "scaleout.sh: error: $b not found: build first (cmake --build $build)" >&2
    exit 2
  fi
done
if ! command -v haproxy > /dev/null; then
  echo "scaleout.sh: error: haproxy not found (Debian package haproxy; tools/setup.sh installs it)" >&2
  exit 2
fi
py=/usr/bin/python3
work=$(mktemp -d "${TMPDIR:-/tmp}/sed_scaleout.XXXXXX")
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill "$p" 2> /dev/null || true; done
  wait 2> /dev/null || true
  if [ "${keep_work:-0}" = 1 ]; then
    echo "scaleout.sh: logs kept in $work" >&2
  else
    rm -rf "$work"
  fi
}
trap cleanup EXIT
log() { printf '\n== %s\n' "$*"; }
fail() {
  echo "scaleout.sh: FAILED: $*" >&2
  keep_work=1
  exit 1
}
free_port() { "$py" -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'; }

log "models: two random ones of the same window (tau $tau s), to serve and then to roll out"
"$bench" --write-model "$work/model_a.pt" --kind lstm --tau "$tau"
"$bench" --write-model "$work/model_b.pt" --kind lr --tau "$tau"
cp "$work/model_a.pt" "$work/model.pt"

# Daemon k listens on port[k] and http[k]; ready when it says so on --ready-fd.
declare -a port http dpid
start_daemon() {
  local k=$1 listen=${2:-127.0.0.1:0} http_listen=${3:-127.0.0.1:0}
  local fifo="$work/ready$k"
  rm -f "$fifo"
  mkfifo "$fifo"
  "$daemon" --model "$work/model.pt" --listen "$listen" --http "$http_listen" \
    --proxy-protocol-from 127.0.0.1/32 --max-sessions 8192 --max-sessions-per-peer 8192 \
    --ready-fd 3 3> "$fifo" 2>> "$work/daemon$k.log" &
  dpid[$k]=$!
  pids+=("${dpid[$k]}")
  local ready
  if ! ready=$(timeout 60 cat "$fifo") || [[ "$ready" != READY=1* ]]; then
    cat "$work/daemon$k.log" >&2
    fail "daemon $k did not become ready"
  fi
  port[$k]=$(sed -n 's/^PORT=//p' <<< "$ready")
  http[$k]=$(sed -n 's/^HTTP_PORT=//p' <<< "$ready")
  rm -f "$fifo"
}
log "$daemons daemons on loopback (--proxy-protocol-from 127.0.0.1/32, --http for the health checks)"
for ((k = 1; k <= daemons; k++)); do
  start_daemon "$k"
  echo "daemon $k: pid ${dpid[$k]}, port ${port[$k]}, http ${http[$k]}"
done

lb_port=$(free_port)
stats_port=$(free_port)
cfg="$work/haproxy.cfg"
cp "$root/tools/haproxy/sedmon.cfg" "$cfg"
for ((k = 1; k <= daemons; k++)); do
  echo "  server d$k 127.0.0.1:${port[$k]} check port ${http[$k]}" >> "$cfg"
done
# HAProxy needs two fds per connection and stops at start when it cannot raise its limit to that.
fd_limit=$(ulimit -Hn)
[ "$fd_limit" = unlimited ] && fd_limit=1048576
maxconn=$(((fd_limit - 100) / 2))
[ "$maxconn" -gt 8000 ] && maxconn=8000
if [ "$maxconn" -lt "$robots" ]; then
  fail "ulimit -Hn $fd_limit allows HAProxy $maxconn connections, fewer than --robots $robots"
fi
export SED_LB_BIND="127.0.0.1:$lb_port" SED_LB_STATS_BIND="127.0.0.1:$stats_port" SED_LB_MAXCONN=$maxconn
haproxy -c -q -f "$cfg" || fail "haproxy rejected $cfg"
log "HAProxy on 127.0.0.1:$lb_port (statistics on http://127.0.0.1:$stats_port/stats)"
haproxy -db -f "$cfg" > "$work/haproxy.log" 2>&1 &
lb_pid=$!
pids+=("$lb_pid")

# From HAProxy's statistics (CSV): `up` the daemons it counts as UP, `sessions` the robots'
# connections it holds to them.
lb_stat() {
  "$py" - "$stats_port" "$1" << 'EOF'
import csv, io, sys, urllib.request
try:
    text = urllib.request.urlopen("http://127.0.0.1:%s/stats;csv" % sys.argv[1], timeout=2).read().decode()
except OSError:
    print(0)
    sys.exit(0)
rows = [r for r in csv.DictReader(io.StringIO(text.lstrip("# "))) if r["pxname"] == "daemons"]
if sys.argv[2] == "up":
    print(sum(1 for r in rows if r["svname"] != "BACKEND" and r["status"] == "UP"))
else:
    print(sum(int(r["scur"] or 0) for r in rows if r["svname"] == "BACKEND"))
EOF
}
up_count() { lb_stat up; }
# Waits until all the fleet's robots are connected through HAProxy (sed_bench loads its model and
# connects them in batches first), so that what follows falls while they stream.
wait_sessions() {
  for _ in $(seq 1200); do
    [ "$(lb_stat sessions)" -ge "$robots" ] && return 0
    sleep 0.1
  done
  fail "HAProxy held $(lb_stat sessions) robot connections, not $robots, within 120 s"
}
wait_up() {
  local want=$1
  for _ in $(seq 100); do
    [ "$(up_count)" -ge "$want" ] && return 0
    kill -0 "$lb_pid" 2> /dev/null || { cat "$work/haproxy.log" >&2; fail "HAProxy exited"; }
    sleep 0.1
  done
  fail "HAProxy saw $(up_count) daemons up, not $want, within 10 s"
}
wait_up "$daemons"
echo "HAProxy: $daemons daemons up"

field() { "$py" -c 'import json,sys; d=json.load(open(sys.argv[1]))["scaleout"]; print(eval(sys.argv[2], {}, d))' "$@"; }
run_fleet() {  # name connect
  "$bench" --parts s --model "$work/model_a.pt" --connect "$2" --robots "$robots" \
    --seconds "$seconds" --reconnect-attempts 20 --json "$work/$1.json" > "$work/$1.txt" 2>&1
}

log "kill: $robots robots through HAProxy for $seconds s; daemon 1 gets SIGKILL a third of the way in"
run_fleet kill "lb=127.0.0.1:$lb_port" &
fleet=$!
wait_sessions
sleep "$("$py" -c "print($seconds / 3)")"
kill -KILL "${dpid[1]}"
wait "${dpid[1]}" 2> /dev/null || true
echo "daemon 1 (pid ${dpid[1]}) killed"
wait "$fleet" || true
cat "$work/kill.txt"
[ -f "$work/kill.json" ] || fail "the kill run wrote no report"
[ "$(field "$work/kill.json" failed_robots)" = 0 ] || fail "robots failed in the kill run"
[ "$(field "$work/kill.json" survivor_decisions_missing)" = 0 ] ||
  fail "robots on the surviving daemons missed decisions"
[ "$(field "$work/kill.json" 'reconnected_robots > 0')" = True ] || fail "no robot reconnected after the kill"
[ "$(field "$work/kill.json" 'gap_count == reconnects')" = True ] ||
  fail "a reconnected robot got no decision again"

log "daemon 1 again, on its ports"
start_daemon 1 "127.0.0.1:${port[1]}" "127.0.0.1:${http[1]}"
wait_up "$daemons"

log "latency: $robots robots, half through HAProxy, half straight to daemon 2, at once"
run_fleet latency "lb=127.0.0.1:$lb_port,direct=127.0.0.1:${port[2]}" || true
cat "$work/latency.txt"
[ "$(field "$work/latency.json" failed_robots)" = 0 ] || fail "robots failed in the latency run"
[ "$(field "$work/latency.json" reconnects)" = 0 ] || fail "robots reconnected in the latency run"

log "rolling update: $robots robots through HAProxy; a new model, then SIGHUP to each daemon in turn"
run_fleet rolling "lb=127.0.0.1:$lb_port" &
fleet=$!
wait_sessions
sleep "$("$py" -c "print($seconds / 4)")"
cp "$work/model_b.pt" "$work/model.pt.new"
mv "$work/model.pt.new" "$work/model.pt"  # one rename: a daemon reads the old file or the new
reloads_ok() {
  "$py" -c '
import sys, urllib.request
text = urllib.request.urlopen("http://127.0.0.1:%s/metrics" % sys.argv[1], timeout=2).read().decode()
print(sum(float(l.split()[-1]) for l in text.splitlines() if l.startswith("sedmon_model_reloads_total{result=\"ok\"}")))
' "$1"
}
for ((k = 1; k <= daemons; k++)); do
  kill -HUP "${dpid[$k]}"
  for _ in $(seq 100); do
    [ "$(reloads_ok "${http[$k]}")" != 0 ] && break
    sleep 0.1
  done
  [ "$(reloads_ok "${http[$k]}")" != 0 ] || fail "daemon $k did not reload the new model"
  echo "daemon $k reloaded"
  sleep 1
done
wait "$fleet" || true
cat "$work/rolling.txt"
[ "$(field "$work/rolling.json" failed_robots)" = 0 ] || fail "robots failed in the rolling update"
[ "$(field "$work/rolling.json" errors)" = 0 ] || fail "robots saw errors in the rolling update"
[ "$(field "$work/rolling.json" reconnects)" = 0 ] || fail "robots lost connections in the rolling update"

lateness=$(grep -o 'lateness_s=[0-9.]*' "$work/daemon2.log" | head -1 | cut -d= -f2)
"$py" - "$work" "$daemons" "$robots" "$seconds" "$tau" "${lateness:-0.5}" "$json" << 'EOF'
import json, sys
work, daemons, robots, seconds, tau, lateness, out = sys.argv[1:8]
runs = {n: json.load(open("%s/%s.json" % (work, n)))["scaleout"] for n in ("kill", "latency", "rolling")}
k, l, r = runs["kill"], runs["latency"], runs["rolling"]
t = {x["name"]: x for x in l["by_target"]}
bound_s = float(tau) + 0.5 + float(lateness)
summary = {
    "daemons": int(daemons), "robots": int(robots), "seconds": float(seconds), "tau": float(tau),
    "kill": {"reconnected_robots": k["reconnected_robots"], "survivor_robots": k["survivor_robots"],
             "survivor_decisions_missing": k["survivor_decisions_missing"],
             "first_decision_again_ms": {"p50": k["gap_p50_ms"], "p99": k["gap_p99_ms"], "max": k["gap_max_ms"]},
             "window_refill_s": bound_s, "failed_robots": k["failed_robots"]},
    "latency": {"lb_p50_us": t["lb"]["p50_us"], "lb_p99_us": t["lb"]["p99_us"],
                "direct_p50_us": t["direct"]["p50_us"], "direct_p99_us": t["direct"]["p99_us"],
                "p50_ratio": t["lb"]["p50_us"] / max(1.0, t["direct"]["p50_us"]),
                "p99_ratio": t["lb"]["p99_us"] / max(1.0, t["direct"]["p99_us"])},
    "rolling": {"errors": r["errors"], "reconnects": r["reconnects"], "failed_robots": r["failed_robots"],
                "decisions": r["decisions"]},
    "runs": runs,
}
print("\nscale-out: %s daemons behind HAProxy, %s robots, %s s per run, tau %s s" % (daemons, robots, seconds, tau))
print("  kill:    %d robots reconnected, first decision again p50 %.0f ms, p99 %.0f ms, max %.0f ms "
      "(window refill tau + 0.5 + lateness = %.1f s, + backoff); %d survivors missed %d decisions"
      % (k["reconnected_robots"], k["gap_p50_ms"], k["gap_p99_ms"], k["gap_max_ms"], bound_s,
         k["survivor_robots"], k["survivor_decisions_missing"]))
print("  latency: HAProxy p50 %.0f us, p99 %.0f us; direct p50 %.0f us, p99 %.0f us; ratio p50 %.2f, p99 %.2f"
      % (t["lb"]["p50_us"], t["lb"]["p99_us"], t["direct"]["p50_us"], t["direct"]["p99_us"],
         summary["latency"]["p50_ratio"], summary["latency"]["p99_ratio"]))
print("  rolling: %d errors, %d reconnects, %d decisions" % (r["errors"], r["reconnects"], r["decisions"]))
if out:
    with open(out, "w") as f:
        json.dump(summary, f, indent=2)
        f.write("\n")
EOF
log "scale-out checks passed"
