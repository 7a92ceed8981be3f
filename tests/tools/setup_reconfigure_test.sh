#!/usr/bin/env bash
# tools/setup.sh configures a build folder again when SED_CMAKE_ARGS or SED_BUILD_TYPE changed
# (from a fresh cache), and only builds when they did not. cmake is a stub on PATH that records its
# arguments, so the test takes a second and touches no real build folder.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
mkdir "$work/bin"
cat >"$work/bin/cmake" <<'STUB'
#!/usr/bin/env bash
echo "$*" >>"$STUB_LOG"
# A configure writes what a real one would leave behind: build.ninja and the cache's build type.
for a in "$@"; do
  case "$a" in -DCMAKE_BUILD_TYPE=*) type="${a#-DCMAKE_BUILD_TYPE=}" ;; esac
done
if [ -n "${type:-}" ]; then
  mkdir -p "$SED_BUILD_DIR"
  touch "$SED_BUILD_DIR/build.ninja"
  echo "CMAKE_BUILD_TYPE:STRING=$type" >"$SED_BUILD_DIR/CMakeCache.txt"
fi
STUB
chmod +x "$work/bin/cmake"
export PATH="$work/bin:$PATH" STUB_LOG="$work/log" SED_BUILD_DIR="$work/build" SED_SKIP_INSTALL=1
export SED_JOBS=1

fail() { echo "setup_reconfigure_test: FAIL: $*" >&2; echo "cmake calls:" >&2; cat "$STUB_LOG" >&2; exit 1; }
# Runs setup.sh and prints the cmake calls it made, one a line.
calls() { : >"$STUB_LOG"; bash "$root/tools/setup.sh" 2>/dev/null; cat "$STUB_LOG"; }

out="$(SED_CMAKE_ARGS="-DA=1" calls)"
grep -q -- "-G Ninja -DCMAKE_BUILD_TYPE=Release -DA=1" <<<"$out" || fail "first run did not configure with -DA=1"
out="$(SED_CMAKE_ARGS="-DA=1" calls)"
[ "$out" = "--build $work/build -j 1" ] || fail "unchanged settings: expected only a build, got: $out"
out="$(SED_CMAKE_ARGS="-DA=2" calls)"
grep -q -- "--fresh .*-DA=2" <<<"$out" || fail "changed SED_CMAKE_ARGS did not reconfigure with -DA=2"
out="$(calls)"
grep -q -- "--fresh .*-DCMAKE_BUILD_TYPE=Release$" <<<"$out" || fail "dropped SED_CMAKE_ARGS did not reconfigure"
out="$(SED_BUILD_TYPE=Debug calls)"
grep -q -- "--fresh .*-DCMAKE_BUILD_TYPE=Debug" <<<"$out" || fail "changed SED_BUILD_TYPE did not reconfigure"
# A folder configured by hand (no stamp), same build type, nothing asked: left as it is.
rm "$work/build/.sed_setup_config"
out="$(SED_BUILD_TYPE=Debug calls)"
[ "$out" = "--build $work/build -j 1" ] || fail "a hand-configured folder was reconfigured: $out"
echo "setup_reconfigure_test: ok (configure, build only, 3 reconfigurations, hand-configured kept)"
