#!/usr/bin/env bash
# Trains the learned wall prior shipped in resources/models/wall_rtrees.yml.gz (one seeded
# command; see resources/models/README.md for the data, terms and k-fold numbers).
#   bash scripts/train_wall_model.sh [DATA_DIR] [CLI]
# DATA_DIR holds cmp_facade_base/ and paris_artdeco/ (default: ../shared/data beside the
# checkout); CLI is the built facadelab-cli (default: build/app/facadelab-cli).
# LabelMeFacade is never trained on (it is the held-out evaluation set).
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
DATA=${1:-$ROOT/../shared/data}
CLI=${2:-$ROOT/build/app/facadelab-cli}
exec "$CLI" train-wall --dataset "$DATA/cmp_facade_base" --dataset "$DATA/paris_artdeco" --seed 1 \
  --out "$ROOT/resources/models/wall_rtrees.yml.gz"
