#!/bin/bash
# ctest-label: real
# 3D Slicer's SegmentationOverlapping.seg.nrrd (4-D, two layers; the sphere stands in for the
# rectal wall) through segment, mesh and surface at the defaults. Known limit: the default 35,000
# tetrahedra are refused (the thin ribs need ~99,000 even at the coarsest automatic facets), so
# the test checks the refusal names the settings, then the surfaces (checks: support/mesh_real_case.sh).
source "$PROSTASIM_SOURCE_DIR/tests/stages/support/mesh_real_case.sh"
run_real_case slicer_overlapping "$REAL/slicer/SegmentationOverlapping.seg.nrrd" "$TABLES/slicer_segmentation.csv" refused
