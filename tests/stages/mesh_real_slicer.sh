#!/bin/bash
# ctest-cost: 70
# ctest-label: real
# 3D Slicer's own Segmentation.seg.nrrd (a thorax; segments mapped by name to stand-in organs by
# data/label_tables/slicer_segmentation.csv, the ribs merged into the surrounding tissue) through
# the driver at the defaults, end to end: segment, mesh (35,000 tetrahedra within 10%, minimum
# dihedral >= 12 deg with none below: the mesher refines around the few tetrahedra perturbation
# and exudation leave below it; every mapped organ; inside the label map's world box by the
# independent NRRD reader, to 0.5 mm), surface (every organ closed and written, inside the box),
# materials, both simulations with the guide placed from the anatomy (its posterior-boundary
# fallback: no rectal lumen), status and report (checks: support/mesh_real_case.sh;
# docs/meshing.md, "The 3D Slicer thorax maps").
source "$PROSTASIM_SOURCE_DIR/tests/stages/support/mesh_real_case.sh"
run_real_case slicer "$REAL/slicer/Segmentation.seg.nrrd" "$TABLES/slicer_segmentation.csv" mesh
