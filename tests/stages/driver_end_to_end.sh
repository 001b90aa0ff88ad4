#!/bin/bash
# End to end through the driver with the real stages: `prostasim init` on the real prostate
# segmentation in ../shared/data/real/, then `prostasim run` builds surfaces, mesh, materials and
# both scenarios; a second run runs nothing; `prostasim report` writes the page.
# Skips (exit 0, saying why) only when the shared real data are absent. A scenario stage that is
# off in data/pipeline/default.toml (enabled = false) is left out, and the log says so.
set -euo pipefail
bin=${PROSTASIM_BIN_DIR:?}; src=${PROSTASIM_SOURCE_DIR:?}; shared=${PROSTASIM_SHARED_DIR:-$src/../shared}
work=${PROSTASIM_WORK_DIR:-/tmp}/driver_end_to_end
labels=$shared/data/real/msd_task05_prostate_mask_00.nii
stages=(segment surface mesh materials simulate_indentation simulate_insertion)
if [ ! -f "$labels" ]; then echo "SKIP: $labels absent (shared data)"; exit 0; fi

rm -rf "$work"; mkdir -p "$work"
case_dir=$work/real_prostate
"$bin/prostasim" init "$case_dir" --labels "$labels" --label-table "$src/data/label_tables/msd_task05_prostate.csv"
expected=(segment/labels_clean.nii.gz segment/segmentation.json surfaces mesh/mesh.msh mesh/mesh_quality.json
          model/model.json results/indentation/markers.csv results/indentation/force.csv)
if "$bin/prostasim" status -C "$case_dir" | grep -q "^simulate_insertion *disabled"; then
  echo "NOTE: simulate_insertion is disabled in the default pipeline; insertion not run"
  stages=(segment surface mesh materials simulate_indentation)
else
  expected+=(results/insertion/tip.csv)
fi
"$bin/prostasim" run -C "$case_dir" -j 2 "${stages[@]}"
# The guide pressed the tissue: a real contact force, not a guide in the air.
force=$(tail -n 1 "$case_dir/results/indentation/force.csv" | cut -d, -f3)
/usr/bin/python3 -c "import sys; f=float('$force'); sys.exit(0 if f > 10 else 1)" ||
  { echo "FAIL: final guide contact force $force mN"; exit 1; }
for f in "${expected[@]}"; do
  [ -e "$case_dir/$f" ] || { echo "FAIL: $f was not built"; exit 1; }
done
again=$("$bin/prostasim" run -C "$case_dir" "${stages[@]}")
echo "$again" | grep -q "^prostasim: 0 ran, ${#stages[@]} up to date" || { echo "FAIL: rerun was not a no-op:"; echo "$again"; exit 1; }
"$bin/prostasim" status -C "$case_dir"
"$bin/prostasim" report -C "$case_dir"
grep -q "mesh/mesh_quality.json" "$case_dir/report.html" || { echo "FAIL: report lacks the mesh quality"; exit 1; }
echo "driver end to end: OK ($case_dir)"
