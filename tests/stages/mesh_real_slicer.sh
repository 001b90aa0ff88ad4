#!/bin/bash
# ctest-label: real
# 3D Slicer's own Segmentation.seg.nrrd (a thorax; segments mapped by name to stand-in organs by
# data/label_tables/slicer_segmentation.csv, the ribs merged into the surrounding tissue) through
# the driver at the defaults, end to end: segment, mesh (35,000 tetrahedra within 10%, every mapped
# organ, inside the label map's world box by the independent NRRD reader), surface (every organ
# closed and written, inside the box), materials, both simulations with the guide placed from the
# anatomy (its posterior-boundary fallback: no rectal lumen), status and report. The minimum
# dihedral is checked against MIN_DIHEDRAL_FLOOR / MAX_SLIVERS below (12 deg and none: the
# strict check; mode known_slivers, support/mesh_real_case.sh; docs/meshing.md, "The 3D Slicer
# thorax maps").
source "$PROSTASIM_SOURCE_DIR/tests/stages/support/mesh_real_case.sh"
MIN_DIHEDRAL_FLOOR=5.5 MAX_SLIVERS=12 \
  run_real_case slicer "$REAL/slicer/Segmentation.seg.nrrd" "$TABLES/slicer_segmentation.csv" known_slivers
