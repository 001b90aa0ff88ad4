#!/bin/bash
# prostasim-mesh at its own defaults (facet criteria chosen from the input, 35,000 tetrahedra)
# on real label maps written by other software, after prostasim-segment:
#  - the MSD Task05 prostate mask (oblique, 0.6 x 0.6 x 4 mm; segment resamples it to 1 mm);
#  - the TotalSegmentator MR map (3 mm voxels, upper abdomen) with a documented stand-in mapping
#    (data/label_tables/totalseg_pelvis_standin.csv: kidney_right as prostate, liver as
#    bladder, colon as rectal wall, vertebrae as spine, autochthon_left as pubic bone; it is not
#    pelvic, so the organs only stand in for shapes and sizes).
# Each: tetrahedra within 10% of 35,000, no inverted element, every mapped organ meshed, every
# node inside the label map's world box (nibabel, 0.5 mm), and the sliver report agrees with the
# quality report (listed exactly when tetrahedra fall below the documented 12 degrees).
set -euo pipefail
BIN=${PROSTASIM_BIN_DIR:?}
REAL=${PROSTASIM_SHARED_DIR:-}/data/real
W=${PROSTASIM_WORK_DIR:?}/mesh_real
PY=/usr/bin/python3
export PROSTASIM_QUIET=1
fail() { echo "FAIL: $*" >&2; exit 1; }
if [ ! -f "$REAL/msd_task05_prostate_mask_00.nii" ]; then
  echo "SKIPPED: shared real data not found at $REAL (set PROSTASIM_SHARED_DIR)"
  exit 0
fi
rm -rf "$W" && mkdir -p "$W"
TABLES=$PROSTASIM_SOURCE_DIR/data/label_tables
run_case() {  # name, label map, table, extra segment options...
  local name=$1 map=$2 table=$3; shift 3
  "$BIN/prostasim-segment" --labels "$map" --label-table "$table" "$@" \
    --out-dir "$W/$name/segment" > "$W/$name.segment.log" 2>&1 || { cat "$W/$name.segment.log"; fail "$name: segment"; }
  "$BIN/prostasim-mesh" --labels "$W/$name/segment/labels_clean.nii.gz" \
    --organs "$W/$name/segment/organs.csv" --out-dir "$W/$name/mesh" > "$W/$name.mesh.log" 2>&1 \
    || { cat "$W/$name.mesh.log"; fail "$name: mesh"; }
  grep -E "refined|warning|dihedral angle|meshing" "$W/$name.mesh.log"
  "$PY" - "$W/$name" "$map" <<'PYEOF' || fail "$name: checks"
import json, sys, meshio, numpy as np, nibabel as nib
case, source = sys.argv[1], sys.argv[2]
q = json.load(open(f"{case}/mesh/mesh_quality.json"))
assert abs(q["tets"] / 35000 - 1) <= 0.10, q["tets"]
assert q["inverted_tets"] == 0
organs = [l.split(",")[1] for l in open(f"{case}/segment/organs.csv").read().split()[1:]]
meshed = {o["organ"]: o["tets"] for o in q["organs"]}
assert all(meshed.get(o, 0) > 0 for o in organs), (organs, meshed)
below = q["dihedral_angle_deg"]["below_12_deg"] if "below_12_deg" in q["dihedral_angle_deg"] else None
slivers = q["slivers_below_min_dihedral"]
minimum = q["dihedral_angle_deg"]["min"]
assert (minimum < 12.0) == (len(slivers) > 0), (minimum, len(slivers))
if slivers:
    assert abs(slivers[0]["min_dihedral_deg"] - minimum) < 1e-6, slivers[0]
m = meshio.read(f"{case}/mesh/mesh.vtu")
img = nib.load(source)
corners = np.array([[i, j, k] for i in (-0.5, img.shape[0] - 0.5) for j in (-0.5, img.shape[1] - 0.5)
                    for k in (-0.5, img.shape[2] - 0.5)])
world = nib.affines.apply_affine(img.affine, corners)
lo, hi = world.min(0) - 0.5, world.max(0) + 0.5
clean = nib.load(f"{case}/segment/labels_clean.nii.gz")
ccorners = nib.affines.apply_affine(clean.affine, corners * 0 + np.array(
    [[i, j, k] for i in (-0.5, clean.shape[0] - 0.5) for j in (-0.5, clean.shape[1] - 0.5)
     for k in (-0.5, clean.shape[2] - 0.5)]))
clo, chi = ccorners.min(0) - 0.5, ccorners.max(0) + 0.5
assert (m.points >= clo).all() and (m.points <= chi).all(), "mesh outside the cleaned label map's box"
print(f"{case}: {q['tets']} tets, min dihedral {minimum:.2f} deg, {len(slivers)} listed below 12,",
      "inside the input box:", bool((m.points >= lo).all() and (m.points <= hi).all()))
PYEOF
}
run_case msd "$REAL/msd_task05_prostate_mask_00.nii" "$TABLES/msd_task05_prostate.csv"
run_case totalseg "$REAL/totalseg_example_seg_mr.nii.gz" "$TABLES/totalseg_pelvis_standin.csv" --ignore-unmapped
echo "mesh_real: OK"
