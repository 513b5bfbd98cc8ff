#!/usr/bin/env bash
# lint.sh — static checks of engine/: clang-tidy (.clang-tidy at the root) and
# cppcheck. Prints the findings and one count per tool; exits 1 when there is any.
#
#   bash scripts/lint.sh            both tools over every engine/ source
#   bash scripts/lint.sh FILE...    only these sources
#
# Uses the compile commands of the normal build (FACADELAB_BUILD_DIR, default build/), or
# configures build-lint/ (UI off, nothing is compiled) when there is none. The packages
# (clang-tidy, cppcheck) come from `bash scripts/facadelab.sh lint`, which installs them on
# demand; they are not in the README's test command. A finding that is a false positive is
# suppressed at its line with a reason: `// NOLINT(check-name): why` for clang-tidy and
# `// cppcheck-suppress id ; why` for cppcheck. Environment: FACADELAB_JOBS (default nproc).
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
JOBS=${FACADELAB_JOBS:-$(nproc)}
BUILD=${FACADELAB_BUILD_DIR:-$ROOT/build}
log() { printf '\033[1m[lint]\033[0m %s\n' "$*" >&2; }

for tool in clang-tidy cppcheck; do
  command -v "$tool" >/dev/null || { log "$tool missing: run bash scripts/facadelab.sh lint"; exit 2; }
done
if [ ! -f "$BUILD/compile_commands.json" ]; then
  BUILD=$ROOT/build-lint
  log "no compile_commands.json: configuring $BUILD (UI off)"
  mkdir -p "$BUILD"
  cmake -S "$ROOT" -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=Release -DFACADELAB_BUILD_UI=OFF \
    >"$BUILD/configure.log" 2>&1 || { cat "$BUILD/configure.log"; exit 1; }
fi

if [ $# -gt 0 ]; then
  mapfile -t files < <(for f in "$@"; do realpath "$f"; done)
else
  mapfile -t files < <(find "$ROOT/engine" -name '*.cpp' | sort)
fi
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
start=$SECONDS

log "clang-tidy: ${#files[@]} files, $JOBS jobs"
# The compile commands are gcc's: clang does not know some of its warning flags.
printf '%s\n' "${files[@]}" | xargs -P "$JOBS" -I{} sh -c \
  'clang-tidy -p "$1" --quiet --extra-arg=-Wno-unknown-warning-option "$2" >"$3/$(echo "$2" | md5sum | cut -c1-12).tidy" 2>/dev/null || true' \
  _ "$BUILD" {} "$out"
cat "$out"/*.tidy 2>/dev/null | grep -E '^/.*: (warning|error): ' | sort -u >"$out/tidy.txt" || true
tidy_s=$((SECONDS - start))

log "cppcheck: engine/"
cppcheck --quiet --enable=warning,performance,portability --inline-suppr --std=c++20 \
  --language=c++ -j "$JOBS" --suppress=missingIncludeSystem --suppress=unknownMacro \
  --template='{file}:{line}: {severity}: {message} [{id}]' -I "$ROOT" "${files[@]}" \
  2>"$out/cppcheck.txt" || true
sort -u -o "$out/cppcheck.txt" "$out/cppcheck.txt"

tidy_n=$(grep -c . "$out/tidy.txt" || true)
cpp_n=$(grep -cE ': (error|warning|performance|portability|style): ' "$out/cppcheck.txt" || true)
sed "s|$ROOT/||" "$out/tidy.txt"
sed "s|$ROOT/||" "$out/cppcheck.txt"
log "clang-tidy: $tidy_n findings (${tidy_s} s); cppcheck: $cpp_n findings; total $((SECONDS - start)) s"
[ "$tidy_n" -eq 0 ] && [ "$cpp_n" -eq 0 ]
