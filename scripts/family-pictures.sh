#!/usr/bin/env bash
# The pictures of docs/graphs.md: one scenario of 150 nodes per graph family, run in one
# process, drawn at step 0 by `hpr render --step 0`, written to docs/families/FAMILY.png.
#
# Usage: scripts/family-pictures.sh [OUT_DIR]     (default docs/families)
#
# The hpr binary is $HPR if set, else target/release/hpr. The PNGs are shrunk to 1100 pixels
# wide with Python's Pillow when it is installed (pip install pillow), else kept as rendered.
set -euo pipefail
cd "$(dirname "$0")/.."
HPR=${HPR:-target/release/hpr}
OUT=${1:-docs/families}
WORK=$(mktemp -d)
trap 'rm -rf "$WORK"' EXIT
mkdir -p "$OUT"
common=(--nodes 150 --robots 8 --seed 3)
declare -A extra=(
  [erdos-renyi]="--edge-prob 0.04"
  [geometric]=""
  [knn]=""
  [grid]="--grid-jitter 0.15 --grid-removal 0.1"
  [delaunay]=""
  [voronoi]=""
)
for family in erdos-renyi geometric knn grid delaunay voronoi; do
  # shellcheck disable=SC2086
  "$HPR" generate --family "$family" "${common[@]}" ${extra[$family]} -o "$WORK/$family.toml"
  "$HPR" run "$WORK/$family.toml" --in-process --quiet --out "$WORK/run-$family"
  "$HPR" render "$WORK/run-$family" --step 0 -o "$WORK/$family.svg" >/dev/null
  if python3 -c "import PIL" 2>/dev/null; then
    python3 - "$WORK/$family.png" "$OUT/$family.png" <<'PY'
import sys
from PIL import Image
image = Image.open(sys.argv[1]).convert("RGB")
width = 1100
image = image.resize((width, round(image.height * width / image.width)), Image.LANCZOS)
image.quantize(colors=128, method=Image.Quantize.MEDIANCUT).save(sys.argv[2], optimize=True)
PY
  else
    cp "$WORK/$family.png" "$OUT/$family.png"
  fi
  echo "wrote $OUT/$family.png"
done
