#!/usr/bin/env bash
# Manual check of the package under a real systemd (not in the suite: a Debian root to bootstrap, a
# few hundred MB of packages, minutes): installs the .deb with apt in a Debian 12 root, boots it
# with systemd-nspawn, and there drives sed-daemon.service with systemctl: start without a model
# (fails, exit 1), start with one (Type=notify: active only after READY=1), a replay, reload,
# the TorchScript scorer under the unit's hardening, stop; then `systemd-analyze security`.
# What it printed here is in docs/deployment.md, "One box with systemd".
#
# Usage (as root): tools/packaging/nspawn_check.sh build/sedmon_<version>_amd64.deb [ROOT]
#   ROOT (default /var/tmp/sedmon-nspawn): a Debian 12 root; debootstrap'd when absent. The
#   report is ROOT/root/sedmon-check.out, also printed at the end.
set -euo pipefail

if [ "${1:-}" = "--help" ] || [ $# -lt 1 ] || [ $# -gt 2 ]; then
  sed -n '2,13p' "$0" | sed 's/^# \{0,1\}//'
  [ "${1:-}" = "--help" ] && exit 0 || exit 2
fi
deb="$(realpath "$1")"
root="${2:-/var/tmp/sedmon-nspawn}"
log() { printf '[nspawn_check] %s\n' "$*" >&2; }

if [ ! -x "$root/usr/bin/systemctl" ]; then
  log "debootstrap of bookworm into $root"
  debootstrap --variant=minbase --include=systemd,systemd-sysv,dbus bookworm "$root" \
    http://deb.debian.org/debian
fi
# Without a systemd on the host (here PID 1 is not systemd) nspawn must neither register with
# machined nor make a scope unit; a pure cgroup v2 hierarchy is what lets the container's
# systemd boot on a host that mounts a hybrid one.
nspawn=(systemd-nspawn -q -D "$root" --register=no --keep-unit --resolv-conf=copy-host)
export SYSTEMD_NSPAWN_UNIFIED_HIERARCHY=1

log "apt-get install $(basename "$deb") in the container"
# Not in /tmp: nspawn mounts a fresh tmpfs there.
cp "$deb" "$root/root/"
"${nspawn[@]}" sh -c "apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q \
  --reinstall --no-install-recommends /root/$(basename "$deb")" >"$root/root/sedmon-install.log" 2>&1 ||
  { tail -20 "$root/root/sedmon-install.log"; exit 1; }

# The check runs inside the booted container as a unit of its own, then powers it off.
cat >"$root/usr/local/sbin/sedmon-check" <<'EOF'
#!/bin/bash
exec >/root/sedmon-check.out 2>&1
step() { printf '\n== %s\n' "$*"; }
show() { systemctl show -p ActiveState,SubState,Result,ExecMainStatus,MainPID,StatusText sed-daemon | tr '\n' ' '; echo; }
step "installed; enabled? $(systemctl is-enabled sed-daemon); user: $(id sedmon)"
step "start without a model"
rm -f /var/lib/sedmon/model/model.pt  # from an earlier run
systemctl start sed-daemon; echo "systemctl start: exit $?"; sleep 1; show
journalctl -u sed-daemon --no-pager -o cat | grep -v '^$' | tail -3
systemctl stop sed-daemon; systemctl reset-failed sed-daemon
step "a model in /var/lib/sedmon/model (a tiny LSTM from the packaged train_sed)"
train_sed corpus synth --out /tmp/corpus --interactions 4 --seed 3 --duration-scale 0.1 >/dev/null
train_sed fit --corpus /tmp/corpus --model lstm --max-epochs 2 --hidden1 8 --hidden2 2 --tau 2 \
  --eta 1 --calibration temperature --threads 1 --out /var/lib/sedmon/model/model.pt 2>&1 | tail -1
chmod 644 /var/lib/sedmon/model/model.pt
for scorer in auto torchscript; do
  step "scorer = $scorer: start, replay, reload, replay"
  sed -i "s/^#\{0,1\} \{0,1\}scorer = .*/scorer = \"$scorer\"/" /etc/sedmon/sed-daemon.conf
  systemctl start sed-daemon; echo "systemctl start: exit $?"; show
  sed_replay --corpus /tmp/corpus --interaction u0001 --speed max --connect 127.0.0.1:7450 --quiet | grep summary: | head -2
  systemctl reload sed-daemon; echo "systemctl reload: exit $?"; sleep 1; show
  sed_replay --corpus /tmp/corpus --interaction u0002 --speed max --connect 127.0.0.1:7450 --quiet | grep summary: | head -1
  systemctl stop sed-daemon; echo "systemctl stop: exit $?"; show
done
step "the daemon's log"
journalctl -u sed-daemon --no-pager -o short-monotonic | grep -v 'event=connection\|event=hello' | tail -40
step "systemd-analyze security sed-daemon"
systemd-analyze security --no-pager sed-daemon | grep -v "✓"
step done
systemctl poweroff
EOF
chmod 755 "$root/usr/local/sbin/sedmon-check"
cat >"$root/etc/systemd/system/sedmon-check.service" <<'EOF'
[Unit]
Description=sedmon package check (tools/packaging/nspawn_check.sh)
After=multi-user.target
[Service]
Type=oneshot
ExecStart=/usr/local/sbin/sedmon-check
[Install]
WantedBy=multi-user.target
EOF
ln -sf /etc/systemd/system/sedmon-check.service \
  "$root/etc/systemd/system/multi-user.target.wants/sedmon-check.service"
rm -f "$root/root/sedmon-check.out"

log "booting the container (systemd as its PID 1); the check powers it off"
# nspawn --boot wants a terminal; script(1) gives it one.
timeout 600 script -qfec "systemd-nspawn -D '$root' --boot --register=no --keep-unit" \
  "$root/root/sedmon-boot.log" >/dev/null || true
rm -f "$root/etc/systemd/system/multi-user.target.wants/sedmon-check.service"
cat "$root/root/sedmon-check.out"
grep -q '^== done' "$root/root/sedmon-check.out"
