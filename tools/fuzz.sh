#!/usr/bin/env bash
# Builds the libFuzzer targets (tests/fuzz, docs/fuzzing.md) with clang in build-fuzz/ and runs each
# for N seconds, one after the other, niced.
#   bash tools/fuzz.sh [--seconds N] [--jobs J] [target...]     (default: 60 s, every target)
#   targets: frame_codec session openface_csv opensmile_csv robot_csv elan pyfeat_csv
#
# Idempotent: build-fuzz/ is configured once (RelWithDebInfo, SED_FUZZ=ON, no test suite) and then
# only ninja runs, which has nothing to do when nothing changed. Each target reads its committed
# seeds (tests/fuzz/corpus/<name>/, never written) and writes what it finds to a work corpus in
# build-fuzz/fuzz/corpus/<name>/, kept between runs; crashes, leaks and timeouts are written to
# build-fuzz/fuzz/artifacts/<name>/. Prints per target the executions, exec/s, corpus size and
# crashes, then a table (also written to build-fuzz/fuzz/summary.tsv). Exits 1 if any target
# crashed, leaked, timed out or ran out of memory, naming the input that did it.
#
# Environment: SED_FUZZ_BUILD_DIR (build-fuzz), SED_FUZZ_NICE (5), SED_FUZZ_TIMEOUT (per input,
# seconds, 10), SED_FUZZ_RSS_MB (2048), SED_FUZZ_ARGS (extra libFuzzer flags).
set -euo pipefail

root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build_dir="${SED_FUZZ_BUILD_DIR:-$root/build-fuzz}"
niceness="${SED_FUZZ_NICE:-5}"
seconds=60
jobs=2
targets=()

usage() { sed -n '2,16p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'; }
log() { printf '[fuzz] %s\n' "$*" >&2; }

while [ $# -gt 0 ]; do
  case "$1" in
    --seconds) seconds="${2:?--seconds needs a number}"; shift 2 ;;
    --jobs) jobs="${2:?--jobs needs a number}"; shift 2 ;;
    -h|--help) usage; exit 0 ;;
    -*) echo "fuzz.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
    *) targets+=("$1"); shift ;;
  esac
done
if ! [[ "$seconds" =~ ^[0-9]+$ ]] || [ "$seconds" -lt 1 ]; then
  echo "fuzz.sh: --seconds takes a whole number of seconds >= 1, got '$seconds'" >&2
  exit 2
fi

