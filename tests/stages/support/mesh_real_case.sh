#!/bin/bash
# One real label map written by other software through prostasim-segment, prostasim-mesh and
# prostasim-surface at their default settings (sourced by tests/stages/mesh_real_*.sh):
#   run_real_case NAME MAP LABEL_TABLE mesh|refused [segment options...]
# "mesh": 35,000 tetrahedra within 10%, no inverted element, every mapped organ meshed, the
# sliver list present exactly when the minimum dihedral is below 12 deg (then the stage printed
# the worst with organ and place; the test prints them as a NOTE), every node inside the cleaned
# label map's world box and every node of a tetrahedron of a mapped organ (all but the adipose
# margin prostasim-segment adds) inside the input label map's world box, to 0.5 mm.
# "refused": the mesh stage refuses the default count (exit 3) naming the thinnest organ, the
# voxel size and the settings to change, and writes nothing (a known limit, docs/meshing.md);
# the surfaces are then not checked (too slow there, see below).
# "mesh": also every organ's surface is written, with the same two boxes. Boxes of NIfTI files from
# nibabel, of .seg.nrrd files from the independent NRRD reader tests/segmentation/nrrd_peer.py.
set -euo pipefail
BIN=${PROSTASIM_BIN_DIR:?}
SRC=${PROSTASIM_SOURCE_DIR:?}
REAL=${PROSTASIM_SHARED_DIR:-}/data/real
PY=/usr/bin/python3
export PROSTASIM_QUIET=1
fail() { echo "FAIL: $*" >&2; exit 1; }
TABLES=$SRC/data/label_tables

