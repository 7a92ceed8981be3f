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

corpus="$out/corpus"
if [ ! -f "$corpus/.complete" ]; then
  step "synthetic corpus shaped like UE-HRI (278 interactions, about 20 s)"
  rm -rf "$corpus"
  "$train_sed" corpus synth --out "$corpus" --interactions "${SED_DEMO_INTERACTIONS:-278}" --seed 1
  touch "$corpus/.complete"
else
  step "synthetic corpus already in $corpus"
fi

step "corpus check"
"$train_sed" corpus check --corpus "$corpus" --json "$out/corpus_check.json"

step "blocks export (first interaction)"
"$train_sed" blocks --corpus "$corpus" --interaction u0001 --out "$out/blocks_u0001.csv"
