#!/bin/bash
# ctest-label: real
# 3D Slicer's SegmentationOverlapping.seg.nrrd (4-D, two layers; the sphere stands in for the
# rectal wall, the ribs merged into the surrounding tissue) through the driver at the defaults, end
# to end: segment, mesh (35,000 tetrahedra within 10%, every mapped organ, inside the label map's
# world box by the independent NRRD reader), surface (every organ closed and written, inside the
# box), materials, both simulations with the guide placed from the anatomy (the solid sphere has
# no lumen: the posterior-boundary fallback), status and report. Known limit (docs/meshing.md,
# "The 3D Slicer thorax maps"): the minimum dihedral is 8.11 deg (1 tetrahedron below 12, listed
# by the stage; 9.8 deg before the segment stage removed the 13 rib pieces detached from the
# body, a mesh that could not be simulated) (checks: support/mesh_real_case.sh).
source "$PROSTASIM_SOURCE_DIR/tests/stages/support/mesh_real_case.sh"
MIN_DIHEDRAL_FLOOR=8.0 MAX_SLIVERS=12 \
  run_real_case slicer_overlapping "$REAL/slicer/SegmentationOverlapping.seg.nrrd" "$TABLES/slicer_segmentation.csv" known_slivers
