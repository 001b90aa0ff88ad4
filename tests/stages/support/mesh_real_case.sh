#!/bin/bash
# One real label map written by other software through prostasim-segment, prostasim-mesh and
# prostasim-surface at their default settings (sourced by tests/stages/mesh_real_*.sh):
#   run_real_case NAME MAP LABEL_TABLE [segment options...]
# Checks: 35,000 tetrahedra within 10%, no inverted element, minimum dihedral >= 12 deg (else the
# sliver list names organs and places: printed), every mapped organ meshed and its surface
# written, the sliver list present exactly when the minimum is below 12 deg, and every mesh node
# and surface vertex inside the input label map's world box (voxel extents) to 0.5 mm: NIfTI boxes
# from nibabel, .seg.nrrd boxes from the independent NRRD reader tests/segmentation/nrrd_peer.py.
set -euo pipefail
BIN=${PROSTASIM_BIN_DIR:?}
SRC=${PROSTASIM_SOURCE_DIR:?}
REAL=${PROSTASIM_SHARED_DIR:-}/data/real
PY=/usr/bin/python3
export PROSTASIM_QUIET=1
fail() { echo "FAIL: $*" >&2; exit 1; }
TABLES=$SRC/data/label_tables

run_real_case() {  # name, label map, table, extra segment options...
  local name=$1 map=$2 table=$3; shift 3
  if [ ! -f "$map" ]; then
    echo "SKIPPED: shared real data not found: $map (set PROSTASIM_SHARED_DIR)"
    exit 0
  fi
  local W=${PROSTASIM_WORK_DIR:?}/mesh_real_$name
  rm -rf "$W" && mkdir -p "$W"
  "$BIN/prostasim-segment" --labels "$map" --label-table "$table" "$@" \
    --out-dir "$W/segment" > "$W/segment.log" 2>&1 || { cat "$W/segment.log"; fail "$name: segment"; }
  "$BIN/prostasim-mesh" --labels "$W/segment/labels_clean.nii.gz" \
    --organs "$W/segment/organs.csv" --out-dir "$W/mesh" > "$W/mesh.log" 2>&1 \
    || { cat "$W/mesh.log"; fail "$name: mesh"; }
  grep -E "refined|warning|meshing" "$W/mesh.log" || true
  "$BIN/prostasim-surface" --labels "$W/segment/labels_clean.nii.gz" \
    --organs "$W/segment/organs.csv" --out-dir "$W/surfaces" > "$W/surface.log" 2>&1 \
    || { cat "$W/surface.log"; fail "$name: surface"; }
  grep -E "try |written|FAILED" "$W/surface.log" || true
  "$PY" - "$W" "$map" "$SRC/tests/segmentation/nrrd_peer.py" <<'PYEOF' || fail "$name: checks"
import importlib.util, json, sys
import meshio, meshio.vtu._vtu, nibabel as nib, numpy as np
# meshio 5 refuses VTK string arrays (the VTU's SPACE field data); read them as their bytes.
meshio.vtu._vtu.vtu_to_numpy_type.setdefault("String", np.uint8)
case, source, peer_path = sys.argv[1:4]
q = json.load(open(f"{case}/mesh/mesh_quality.json"))
problems = []
if abs(q["tets"] / 35000 - 1) > 0.10: problems.append(f"{q['tets']} tetrahedra, not 35,000 +- 10%")
if q["inverted_tets"] != 0: problems.append(f"{q['inverted_tets']} inverted tetrahedra")
organs = [l.split(",")[1] for l in open(f"{case}/segment/organs.csv").read().split()[1:]]
meshed = {o["organ"]: o["tets"] for o in q["organs"]}
missing = [o for o in organs if meshed.get(o, 0) <= 0]
if missing: problems.append(f"organs without tetrahedra: {missing}")
slivers, minimum = q["slivers_below_min_dihedral"], q["dihedral_angle_deg"]["min"]
if (minimum < 12.0) != (len(slivers) > 0): problems.append(f"sliver list {len(slivers)} vs min {minimum}")
if minimum < 12.0:
    problems.append(f"min dihedral {minimum:.2f} deg < 12; worst: " + "; ".join(
        f"{s['organ']} at {[round(x, 1) for x in s['centroid_mm']]} mm {s['min_dihedral_deg']:.2f} deg"
        for s in slivers[:3]))
s = json.load(open(f"{case}/surfaces/surfaces.json"))
unwritten = [o["organ"] for o in s["organs"] if not o["written"]]
if unwritten or {o["organ"] for o in s["organs"]} != set(organs):
    problems.append(f"surfaces not written: {unwritten}")
# The input's world box, from a reader other than ours.
if source.endswith(".nrrd"):
    spec = importlib.util.spec_from_file_location("nrrd_peer", peer_path)
    peer = importlib.util.module_from_spec(spec); spec.loader.exec_module(peer)
    truth = peer.describe(source)
    dims, affine = truth["dims"], np.asarray(truth["voxel_to_world"])
else:
    img = nib.load(source); dims, affine = img.shape[:3], img.affine
corners = np.array([[i, j, k] for i in (-0.5, dims[0] - 0.5) for j in (-0.5, dims[1] - 0.5)
                    for k in (-0.5, dims[2] - 0.5)])
world = nib.affines.apply_affine(affine, corners)
lo, hi = world.min(0) - 0.5, world.max(0) + 0.5
points = {"mesh": meshio.read(f"{case}/mesh/mesh.vtu").points}
for o in s["organs"]:
    if o["written"]: points[o["organ"] + " surface"] = meshio.read(f"{case}/surfaces/{o['organ']}.ply").points
for what, p in points.items():
    if not ((p >= lo).all() and (p <= hi).all()):
        problems.append(f"{what} outside the input's world box {lo.round(1)}..{hi.round(1)}: "
                        f"{p.min(0).round(1)}..{p.max(0).round(1)}")
edges = {o["organ"]: round(o["edge_length_mm"]["mean"], 2) for o in s["organs"]}
print(f"{case}: {q['tets']} tets, min dihedral {minimum:.2f} deg, organs {organs}, "
      f"surface mean edges {edges} mm")
if problems:
    print("FAIL:\n  " + "\n  ".join(problems)); sys.exit(1)
PYEOF
  echo "mesh_real_$name: OK"
}
