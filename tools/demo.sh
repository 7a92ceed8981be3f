#!/usr/bin/env bash
# The main job, end to end on the built-in synthetic corpus: installs what is missing, builds, then
# runs every stage that exists so far. Output goes to out/demo/.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
bash "$root/tools/setup.sh"
build_dir="${SED_BUILD_DIR:-$root/build}"
out="${SED_DEMO_OUT:-$root/out/demo}"
mkdir -p "$out"
train_sed="$build_dir/train/train_sed"

step() { printf '\n== %s\n' "$*" >&2; }

step "runtime"
"$train_sed" info
