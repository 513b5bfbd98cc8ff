#!/usr/bin/env bash
# sanitize.sh — the engine + CLI test suite under AddressSanitizer + UndefinedBehaviorSanitizer.
#
#   bash scripts/sanitize.sh        configure build-asan/ (RelWithDebInfo, UI off), build the
#                                   test executables and facadelab-cli, run ctest
#   bash scripts/sanitize.sh --ui   the GUI tests instead (ctest -L ui): build-asan-ui/ with the
#                                   editor, the CLI and the ui_* test executables, run under
#                                   Xvfb when there is no display (the VTK tests need GL); LSan
#                                   reads cmake/lsan-thirdparty.supp (Qt/Mesa/fontconfig leaks
#                                   only, never our code). Not a CI stage (see .ci/run).
#
# Zero reports is the pass criterion: the sanitizer runtime defaults compiled into every
# executable (cmake/Sanitizers.cmake) make the first ASan/UBSan/LSan report fail its test.
# Restricted to engine + CLI (FACADELAB_BUILD_UI=OFF) and to the test executables, not
# benchmark tools, to fit a second build into CI's time on 2 cores. Warnings are not errors
# here (gcc's sanitizer instrumentation adds false-positive warnings); the normal build checks
# warnings. Environment: FACADELAB_ASAN_BUILD_DIR (default build-asan/), FACADELAB_JOBS,
# CXX/CC (default g++/gcc, the compiler of the normal build; clang++ works too).
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
UI=OFF
if [ "${1:-}" = "--ui" ]; then UI=ON; fi
if [ "$UI" = ON ]; then
  BUILD=${FACADELAB_ASAN_UI_BUILD_DIR:-$ROOT/build-asan-ui}
else
  BUILD=${FACADELAB_ASAN_BUILD_DIR:-$ROOT/build-asan}
fi
JOBS=${FACADELAB_JOBS:-$(nproc)}
# -O1 -g1: line tables are enough for the report stacks; -O1 compiles and links faster than
# -O2 -g and keeps ASan's usual slowdown (~2-3x); NDEBUG as in the release build.
OPT_FLAGS=${FACADELAB_ASAN_OPT:-"-O1 -g1 -DNDEBUG"}

log() { printf '\033[1m[sanitize]\033[0m %s\n' "$*" >&2; }

start=$SECONDS
if [ ! -f "$BUILD/build.ninja" ]; then
  log "configuring $BUILD (RelWithDebInfo, address+undefined, UI $UI)"
  mkdir -p "$BUILD"
  CXX=${CXX:-g++} CC=${CC:-gcc} cmake -S "$ROOT" -B "$BUILD" -G Ninja \
    -DCMAKE_BUILD_TYPE=RelWithDebInfo "-DCMAKE_CXX_FLAGS_RELWITHDEBINFO=$OPT_FLAGS" \
    "-DCMAKE_C_FLAGS_RELWITHDEBINFO=$OPT_FLAGS" -DFACADELAB_BUILD_UI=$UI \
    -DFACADELAB_SANITIZE=address,undefined -DFACADELAB_WERROR=OFF \
    >"$BUILD/configure.log" 2>&1 || { cat "$BUILD/configure.log"; exit 1; }
else
  cmake -S "$ROOT" -B "$BUILD" >/dev/null
fi

# The test executables (*_test, fuzz regression replays) and the CLI the end-to-end tests run;
# with --ui the ui_* test executables, the editor and the CLI (the UI tests start both).
if [ "$UI" = ON ]; then
  pattern='^ui_[A-Za-z0-9_]*test$|^facadelab$|^facadelab-cli$'
else
  pattern='(_test|_replay)$|^facadelab-cli$'
fi
mapfile -t targets < <(ninja -C "$BUILD" -t targets all |
  sed -n 's/^\([A-Za-z0-9_.+-]*\): phony$/\1/p' | grep -E "$pattern" |
  grep -v '^cmake_' | sort -u)
log "building ${#targets[@]} targets with $JOBS jobs: ${targets[*]}"
cmake --build "$BUILD" -j "$JOBS" --target "${targets[@]}"
built=$SECONDS

log "running ctest under ASan+UBSan"
if [ "$UI" = ON ]; then
  ctest=(ctest --test-dir "$BUILD" --output-on-failure -j "$JOBS" --timeout 900 -L ui)
  if [ -n "${DISPLAY:-}" ]; then "${ctest[@]}"
  else xvfb-run -a -s "-screen 0 1920x1080x24" "${ctest[@]}"; fi
else
  ctest --test-dir "$BUILD" --output-on-failure -j "$JOBS" --timeout 900
fi
log "done: build $((built - start)) s, tests $((SECONDS - built)) s"
