#!/bin/bash
# ctest-label: real
# 3D Slicer's SegmentationOverlapping.seg.nrrd (4-D, two layers; the sphere stands in for the
# rectal wall, the ribs merged into the surrounding tissue) through the driver at the defaults:
# segment and mesh (35,000 tetrahedra within 10%, every mapped organ, inside the label map's world
# box by the independent NRRD reader, to 0.5 mm), minimum dihedral >= 12 deg (the mesher refines
# around the few tetrahedra perturbation and exudation leave below it). Known limit
# (docs/meshing.md, "The 3D Slicer thorax maps"): the surface stage does not close these organs,
# so nothing after the mesh runs (checks: support/mesh_real_case.sh).
source "$PROSTASIM_SOURCE_DIR/tests/stages/support/mesh_real_case.sh"
MIN_DIHEDRAL_FLOOR=12 MAX_SLIVERS=0 \
  run_real_case slicer_overlapping "$REAL/slicer/SegmentationOverlapping.seg.nrrd" "$TABLES/slicer_segmentation.csv" mesh_only