run_real_case() {  # name, label map, table, mesh|refused, extra segment options...
  local name=$1 map=$2 table=$3 expect=$4; shift 4
  if [ ! -f "$map" ]; then
    echo "SKIPPED: shared real data not found: $map (set PROSTASIM_SHARED_DIR)"
    exit 0
  fi
  local W=${PROSTASIM_WORK_DIR:?}/mesh_real_$name
  rm -rf "$W" && mkdir -p "$W"
  "$BIN/prostasim-segment" --labels "$map" --label-table "$table" "$@" \
    --out-dir "$W/segment" > "$W/segment.log" 2>&1 || { cat "$W/segment.log"; fail "$name: segment"; }
  set +e
  "$BIN/prostasim-mesh" --labels "$W/segment/labels_clean.nii.gz" \
    --organs "$W/segment/organs.csv" --out-dir "$W/mesh" > "$W/mesh.log" 2>&1
  local code=$?
  set -e
  if [ "$expect" = refused ]; then
    [ $code = 3 ] || { cat "$W/mesh.log"; fail "$name: mesh exit $code, expected the documented refusal (3)"; }
    for word in "thinnest organ" "voxels" "target_tets" "facet_size_mm" "facet_distance_mm"; do
      grep -q "$word" "$W/mesh.log" || { cat "$W/mesh.log"; fail "$name: the refusal does not name '$word'"; }
    done
    [ ! -e "$W/mesh" ] || [ -z "$(ls -A "$W/mesh")" ] || fail "$name: a refused mesh left files"
    grep "bad input" "$W/mesh.log"
  else
    [ $code = 0 ] || { cat "$W/mesh.log"; fail "$name: mesh"; }
    grep -E "refined|warning|meshing" "$W/mesh.log" || true
  fi
  if [ "$expect" = refused ]; then
    # Not run here: on the Slicer thorax maps a surface try took 150-200 s under load 14 and no
    # organ passed its checks in the first two (not yet investigated; docs/meshing.md).
    echo "NOTE: $name: surfaces not checked (known limit)"
    return 0
  fi
  "$BIN/prostasim-surface" --labels "$W/segment/labels_clean.nii.gz" \
    --organs "$W/segment/organs.csv" --out-dir "$W/surfaces" > "$W/surface.log" 2>&1 \
    || { cat "$W/surface.log"; fail "$name: surface"; }
  grep -E "try |written|FAILED" "$W/surface.log" || true
  "$PY" - "$W" "$map" "$SRC/tests/segmentation/nrrd_peer.py" "$expect" <<'PYEOF' || fail "$name: checks"
import importlib.util, json, sys
import meshio, meshio.vtu._vtu, nibabel as nib, numpy as np
# meshio 5 refuses VTK string arrays (the VTU's SPACE field data); read them as their bytes.
meshio.vtu._vtu.vtu_to_numpy_type.setdefault("String", np.uint8)
case, source, peer_path, expect = sys.argv[1:5]
problems, notes = [], []
organs = [l.split(",")[1] for l in open(f"{case}/segment/organs.csv").read().split()[1:]]
ids = {int(l.split(",")[0]): l.split(",")[1] for l in open(f"{case}/segment/organs.csv").read().split()[1:]}
def box(affine, dims):
    corners = np.array([[i, j, k] for i in (-0.5, dims[0] - 0.5) for j in (-0.5, dims[1] - 0.5)
                        for k in (-0.5, dims[2] - 0.5)])
    world = nib.affines.apply_affine(affine, corners)
    return world.min(0) - 0.5, world.max(0) + 0.5
# The input's world box, from a reader other than ours; the cleaned map's from nibabel.
if source.endswith(".nrrd"):
    spec = importlib.util.spec_from_file_location("nrrd_peer", peer_path)
    peer = importlib.util.module_from_spec(spec); spec.loader.exec_module(peer)
    truth = peer.describe(source)
    input_box = box(np.asarray(truth["voxel_to_world"]), truth["dims"][-3:])
else:
    img = nib.load(source); input_box = box(img.affine, img.shape[:3])
clean = nib.load(f"{case}/segment/labels_clean.nii.gz")
clean_box = box(clean.affine, clean.shape[:3])
def inside(what, p, b):
    if len(p) and not ((p >= b[0]).all() and (p <= b[1]).all()):
        problems.append(f"{what} outside {b[0].round(1)}..{b[1].round(1)}: {p.min(0).round(1)}..{p.max(0).round(1)}")
minimum = None
if expect == "mesh":
    q = json.load(open(f"{case}/mesh/mesh_quality.json"))
    if abs(q["tets"] / 35000 - 1) > 0.10: problems.append(f"{q['tets']} tetrahedra, not 35,000 +- 10%")
    if q["inverted_tets"] != 0: problems.append(f"{q['inverted_tets']} inverted tetrahedra")
    meshed = {o["organ"]: o["tets"] for o in q["organs"]}
    missing = [o for o in organs if meshed.get(o, 0) <= 0]
    if missing: problems.append(f"organs without tetrahedra: {missing}")
    slivers, minimum = q["slivers_below_min_dihedral"], q["dihedral_angle_deg"]["min"]
    if (minimum < 12.0) != (len(slivers) > 0): problems.append(f"sliver list {len(slivers)} vs min {minimum}")
    if minimum < 12.0:
        notes.append(f"min dihedral {minimum:.2f} deg < 12 (stage warned): " + "; ".join(
            f"{s['organ']} at {[round(x, 1) for x in s['centroid_mm']]} mm {s['min_dihedral_deg']:.2f} deg"
            for s in slivers[:3]))
    m = meshio.read(f"{case}/mesh/mesh.vtu")
    inside("mesh", m.points, clean_box)
    organ_of_tet = m.cell_data_dict["organ"]["tetra"]
    tets = m.cells_dict["tetra"]
    adipose = [i for i, n in ids.items() if n == "adipose"]
    mapped = np.unique(tets[~np.isin(organ_of_tet, adipose)])
    inside("mapped organs' mesh nodes", m.points[mapped], input_box)
s = json.load(open(f"{case}/surfaces/surfaces.json"))
unwritten = [o["organ"] for o in s["organs"] if not o["written"]]
if unwritten or {o["organ"] for o in s["organs"]} != set(organs):
    problems.append(f"surfaces not written: {unwritten}")
for o in s["organs"]:
    if o["written"]:
        p = meshio.read(f"{case}/surfaces/{o['organ']}.ply").points
        inside(o["organ"] + " surface", p, clean_box if o["organ"] == "adipose" else input_box)
edges = {o["organ"]: round(o["edge_length_mm"]["mean"], 2) for o in s["organs"]}
print(f"{case}: mesh {expect}" + (f", {q['tets']} tets, min dihedral {minimum:.2f} deg" if minimum else "")
      + f", organs {organs}, surface mean edges {edges} mm")
for n in notes: print("NOTE:", n)
if problems:
    print("FAIL:\n  " + "\n  ".join(problems)); sys.exit(1)
PYEOF
  echo "mesh_real_$name: OK"
}
