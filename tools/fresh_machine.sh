#!/usr/bin/env bash
# `bash tools/test.sh` on a fresh Debian 12 machine, timed: debootstraps bookworm (its default
# variant, plus git) into a folder, gives it this machine's apt sources, clones a commit into it and
# runs tools/test.sh there in a chroot, as root, as a newcomer would. Prints each phase's time (apt,
# configure and build, the suite) and the total, and writes them with --json; the run's output goes
# to DIR/test.log. The chroot's / is a mount point, as a machine's is (`ip netns`, which the
# netfault test uses, remounts it), with /proc, /sys, /dev and an empty /run; they are unmounted at
# exit and DIR removed unless --keep. Root only; needs debootstrap and the Debian mirror.
#   bash tools/fresh_machine.sh [--commit REV] [--dir D] [--json F] [--keep]
# Exit status: tools/test.sh's, 1 when the set-up of the chroot fails, 2 for a usage error.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
commit=HEAD dir="" json="" keep=0
while [ "$#" -gt 0 ]; do
  case "$1" in
    --commit) commit="${2:?--commit needs a revision}"; shift 2 ;;
    --dir) dir="${2:?--dir needs a folder}"; shift 2 ;;
    --json) json="${2:?--json needs a file}"; shift 2 ;;
    --keep) keep=1; shift ;;
    -h | --help) sed -n '2,10p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    *) echo "fresh_machine.sh: error: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
if [ "$(id -u)" -ne 0 ]; then echo "fresh_machine.sh: error: needs root (debootstrap, chroot, mounts)" >&2; exit 2; fi
command -v debootstrap >/dev/null ||
  { echo "fresh_machine.sh: error: debootstrap is not installed (apt-get install debootstrap)" >&2; exit 2; }
rev="$(git -C "$root" rev-parse --short "$commit")" ||
  { echo "fresh_machine.sh: error: '$commit' is not a commit of $root" >&2; exit 2; }
if [ -z "$dir" ]; then dir="$(mktemp -d /var/tmp/sedmon_fresh_machine.XXXXXX)"; fi
mkdir -p "$dir"
dir="$(cd "$dir" && pwd)"
sys="$dir/root"
if [ -e "$sys" ]; then echo "fresh_machine.sh: error: $sys exists: give another --dir" >&2; exit 2; fi
log() { printf '[fresh_machine] %s\n' "$*" >&2; }

cleanup() {
  if mountpoint -q "$sys" 2>/dev/null || grep -q " $sys[/ ]" /proc/mounts; then
    umount -R "$sys" 2>/dev/null || umount -R -l "$sys"
  fi
  # Never remove a tree that still has something mounted in it (its /dev would be the host's).
  if [ "$keep" = 0 ] && ! grep -q " $sys[/ ]" /proc/mounts; then rm -rf "$dir"; fi
}
trap cleanup EXIT

log "debootstrap bookworm into $sys (not timed: the machine before the newcomer)"
debootstrap --include=git bookworm "$sys" http://deb.debian.org/debian >"$dir/debootstrap.log" 2>&1 ||
  { log "debootstrap failed: $dir/debootstrap.log"; keep=1; exit 1; }
if [ -f /etc/apt/sources.list.d/debian.sources ]; then
  rm -f "$sys/etc/apt/sources.list"
  cp /etc/apt/sources.list.d/debian.sources "$sys/etc/apt/sources.list.d/"
fi
cp /etc/resolv.conf "$sys/etc/"
mount --bind "$sys" "$sys"
mount --make-private "$sys"
mount -t proc proc "$sys/proc"
mount --rbind /sys "$sys/sys" && mount --make-rslave "$sys/sys"
mount --rbind /dev "$sys/dev" && mount --make-rslave "$sys/dev"
mount -t tmpfs tmpfs "$sys/run"
git clone -q "$root" "$sys/root/sedmon"
git -C "$sys/root/sedmon" checkout -q "$rev"

log "bash tools/test.sh at $rev in the chroot (output: $dir/test.log)"
start=$(date +%s)
set +e
env -i HOME=/root PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin LANG=C.UTF-8 \
  chroot "$sys" /bin/bash -c 'cd /root/sedmon && bash tools/test.sh' 2>&1 |
  while IFS= read -r line; do printf '%(%s)T %s\n' -1 "$line"; done >"$dir/test.log"
rc=${PIPESTATUS[0]}
set -e
end=$(date +%s)

# Phases from the first line of each: apt until configuring, the build until ctest starts.
at() { awk -v pat="$1" 'index($0, pat) {print $1; exit}' "$dir/test.log"; }
configure_at="$(at '[setup] configuring')"
suite_at="$(at 'Test project ')"
apt_s=$((${configure_at:-$end} - start))
build_s=$((${suite_at:-$end} - ${configure_at:-$end}))
suite_s=$((end - ${suite_at:-$end}))
packages="$(awk '/newly installed/ {print $4; exit}' "$dir/test.log")"
download="$(awk '/Need to get/ {print $5, $6; exit}' "$dir/test.log")"
summary="$(grep -E 'tests passed|Total Test time' "$dir/test.log" | cut -d' ' -f2- | tr '\n' ' ')"
printf 'fresh machine, %s: apt %d s (%s packages, %s), configure + build %d s, suite %d s; %d s in all (%.1f min), rc %d\n%s\n' \
  "$rev" "$apt_s" "${packages:-?}" "${download:-?}" "$build_s" "$suite_s" $((end - start)) \
  "$(awk -v s=$((end - start)) 'BEGIN {print s / 60}')" "$rc" "$summary"
if [ -n "$json" ]; then
  cat >"$json" <<EOF
{"commit": "$rev", "date": "$(date -u +%Y-%m-%dT%H:%M:%SZ)", "cores": $(nproc),
 "apt_s": $apt_s, "packages_installed": ${packages:-null}, "download": "${download:-}",
 "configure_and_build_s": $build_s, "suite_s": $suite_s, "total_s": $((end - start)), "rc": $rc,
 "ctest": "$summary"}
EOF
fi
if [ "$rc" -ne 0 ]; then keep=1; log "tools/test.sh failed ($rc): $dir/test.log, the chroot kept in $sys"; fi
exit "$rc"
