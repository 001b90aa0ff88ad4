#!/bin/bash
# ctest-fixture: diagnose_coarse_case
# prostasim-twin --truth: `fine-mesh` makes the data on the coarse phantom's segmentation meshed
# again at >= 3x the tetrahedra (counted by meshio in the truth's mesh.msh against the model's),
# records what made the data in truth.json, puts every marker inside a tetrahedron of the fine
# mesh at its world point (barycentric coordinates computed here, 1e-9 mm), and its data differ
# from the own model's (a different discretisation of the same anatomy: by more than nothing,
# by less than a different tissue would, and truth.json's discretisation signal says so in noise
# units); a second trial reuses the kept fine model and writes
# the same bytes; `--truth same` writes the same bytes as no --truth; bad truth options exit
# 2/3 naming the option. Short push and hold, noise-free, so the whole test stays small.
source "$PROSTASIM_SOURCE_DIR/tests/stages/support/diagnose_coarse_work.sh"
diagnose_coarse_work twin_truth
rm -rf default same fine fine_again fine_mesh fine_cell fine_mesh_cell bad*
SHORT=(--travel-mm 3 --hold-s 1 --forward-time-step 0.5 --noise-free --effects "boundary_penalty=0.5" --seed 2)

run() {  # out folder, then options
  local out=$1; shift
  "$BIN/prostasim-twin" "${CASE[@]}" "${SHORT[@]}" --out-dir "$out" "$@" > "$out.log" 2>&1 || { cat "$out.log"; fail "twin $out"; }
}
run default
run same --truth same
run fine --truth fine-mesh --truth-mesh-dir fine_mesh
run fine_again --truth fine-mesh --truth-mesh-dir fine_mesh
grep -q "made earlier" fine_again.log || { cat fine_again.log; fail "the second fine-mesh trial meshed again"; }

# --truth same is today's twin: every file byte-identical to omitting --truth.
for f in markers.csv force.csv truth.json markers.mrk.json; do
  cmp -s "default/$f" "same/$f" || fail "--truth same changed $f"
  cmp -s "fine/$f" "fine_again/$f" || fail "the kept fine model gave another $f"
done

$PY - <<'PY' || fail "fine-mesh truth"
import csv, json, meshio, numpy as np
t = json.load(open("fine/truth.json"))["truth"]
assert t["kind"] == "fine-mesh", t
assert json.load(open("same/truth.json"))["truth"]["kind"] == "same"
fine = meshio.read("fine_mesh/mesh.msh"); model = meshio.read("mesh/mesh.msh")
nf, nm = len(fine.cells_dict["tetra"]), len(model.cells_dict["tetra"])
assert nf >= 3 * nm, (nf, nm)
assert t["mesh_tets"] == nf and t["model_mesh_tets"] == nm, (t, nf, nm)
assert t["mesh_seed"] != json.load(open("mesh/mesh_quality.json"))["seed"], t
assert t["marker_embedding_distance_mm_max"] <= 1e-9, t
# Every marker inside a fine tetrahedron (barycentric >= -1e-10), reconstructed to 1e-9 mm.
p, tets = fine.points, fine.cells_dict["tetra"]
markers = {r["marker"]: np.array([float(r[k]) for k in ("x_mm", "y_mm", "z_mm")])
           for r in csv.DictReader(open("phantom/markers.csv"))}
for name, x in markers.items():
    a = p[tets[:, 0]]; e = np.stack([p[tets[:, 1]] - a, p[tets[:, 2]] - a, p[tets[:, 3]] - a], axis=2)
    w = np.linalg.solve(e, (x - a)[:, :, None])[:, :, 0]
    w = np.concatenate([1 - w.sum(axis=1, keepdims=True), w], axis=1)
    inside = np.where((w >= -1e-10).all(axis=1))[0]
    assert len(inside) > 0, f"marker {name} outside the fine mesh"
    k = inside[0]
    assert np.linalg.norm(w[k] @ p[tets[k]] - x) <= 1e-9, name
