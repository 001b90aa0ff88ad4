#!/bin/bash
# ctest-cost: 70
# ctest-label: real
# 3D Slicer's SegmentationOverlapping.seg.nrrd (4-D, two layers; the sphere stands in for the
# rectal wall, the ribs merged into the surrounding tissue) through the driver at the defaults, end
# to end: segment, mesh (35,000 tetrahedra within 10%, minimum dihedral >= 12 deg with none below;
# every mapped organ; inside the label map's world box by the independent NRRD reader, to 0.5 mm),
# surface (every organ closed and written, inside the box), materials, both simulations with the
# guide placed from the anatomy (the solid sphere has no lumen: the posterior-boundary fallback),
# status and report (checks: support/mesh_real_case.sh; docs/meshing.md, "The 3D Slicer thorax
# maps").
source "$PROSTASIM_SOURCE_DIR/tests/stages/support/mesh_real_case.sh"
run_real_case slicer_overlapping "$REAL/slicer/SegmentationOverlapping.seg.nrrd" "$TABLES/slicer_segmentation.csv" mesh
