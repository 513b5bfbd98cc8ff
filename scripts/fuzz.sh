#!/usr/bin/env bash
# fuzz.sh — libFuzzer runs of every fuzz target in tests/fuzz/ (every parser of user files).
#
#   bash scripts/fuzz.sh [SECONDS]   configure build-fuzz/ (clang, ASan+UBSan+libFuzzer, UI off),
#                                    build the targets, make a seed corpus, fuzz each target
#                                    for SECONDS (default 60), print a table
#
# Corpus: tests/fuzz/seeds/<target>/ (committed, small) + seeds written by our own generators
# (fuzz_make_seeds: synth facade in every image format, GeoJSON/GPX/project writers) + what
# earlier runs found (build-fuzz/corpus/<target>/, kept between runs, never committed).
# A crash, sanitizer report, leak, timeout (>10 s) or out-of-memory (>2048 MB; for images any
# single allocation >256 MB: a decompression bomb past the header check) is a finding: the
# input is copied to tests/fuzz/regressions/<target>/, where the replay test (ctest
# fuzz.<target>.replay, in every build) keeps it once the bug is fixed; the script exits 1.
# Environment: FACADELAB_FUZZ_BUILD_DIR (default build-fuzz/), FACADELAB_JOBS,
# FACADELAB_FUZZ_TARGETS (default: all), CXX/CC (default clang++/clang), FACADELAB_FUZZ_SEED
# (libFuzzer -seed; default 0 = a new random seed each run; CI passes 1 so that every CI run
# tries the same mutation sequence and cannot turn red on a new random find).
set -euo pipefail

ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
BUILD=${FACADELAB_FUZZ_BUILD_DIR:-$ROOT/build-fuzz}
JOBS=${FACADELAB_JOBS:-$(nproc)}
TIME=${1:-60}
TARGETS=(${FACADELAB_FUZZ_TARGETS:-project geojson gpx gpscsv image sequence worldfile geotiff lattice
  grammar})

log() { printf '\033[1m[fuzz]\033[0m %s\n' "$*" >&2; }

# Per target: maximum input length and extra libFuzzer flags.
declare -A MAX_LEN=([project]=16384 [geojson]=16384 [gpx]=16384 [gpscsv]=8192 [image]=65536
  [sequence]=4096 [worldfile]=4096 [geotiff]=65536 [lattice]=16384 [grammar]=16384)
declare -A DICT=([project]=json [geojson]=json [gpx]=gpx [gpscsv]=csv [image]=image
  [sequence]=sequence [worldfile]=json [geotiff]=tiff [lattice]=json [grammar]=json)
# Decoders: any single allocation above 256 MB is a finding (a bomb past the header checks).
declare -A EXTRA=([image]="-malloc_limit_mb=256" [geotiff]="-malloc_limit_mb=256")

start=$SECONDS
if [ ! -f "$BUILD/build.ninja" ]; then
  log "configuring $BUILD (clang, RelWithDebInfo, libFuzzer + address,undefined, UI off)"
  mkdir -p "$BUILD"
  CXX=${CXX:-clang++} CC=${CC:-clang} cmake -S "$ROOT" -B "$BUILD" -G Ninja \
    -DCMAKE_BUILD_TYPE=RelWithDebInfo -DFACADELAB_BUILD_UI=OFF -DFACADELAB_FUZZ=ON \
    -DFACADELAB_SANITIZE=address,undefined -DFACADELAB_WERROR=OFF \
    >"$BUILD/configure.log" 2>&1 || { cat "$BUILD/configure.log"; exit 1; }
else
  cmake -S "$ROOT" -B "$BUILD" >/dev/null
fi
log "building the fuzz targets with $JOBS jobs"
cmake --build "$BUILD" -j "$JOBS" --target facadelab_fuzz
log "build: $((SECONDS - start)) s"

rm -rf "$BUILD/generated-seeds"
"$BUILD/tests/fuzz/fuzz_make_seeds" "$BUILD/generated-seeds" >/dev/null

failed=()
rows=()
for t in "${TARGETS[@]}"; do
  corpus=$BUILD/corpus/$t
  artifacts=$BUILD/artifacts/$t
  mkdir -p "$corpus" "$artifacts"
  rm -f "$artifacts"/*
  logfile=$BUILD/fuzz-$t.log
  log "fuzzing $t for $TIME s (log: $logfile)"
  inputs=("$corpus")
  for d in "$ROOT/tests/fuzz/seeds/$t" "$BUILD/generated-seeds/$t" "$ROOT/tests/fuzz/regressions/$t"; do
    [ -d "$d" ] && inputs+=("$d")
  done
  rc=0
  # shellcheck disable=SC2086
  "$BUILD/tests/fuzz/fuzz_$t" -max_total_time="$TIME" -timeout=10 -rss_limit_mb=2048 \
    -seed="${FACADELAB_FUZZ_SEED:-0}" \
    -max_len="${MAX_LEN[$t]}" -dict="$ROOT/tests/fuzz/dicts/${DICT[$t]}.dict" \
    -artifact_prefix="$artifacts/" -print_final_stats=1 ${EXTRA[$t]:-} \
    "${inputs[@]}" >"$logfile" 2>&1 || rc=$?
  # The last status line: "#123456 DONE cov: 812 ft: 2900 corp: 310/40Kb ... exec/s: 2057".
  status=$(grep -E '^#[0-9]+' "$logfile" | tail -1 || true)
  execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$logfile" | tail -1)
  cov=$(sed -n 's/.* cov: \([0-9]*\).*/\1/p' <<<"$status")
  ft=$(sed -n 's/.* ft: \([0-9]*\).*/\1/p' <<<"$status")
  eps=$(sed -n 's/.* exec\/s: \([0-9]*\).*/\1/p' <<<"$status")
  corp=$(sed -n 's/.* corp: \([0-9]*\/[0-9A-Za-z]*\).*/\1/p' <<<"$status")
  result=ok
  if [ "$rc" -ne 0 ] || compgen -G "$artifacts/*" >/dev/null; then
    result="FINDING (rc $rc)"
    failed+=("$t")
    mkdir -p "$ROOT/tests/fuzz/regressions/$t"
    for a in "$artifacts"/*; do
      [ -f "$a" ] || continue
      cp "$a" "$ROOT/tests/fuzz/regressions/$t/"
      log "$t: saved $(basename "$a") to tests/fuzz/regressions/$t/"
    done
    grep -E 'ERROR|SUMMARY|FUZZ_CHECK|==[0-9]+==|#[0-9]+ 0x' "$logfile" | head -25 >&2 || true
  fi
  rows+=("$(printf '%-9s %6s s %10s %8s %6s %7s %12s  %s' "$t" "$TIME" "${execs:-?}" \
    "${eps:-?}" "${cov:-?}" "${ft:-?}" "${corp:-?}" "$result")")
done

printf '\n%-9s %8s %10s %8s %6s %7s %12s  %s\n' target time execs exec/s cov ft corpus result
printf '%s\n' "${rows[@]}"
log "total: $((SECONDS - start)) s"
if [ ${#failed[@]} -gt 0 ]; then
  log "findings in: ${failed[*]} (inputs saved under tests/fuzz/regressions/; fix, then commit them)"
  exit 1
fi
