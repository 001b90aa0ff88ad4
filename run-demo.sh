#!/usr/bin/env bash
# Installs what is missing, builds, and runs the whole pipeline on the bundled phantom with the
# driver: phantom -> segment -> surfaces, mesh -> materials -> scenarios -> comparison ->
# diagnosis, then one HTML report. The case folder is out/demo (override: PROSTASIM_DEMO_DIR).
# Rerunning is fast: the driver reruns only what is out of date.
set -euo pipefail
cd "$(dirname "$0")"
./scripts/setup.sh
BIN=$(pwd)/${PROSTASIM_BUILD_DIR:-build}/bin
CASE=${PROSTASIM_DEMO_DIR:-out/demo}
JOBS=${PROSTASIM_JOBS:-2}

if [ ! -f "$CASE/pipeline.toml" ]; then
  "$BIN/prostasim" init "$CASE" --phantom
fi
status=0
"$BIN/prostasim" run -C "$CASE" -j "$JOBS" ${PROSTASIM_DEMO_STAGES:-} || status=$?
# The report is the pipeline's last stage; when a stage failed it did not run, so write it anyway
# (it names the failed stage and its log).
if [ $status -ne 0 ]; then "$BIN/prostasim" report -C "$CASE" || true; fi

echo
echo "Case folder: $CASE"
echo "  phantom/     label map, MR-like image, markers (open labels.nii.gz in 3D Slicer or ITK-SNAP)"
echo "  segment/     cleaned labels and segmentation.json (volumes, components, Dice)"
echo "  surfaces/    organ STL/PLY and surfaces.vtp (ParaView, Slicer)"
echo "  mesh/        mesh.msh (gmsh), mesh.vtu (ParaView), mesh_quality.json"
echo "  model/       model.json: materials, fixed bone nodes, penalties"
echo "  results/     simulated markers, guide force, needle tip, fields.pvd (ParaView)"
echo "  comparison/  simulated against measured: errors, RMSE, figures"
echo "  measured/    synthetic measurements (markers, force, needle tip) with hidden effects"
echo "  diagnosis/   the indentation: the missing effect named, the corrected model, before/after figures"
echo "  diagnosis_insertion/  the needle: the missing effect named, the corrected scenario, tip errors per depth"
echo "  report.html  summary, 3D view (opens from disk; assets in report_files/), one section per stage"
echo "  logs/        one log per stage run"
"$BIN/prostasim" status -C "$CASE" || true
exit $status
