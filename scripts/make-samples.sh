#!/usr/bin/env bash
# Regenerates samples/ with our own generators (deterministic: same seeds, same files).
#   bash scripts/make-samples.sh [path/to/facadelab-cli]
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
CLI=${1:-$ROOT/build/app/facadelab-cli}
S=$ROOT/samples
rm -rf "$S/sequence" "$S/facade" "$S/aerial"
"$CLI" -q synth sequence --out "$S/sequence" --seed 1
"$CLI" -q synth facade --out "$S/facade" --seed 1 --occluders 2
"$CLI" -q synth aerial --out "$S/aerial" --seed 1
cat > "$S/sample.facadelab" <<'JSON'
{
  "facadelab": {"schema": 1},
  "name": "Sample (synthetic, seed 1)",
  "sequence": {"folder": "sequence/frames"},
  "facade": {"image": "facade/image.png"},
  "aerial": {"image": "aerial/aerial.png", "footprints": "aerial/footprints.geojson",
             "gps": "aerial/gps.gpx"},
  "options": {},
  "corrections": {}
}
JSON
du -sh "$S"
