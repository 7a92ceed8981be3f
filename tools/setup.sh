#!/usr/bin/env bash
# Shared set-up for tools/test.sh and tools/demo.sh: installs the Debian packages listed in
# third_party/packages.txt that are missing (no apt call when none is), points libblas.so.3 and
# liblapack.so.3 at OpenBLAS's OpenMP build where apt chose another by itself, then configures and builds
# with CMake into $SED_BUILD_DIR (default build/, Release). Idempotent: a second run with nothing
# changed only asks ninja, which has nothing to do. A build folder configured with another
# SED_BUILD_TYPE or SED_CMAKE_ARGS is configured again from a fresh cache (cmake --fresh), so that
# the flags given are the flags used, a flag left out included; ninja then rebuilds what changed.
#
# Environment: SED_BUILD_DIR, SED_BUILD_TYPE (Release), SED_CMAKE_ARGS (extra -D flags, e.g.
# "-DTorch_DIR=/opt/libtorch/share/cmake/Torch"), SED_JOBS (parallel jobs, default nproc).
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build_dir="${SED_BUILD_DIR:-$root/build}"
build_type="${SED_BUILD_TYPE:-Release}"
jobs="${SED_JOBS:-$(nproc)}"

log() { printf '[setup] %s\n' "$*" >&2; }
# What changes the system (apt, update-alternatives) runs as root.
sudo=""
if [ "$(id -u)" -ne 0 ]; then sudo="sudo"; fi

install_missing_packages() {
  local wanted=() missing=()
  mapfile -t wanted < <(grep -v '^\s*#' "$root/third_party/packages.txt" | awk 'NF {print $1}')
  for pkg in "${wanted[@]}"; do
    if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q 'install ok installed'; then
      missing+=("$pkg")
    fi
  done
  if [ "${#missing[@]}" -eq 0 ]; then
    log "all ${#wanted[@]} Debian packages present"
    return
  fi
  log "installing ${#missing[@]} missing package(s): ${missing[*]}"
  $sudo apt-get update -q
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -q --no-install-recommends "${missing[@]}"
}

# LibTorch loads its BLAS through the libblas.so.3 / liblapack.so.3 alternatives. sedmon is built,
# tested and measured on OpenBLAS's OpenMP build (third_party/packages.txt), the threading LibTorch
# itself uses; the pthread build runs its own pool beside OpenMP's. On a fresh machine apt also
# brings the pthread build (python3-pythran takes libopenblas-dev | libblas-dev), and its
# alternative has the higher priority (100 against 95), so apt's automatic choice is the pthread
# build. An alternative set by hand is the user's choice: it is left, with a warning.
prefer_openblas_openmp() {
  local multiarch name alt want query current
  multiarch="$(gcc -print-multiarch 2>/dev/null || true)"
  [ -n "$multiarch" ] || return 0
  for name in libblas.so.3 liblapack.so.3; do
    alt="$name-$multiarch"
    want="/usr/lib/$multiarch/openblas-openmp/$name"
    [ -e "$want" ] || continue
    query="$(update-alternatives --query "$alt" 2>/dev/null)" || continue
    current="$(awk '/^Value:/ {print $2}' <<<"$query")"
    [ "$current" != "$want" ] || continue
    if grep -qx 'Status: manual' <<<"$query"; then
      log "WARNING: $name is set by hand to $current, not to OpenBLAS's OpenMP build ($want);" \
        "left as it is (tests/python/package_test.py will say so)"
      continue
    fi
    log "$name: apt's automatic choice was $current; setting it to OpenBLAS's OpenMP build," \
      "which sedmon is tested on (update-alternatives --set $alt $want)"
    $sudo update-alternatives --set "$alt" "$want" >/dev/null
  done
}

configure_and_build() {
  # What this script configured the folder with, kept beside the cache: a change reconfigures.
  local stamp="$build_dir/.sed_setup_config" wanted
  wanted="build type: $build_type; SED_CMAKE_ARGS: ${SED_CMAKE_ARGS:-}"
  if [ ! -f "$build_dir/build.ninja" ]; then
    log "configuring $build_dir ($build_type)"
    # shellcheck disable=SC2086
    cmake -S "$root" -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE="$build_type" ${SED_CMAKE_ARGS:-}
    printf '%s\n' "$wanted" >"$stamp"
  elif [ ! -f "$stamp" ] && [ -z "${SED_CMAKE_ARGS:-}" ] &&
    grep -qx "CMAKE_BUILD_TYPE:STRING=$build_type" "$build_dir/CMakeCache.txt" 2>/dev/null; then
    # Configured before this script kept a stamp (or by hand) and nothing asked for: keep it as it is.
    printf '%s\n' "$wanted" >"$stamp"
  elif [ "$(cat "$stamp" 2>/dev/null)" != "$wanted" ]; then
    log "configuring $build_dir again: it was configured with [$(cat "$stamp" 2>/dev/null || echo "unknown settings")], now [$wanted]"
    # shellcheck disable=SC2086
    cmake --fresh -S "$root" -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE="$build_type" ${SED_CMAKE_ARGS:-}
    printf '%s\n' "$wanted" >"$stamp"
  fi
  log "building with $jobs job(s)"
  cmake --build "$build_dir" -j "$jobs"
}

if [ "${SED_SKIP_INSTALL:-0}" != "1" ]; then
  install_missing_packages
  prefer_openblas_openmp
fi
configure_and_build
