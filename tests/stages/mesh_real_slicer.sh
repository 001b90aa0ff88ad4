#!/bin/bash
# ctest-label: real
# 3D Slicer's own Segmentation.seg.nrrd (a thorax; segments mapped by name to stand-in organs by
# data/label_tables/slicer_segmentation.csv) through segment, mesh and surface at the defaults
# (checks: support/mesh_real_case.sh).
source "$PROSTASIM_SOURCE_DIR/tests/stages/support/mesh_real_case.sh"
run_real_case slicer "$REAL/slicer/Segmentation.seg.nrrd" "$TABLES/slicer_segmentation.csv"