# The data's markers sit at the markers' world points (the file's 5 decimals) ...
rows = list(csv.DictReader(open("fine/markers.csv")))
for r in rows:
    x = np.array([float(r[k]) for k in ("x_mm", "y_mm", "z_mm")]) - np.array([float(r[k]) for k in ("dx_mm", "dy_mm", "dz_mm")])
    assert np.abs(x - markers[r["marker"]]).max() <= 1e-5, r
# ... and differ from the own model's: another discretisation of the same tissue.
force = lambda d: float(list(csv.DictReader(open(f"{d}/force.csv")))[-1]["contact_force_mN"])
ff, fs = force("fine"), force("same")
rel = abs(ff - fs) / abs(fs)
print(f"final force: own model {fs:.2f} mN, fine-mesh truth {ff:.2f} mN ({100 * rel:.2f}%)")
# The model floor the twin reports is that difference, sampled as measured, in noise units.
floor = t["discretisation_signal"]
assert floor["force_snr"] > 1 and floor["marker_rms_mm"] > 0, floor
assert "discretisation_signal" not in json.load(open("same/truth.json"))["truth"]
assert 1e-3 < rel < 0.6, (ff, fs)  # measured: 38% (P1 tetrahedra at nu 0.495 stiffen a coarse mesh)
PY

# --truth-cell-size-mm: another seed meshed at the first truth's searched cell size, without a
# search of its own: one refinement at exactly that size, >= 3x the tetrahedra, recorded in truth.json.
cell=$($PY -c "import json; print(repr(json.load(open('fine_mesh/mesh_quality.json'))['criteria']['cell_size_mm_used']))")
run fine_cell --truth fine-mesh --truth-mesh-dir fine_mesh_cell --truth-mesh-seed 7 --truth-cell-size-mm "$cell"
grep -q "truth: meshing .* at cell size" fine_cell.log || { cat fine_cell.log; fail "the log does not say the cell size"; }
$PY - "$cell" <<'PY' || fail "fine-mesh truth at a given cell size"
import json, sys, meshio
cell = float(sys.argv[1])
searched = json.load(open("fine_mesh/mesh_quality.json"))
q = json.load(open("fine_mesh_cell/mesh_quality.json"))
assert len(searched["size_trials"]) >= 2, searched["size_trials"]  # the first truth did search
assert q["criteria"]["cell_size_mm_used"] == cell and q["criteria"]["cell_size_mm"] == cell, q["criteria"]
assert [t["cell_size_mm"] for t in q["size_trials"]] == [cell], q["size_trials"]  # one refinement, no search
assert q["seed"] == 7 != searched["seed"], (q["seed"], searched["seed"])
t = json.load(open("fine_cell/truth.json"))["truth"]
assert t["criteria"]["cell_size_mm"] == cell and t["mesh_seed"] == 7, t
nm = len(meshio.read("mesh/mesh.msh").cells_dict["tetra"])
assert t["mesh_tets"] >= 3 * nm, (t["mesh_tets"], nm)
print(f"cell size {cell:.3f} mm: searched {searched['tets']} tetrahedra (seed {searched['seed']}), given {q['tets']} (seed 7)")
PY

expect_code() {  # expected code, words the message must contain, then the twin's extra options
  local want=$1 words=$2 out=$3; shift 3
  set +e; "$BIN/prostasim-twin" "${CASE[@]}" "${SHORT[@]}" --out-dir "$out" "$@" > "$out.log" 2>&1; local rc=$?; set -e
  [ $rc -eq "$want" ] || { cat "$out.log"; fail "exit $rc instead of $want: $*"; }
  grep -q -- "$words" "$out.log" || { cat "$out.log"; fail "message lacks \"$words\": $*"; }
  [ ! -e "$out" ] || fail "the twin wrote $out on bad input"
}
expect_code 2 "give same, fine-mesh or calculix" bad1 --truth calculus
expect_code 2 "truth-tet-ratio" bad2 --truth fine-mesh --truth-tet-ratio 2
expect_code 3 "truth-labels" bad3 --truth fine-mesh --truth-labels nowhere.nii.gz
expect_code 2 "truth-cell-size-mm -1 must be >= 0" bad4 --truth fine-mesh --truth-cell-size-mm -1
echo "PASS"
