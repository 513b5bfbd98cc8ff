#!/usr/bin/env bash
# facadelab.sh — one entry point for a fresh Debian 12 machine (run as root or with sudo).
#
#   bash scripts/facadelab.sh demo   install what is missing, build (Release), clean the bundled
#                                    sample into out/, write out/demo.facadelab on the result and
#                                    open the editor on it when $DISPLAY is set
#   bash scripts/facadelab.sh test   install what is missing, build, run every test (ctest;
#                                    GUI tests under Xvfb when there is no display)
#   bash scripts/facadelab.sh deps   only install the Debian packages
#   bash scripts/facadelab.sh build  only build
#   bash scripts/facadelab.sh sanitize  engine + CLI tests under ASan+UBSan (build-asan/,
#                                    scripts/sanitize.sh)
#   bash scripts/facadelab.sh sanitize-ui  the GUI tests under ASan+UBSan (build-asan-ui/,
#                                    scripts/sanitize.sh --ui; not a CI stage)
#   bash scripts/facadelab.sh fuzz [SECONDS]  libFuzzer run of each fuzz target (build-fuzz/,
#                                    clang, scripts/fuzz.sh; default 60 s per target)
#   bash scripts/facadelab.sh lint   clang-tidy + cppcheck on engine/ (scripts/lint.sh; installs
#                                    LINT_PACKAGES on demand, not part of `test`)
#
# Idempotent: packages already installed are not touched, the build is incremental (ccache is
# used when present). demo, test and CI configure build/ with the same flags (Release,
# warnings are errors with Debian 12's gcc, as in CI), so switching between them never
# rebuilds. Environment: FACADELAB_BUILD_DIR (default: build/), FACADELAB_WERROR=OFF (another
# compiler warns: build without -Werror, in build-nowerror/ so build/ stays as CI has it).
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
werror=${FACADELAB_WERROR:-ON}
if [ "$werror" = "ON" ]; then
  BUILD=${FACADELAB_BUILD_DIR:-$ROOT/build}
else
  BUILD=${FACADELAB_BUILD_DIR:-$ROOT/build-nowerror}
fi
JOBS=${FACADELAB_JOBS:-$(nproc)}
# ccache: rewrite absolute paths under the checkout to relative ones, so that a fresh clone in
# another folder (CI) reuses the cache of earlier builds.
export CCACHE_BASEDIR=${CCACHE_BASEDIR:-$ROOT}
export CCACHE_NOHASHDIR=${CCACHE_NOHASHDIR:-true}

PACKAGES=(
  cmake ninja-build g++ pkg-config ccache
  qt6-base-dev libqt6opengl6-dev qt6-svg-dev qt6-qpa-plugins
  libopencv-dev libeigen3-dev libceres-dev libvtk9-dev
  nlohmann-json3-dev libtinyxml2-dev libcli11-dev libgtest-dev libbenchmark-dev
  libgdal-dev libproj-dev
  libgl1-mesa-dri xvfb xauth
  clang libclang-rt-14-dev
)

# Only for `lint` (not installed by demo/test: CI does not need them).
LINT_PACKAGES=(clang-tidy cppcheck)

log() { printf '\033[1m[facadelab]\033[0m %s\n' "$*" >&2; }

as_root() {
  if [ "$(id -u)" -eq 0 ]; then "$@"
  elif command -v sudo >/dev/null; then sudo "$@"
  else log "need root (or sudo) to run: $*"; exit 1; fi
}

