#!/bin/bash
# ctest-label: real
# 3D Slicer's SegmentationOverlapping.seg.nrrd (4-D, two layers; the sphere stands in for the
# rectal wall) through segment, mesh and surface at the defaults (checks: support/mesh_real_case.sh).
source "$PROSTASIM_SOURCE_DIR/tests/stages/support/mesh_real_case.sh"
run_real_case slicer_overlapping "$REAL/slicer/SegmentationOverlapping.seg.nrrd" "$TABLES/slicer_segmentation.csv"
