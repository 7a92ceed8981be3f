#!/usr/bin/env bash
# Installs what is missing, builds (Release, build/) and runs every test with ctest.
#   bash tools/test.sh              the suite, as CI runs it
#   bash tools/test.sh --sanitize   the same suite built with ASan + UBSan in build-asan/
#   bash tools/test.sh --help       this text
# Environment: as tools/setup.sh (SED_BUILD_DIR, SED_BUILD_TYPE, SED_CMAKE_ARGS, SED_JOBS).
# Exit status: ctest's (0: every test passed), 2 for an unknown argument.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

case "${1:-}" in
  "" | --sanitize) ;;
  -h | --help) sed -n '2,7p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
  *) echo "test.sh: error: unknown argument '$1' (see --help)" >&2; exit 2 ;;
esac
if [ "$#" -gt 1 ]; then echo "test.sh: error: one argument at most (see --help)" >&2; exit 2; fi

if [ "${1:-}" = "--sanitize" ]; then
  export SED_BUILD_DIR="${SED_BUILD_DIR:-$root/build-asan}"
  export SED_BUILD_TYPE="${SED_BUILD_TYPE:-RelWithDebInfo}"
  export SED_CMAKE_ARGS="${SED_CMAKE_ARGS:-} -DSED_SANITIZE=ON"
  # LibTorch and protobuf keep process-lifetime singletons that LeakSanitizer reports as leaks;
  # ASan's other checks and UBSan (halt on error) stay on.
  export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=0:abort_on_error=1}"
  export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"
fi

bash "$root/tools/setup.sh"
build_dir="${SED_BUILD_DIR:-$root/build}"
# The suite checks that LibTorch really runs on OpenBLAS here (tests/infer/runtime_info_test.cc).
export SED_EXPECT_BLAS="${SED_EXPECT_BLAS:-openblas}"
cd "$build_dir"
# Busy tests take a core each from ctest_resources.json, tests that mostly wait none
# (tests/CMakeLists.txt): -j nproc + 2 lets two of those wait beside the busy ones.
ctest --output-on-failure -j "$(($(nproc) + 2))" --resource-spec-file "$build_dir/ctest_resources.json" \
  --timeout 600