# deps [PACKAGE...]: installs the missing ones of PACKAGES (or of the given list).
deps() {
  local wanted=("${PACKAGES[@]}")
  [ $# -gt 0 ] && wanted=("$@")
  local missing=()
  for p in "${wanted[@]}"; do
    if [ "$(dpkg-query -W -f='${db:Status-Status}' "$p" 2>/dev/null)" != "installed" ]; then
      missing+=("$p")
    fi
  done
  if [ ${#missing[@]} -eq 0 ]; then
    log "all ${#wanted[@]} Debian packages present"
    return
  fi
  log "installing ${#missing[@]} Debian packages: ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  as_root apt-get update -qq
  as_root apt-get install -y -qq --no-install-recommends "${missing[@]}"
}

build() {
  if [ ! -f "$BUILD/build.ninja" ]; then
    log "configuring $BUILD (Release, -Werror=$werror)"
    cmake -S "$ROOT" -B "$BUILD" -G Ninja -DCMAKE_BUILD_TYPE=Release \
      -DFACADELAB_WERROR=$werror >"$BUILD.configure.log" 2>&1 ||
      { cat "$BUILD.configure.log"; exit 1; }
  else
    cmake -S "$ROOT" -B "$BUILD" -DFACADELAB_WERROR=$werror >/dev/null
  fi
  log "building with $JOBS jobs"
  cmake --build "$BUILD" -j "$JOBS" "$@"
}

demo() {
  deps
  build --target facadelab-cli $( [ -n "${DISPLAY:-}" ] && echo facadelab )
  local cli="$BUILD/app/facadelab-cli"
  mkdir -p "$ROOT/out"
  log "generating a synthetic facade sequence into out/sequence"
  "$cli" synth sequence --out "$ROOT/out/sequence" --seed 1
  log "registering the bundled sample (samples/sequence) into a median mosaic + MAD mask"
  "$cli" mosaic "$ROOT/samples/sequence/frames" --out "$ROOT/out/mosaic"
  log "wrote: $(cd "$ROOT" && ls out/mosaic | sed 's|^|out/mosaic/|' | tr '\n' ' ')"
  log "cleaning the bundled sample (timeline inpainting, thesis ch. 4) into out/clean"
  "$cli" clean "$ROOT/samples/sequence/frames" --out "$ROOT/out/clean"
  log "clean texture map: out/clean/clean.png"
  # A project on what was just produced: the clean texture map in Facade (ch. 5-6 start from
  # it), on the first building in 3D (median to compare), the sample's map/footprints/GPS in
  # Aerial and its frames in Sequence. Nothing needs Clean again to be seen.
  # (scripts/demo.facadelab: paths relative to out/; tests/ui/polish_test.cpp opens it.)
  cp "$ROOT/scripts/demo.facadelab" "$ROOT/out/demo.facadelab"
  log "project on the result: out/demo.facadelab"
  if [ -n "${DISPLAY:-}" ]; then
    log "opening the editor on out/demo.facadelab (the clean texture in Facade and on the 3D model)"
    exec "$BUILD/app/facadelab" --workspace facade "$ROOT/out/demo.facadelab"
  else
    log "no \$DISPLAY: editor not started (headless); open out/demo.facadelab later"
  fi
}

run_tests() {
  deps
  build
  local ctest=(ctest --test-dir "$BUILD" --output-on-failure -j "$JOBS" --timeout 600)
  if [ -n "${DISPLAY:-}" ]; then
    "${ctest[@]}"
  else
    log "no \$DISPLAY: running the suite under Xvfb"
    xvfb-run -a -s "-screen 0 1920x1080x24" "${ctest[@]}"
  fi
}

case "${1:-}" in
  demo) demo ;;
  test) run_tests ;;
  deps) deps ;;
  sanitize) deps; bash "$ROOT/scripts/sanitize.sh" ;;
  sanitize-ui) deps; bash "$ROOT/scripts/sanitize.sh" --ui ;;
  fuzz) shift; deps; bash "$ROOT/scripts/fuzz.sh" "$@" ;;
  lint) shift; deps; deps "${LINT_PACKAGES[@]}"; bash "$ROOT/scripts/lint.sh" "$@" ;;
  build) shift; deps; build "$@" ;;
  *) sed -n '2,24p' "${BASH_SOURCE[0]}"; exit 2 ;;
esac
