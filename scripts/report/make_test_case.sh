#!/usr/bin/env bash
# Rebuilds tests/data/report_case.tar.xz, the small case of real stage outputs the report's
# browser test (tests/stages/report_browser.sh) opens: the bundled phantom through every stage
# of the default pipeline on a coarse mesh (~13k tetrahedra), with few displacement snapshots,
# minus the files the report never reads (the MR-like image, STL copies, the VTP, mesh.msh).
# About a minute on two cores. Rerun it when a stage's output format changes:
#   scripts/report/make_test_case.sh [BUILD_DIR]
set -euo pipefail
src=$(cd "$(dirname "$0")/../.." && pwd)
bin=${1:-$src/build}/bin
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
case_dir=$work/report_case

"$bin/prostasim" init "$case_dir" --phantom
cat >> "$case_dir/pipeline.toml" <<'EOF'

# Coarse and quick: the report test needs real outputs of every stage, not accuracy.
[stages.mesh.parameters]
facet_size_mm = 9.0
facet_distance_mm = 3.0
target_tets = 13000

[stages.simulate_indentation.parameters]
mode = "condensed"
vtu_every = 500

[stages.simulate_insertion.parameters]
vtu_every = 30
EOF
"$bin/prostasim" run -C "$case_dir" -j 2 phantom segment surface mesh materials simulate_indentation \
  simulate_insertion twin compare_indentation compare_insertion diagnose diagnose_insertion

# Paths inside the case: the lock file and logs stay (the report links them).
cd "$work"
rm -rf report_case/.prostasim report_case/phantom/mr.nii.gz report_case/surfaces/*.stl \
  report_case/surfaces/surfaces.vtp report_case/mesh/mesh.msh
tar --sort=name --owner=0 --group=0 --numeric-owner --mtime='2026-01-01 00:00Z' -cJf report_case.tar.xz report_case
mkdir -p "$src/tests/data"
mv report_case.tar.xz "$src/tests/data/report_case.tar.xz"
ls -la "$src/tests/data/report_case.tar.xz"
