#!/bin/bash
# ctest-fixture-setup: phantom_case
# The default phantom case shared by the scripts that simulate on it (they declare
# "# ctest-fixture: phantom_case" and copy what they change): phantom -> segment -> mesh ->
# materials, in $PROSTASIM_WORK_DIR/phantom_case. Checks only that each stage succeeded and wrote
# its file; the stages' own scripts test their outputs.
set -euo pipefail
BIN="$PROSTASIM_BIN_DIR"
SRC="$PROSTASIM_SOURCE_DIR"
W="$PROSTASIM_WORK_DIR/phantom_case"
rm -rf "$W" && mkdir -p "$W" && cd "$W"
fail() { echo "FAIL: $*"; exit 1; }
export PROSTASIM_QUIET=1

"$BIN/prostasim-phantom" --out-dir phantom > phantom.log 2>&1 || { cat phantom.log; fail "phantom"; }
"$BIN/prostasim-segment" --labels phantom/labels.nii.gz --label-table "$SRC/data/label_tables/phantom.csv" \
  --out-dir segment > segment.log 2>&1 || { cat segment.log; fail "segment"; }
"$BIN/prostasim-mesh" --labels segment/labels_clean.nii.gz --organs "$SRC/data/organs.csv" --out-dir mesh \
  > mesh.log 2>&1 || { cat mesh.log; fail "mesh"; }
"$BIN/prostasim-materials" --mesh mesh/mesh.msh --organs "$SRC/data/organs.csv" --output model/model.json \
  > materials.log 2>&1 || { cat materials.log; fail "materials"; }
for f in phantom/labels.nii.gz phantom/markers.csv phantom/phantom.json segment/labels_clean.nii.gz mesh/mesh.msh \
  mesh/node_sets.json model/model.json; do
  [ -s "$f" ] || fail "$f missing"
done
touch ready
echo "phantom_case: ready ($(grep -c . phantom/markers.csv) marker lines, $(grep -o "\"tets\": *[0-9]*" mesh/mesh_quality.json))"
