#!/usr/bin/env bash
# Installs what is missing, builds, and runs the pipeline on the bundled phantom.
# Results land in out/demo/ (override with PROSTASIM_DEMO_DIR).
set -euo pipefail
cd "$(dirname "$0")"
./scripts/setup.sh
BIN=${PROSTASIM_BUILD_DIR:-build}/bin
CASE=${PROSTASIM_DEMO_DIR:-out/demo}
mkdir -p "$CASE"

echo "== 1. phantom: a synthetic male pelvis label map, MR-like image, organ table, markers"
"$BIN/prostasim-phantom" --out-dir "$CASE"
echo "== 2. segment: validate, clean and map labels to organs"
"$BIN/prostasim-segment" --labels "$CASE/labels.nii.gz" --label-table data/label_tables/phantom.csv \
  --out-dir "$CASE"

echo
echo "Results are in $CASE/:"
ls -1 "$CASE"