all_targets=()
for f in "$root"/tests/fuzz/*_fuzz.cc; do
  name="$(basename "$f" _fuzz.cc)"
  all_targets+=("$name")
done
if [ "${#targets[@]}" -eq 0 ]; then targets=("${all_targets[@]}"); fi
for t in "${targets[@]}"; do
  if [ ! -f "$root/tests/fuzz/${t}_fuzz.cc" ]; then
    echo "fuzz.sh: no target '$t' (there is no tests/fuzz/${t}_fuzz.cc); targets: ${all_targets[*]}" >&2
    exit 2
  fi
done

# libFuzzer comes with clang's runtime libraries, which tools/setup.sh does not install (the normal
# build is gcc's): install them here when missing.
fuzz_packages=(clang libclang-rt-14-dev)
missing=()
for pkg in "${fuzz_packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q 'install ok installed'; then
    missing+=("$pkg")
  fi
done
if [ "${#missing[@]}" -gt 0 ]; then
  log "installing ${missing[*]}"
  sudo=""
  if [ "$(id -u)" -ne 0 ]; then sudo="sudo"; fi
  $sudo apt-get update -q
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

if ! grep -qs '^SED_FUZZ:BOOL=ON$' "$build_dir/CMakeCache.txt" || [ ! -f "$build_dir/build.ninja" ]; then
  log "configuring $build_dir (clang, RelWithDebInfo, SED_FUZZ=ON)"
  CC=clang CXX=clang++ cmake -S "$root" -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DSED_FUZZ=ON -DSED_BUILD_TESTS=OFF >&2
fi
build_targets=()
for t in "${targets[@]}"; do build_targets+=("${t}_fuzz"); done
log "building ${build_targets[*]} ($jobs jobs, nice $niceness)"
nice -n "$niceness" ninja -C "$build_dir" -j "$jobs" "${build_targets[@]}" >&2

# The targets load neither LibTorch nor OpenCV, and protobuf's generated defaults are freed at
# exit: LeakSanitizer stays on. UBSan findings are crashes (-fno-sanitize-recover at compile time).
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1:allocator_may_return_null=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"

work="$build_dir/fuzz"
mkdir -p "$work"
summary="$work/summary.tsv"
printf 'target\tseconds\texecutions\texec_per_s\tcorpus_files\tcorpus_bytes\tcoverage\tcrashes\tstatus\n' >"$summary"
failed=()
for t in "${targets[@]}"; do
  corpus="$work/corpus/$t"
  artifacts="$work/artifacts/$t"
  log_file="$work/$t.log"
  mkdir -p "$corpus" "$artifacts"
  seeds="$root/tests/fuzz/corpus/$t"
  dict_args=()
  if [ -f "$root/tests/fuzz/$t.dict" ]; then dict_args=("-dict=$root/tests/fuzz/$t.dict"); fi
  before="$(find "$artifacts" -type f | wc -l)"
  log "$t: fuzzing for ${seconds}s (log: $log_file)"
  rc=0
  # The work corpus comes first: libFuzzer writes new inputs to the first directory only.
  # shellcheck disable=SC2086
  nice -n "$niceness" "$build_dir/bin/${t}_fuzz" "${dict_args[@]}" \
    -max_total_time="$seconds" -timeout="${SED_FUZZ_TIMEOUT:-10}" -rss_limit_mb="${SED_FUZZ_RSS_MB:-2048}" \
    -print_final_stats=1 -artifact_prefix="$artifacts/" ${SED_FUZZ_ARGS:-} \
    "$corpus" "$seeds" >"$log_file" 2>&1 || rc=$?
  execs="$(sed -n 's/^stat::number_of_executed_units: *//p' "$log_file" | tail -1)"
  per_s="$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log_file" | tail -1)"
  last="$(grep -E '^#[0-9]+' "$log_file" | grep 'corp: ' | tail -1 || true)"
  cov="$(sed -n 's/.* cov: \([0-9]*\).*/\1/p' <<<"$last")"
  corp_files="$(sed -n 's/.* corp: \([0-9]*\)\/.*/\1/p' <<<"$last")"
  corp_size="$(sed -n 's/.* corp: [0-9]*\/\([0-9]*[bKM]*b*\).*/\1/p' <<<"$last")"
  found="$(grep -o 'Test unit written to .*' "$log_file" | sed 's/^Test unit written to //' | sort -u || true)"
  crashes=$(( $(find "$artifacts" -type f | wc -l) - before ))
  status=ok
  if [ "$rc" -ne 0 ] || [ "$crashes" -gt 0 ]; then
    status="FAILED (exit $rc)"
    failed+=("$t")
  fi
  printf '%s: %s executions, %s exec/s, corpus %s files / %s, coverage %s, %s crash(es): %s\n' \
    "$t" "${execs:-?}" "${per_s:-?}" "${corp_files:-?}" "${corp_size:-?}" "${cov:-?}" "$crashes" "$status"
  if [ "$status" != ok ]; then
    grep -E 'ERROR: |runtime error|contract broken|SUMMARY' "$log_file" | head -5 | sed 's/^/  /'
    if [ -n "$found" ]; then
      while read -r path; do echo "  input: $path (replay: $build_dir/bin/${t}_fuzz $path)"; done <<<"$found"
    else
      echo "  no input was saved; see $log_file"
    fi
  fi
  printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$t" "$seconds" "${execs:-}" "${per_s:-}" \
    "${corp_files:-}" "${corp_size:-}" "${cov:-}" "$crashes" "$status" >>"$summary"
done

echo
column -t -s $'\t' "$summary"
if [ "${#failed[@]}" -gt 0 ]; then
  echo "fuzz.sh: ${#failed[@]} target(s) failed: ${failed[*]} (inputs in $work/artifacts/)" >&2
  exit 1
fi
