#!/bin/bash
# ctest-label: real
# 3D Slicer's Segmentation.seg.nrrd with the ribs kept rigid (as pubic_bone,
# data/label_tables/slicer_segmentation_ribs_as_bone.csv) through the driver at the defaults: the
# mesh stage refuses the default 35,000 tetrahedra (exit 3), naming the ribs' organ, their
# thickness, the voxel size and the settings to change with their pipeline.toml keys, leaves
# nothing, and status records mesh as failed (docs/meshing.md, "The 3D Slicer thorax maps";
# checks: support/mesh_real_case.sh).
source "$PROSTASIM_SOURCE_DIR/tests/stages/support/mesh_real_case.sh"
REFUSED_NAMES=("'pubic_bone' about 4.1 mm thick" "voxels 3.05 x 3.05 x 3.05 mm" "pipeline.toml [stages.mesh.parameters] target_tets")
run_real_case slicer_ribs_as_bone "$REAL/slicer/Segmentation.seg.nrrd" "$TABLES/slicer_segmentation_ribs_as_bone.csv" refused
