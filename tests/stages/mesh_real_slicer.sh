#!/bin/bash
# ctest-label: real
# 3D Slicer's own Segmentation.seg.nrrd (a thorax; segments mapped by name to stand-in organs by
# data/label_tables/slicer_segmentation.csv) through segment, mesh and surface at the defaults. Known limit: the default 35,000
# tetrahedra are refused (the thin ribs need ~99,000 even at the coarsest automatic facets), so
# the test checks the refusal names the settings and leaves nothing
# (checks: support/mesh_real_case.sh).
source "$PROSTASIM_SOURCE_DIR/tests/stages/support/mesh_real_case.sh"
run_real_case slicer "$REAL/slicer/Segmentation.seg.nrrd" "$TABLES/slicer_segmentation.csv" refused
