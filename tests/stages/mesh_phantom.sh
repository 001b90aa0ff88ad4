#!/usr/bin/env bash
# prostasim-mesh on the default phantom: target count, quality, files that gmsh and meshio accept,
# node sets; bad input leaves no output behind.
set -euo pipefail
BIN=${PROSTASIM_BIN_DIR:?}
WORK=${PROSTASIM_WORK_DIR:?}/mesh_phantom
PY=/usr/bin/python3
rm -rf "$WORK" && mkdir -p "$WORK"
cd "$WORK"
fail() { echo "FAIL: $*" >&2; exit 1; }

"$BIN/prostasim-phantom" --out-dir phantom > phantom.log
"$BIN/prostasim-mesh" --labels phantom/labels.nii.gz --organs phantom/organs.csv --out-dir mesh \
  > mesh.log 2>&1 || { cat mesh.log; fail "prostasim-mesh failed"; }
for f in mesh.msh mesh.vtu node_sets.json mesh_quality.json mesh_quality.txt; do
  [[ -s mesh/$f ]] || fail "missing mesh/$f"
done
ls -a mesh | grep -q '\.tmp' && fail "temporary file left in mesh/"

# gmsh as an independent reader: no error, no negative volume (its exit code is 0 regardless).
gmsh mesh/mesh.msh -check > gmsh_check.log 2>&1 || true
grep -q "Info" gmsh_check.log || fail "gmsh did not run: $(cat gmsh_check.log)"
grep -qi "error" gmsh_check.log && fail "gmsh -check reports an error: $(grep -i error gmsh_check.log)"
grep -qi "negative volume" gmsh_check.log && fail "gmsh -check reports negative volumes"

# Quality figures and meshio on both files, against the quality report.
$PY - mesh <<'PYEOF' || fail "quality / meshio checks"
import json, sys, meshio, meshio.vtu._vtu, numpy as np
import xml.etree.ElementTree as ET
# meshio 5 refuses VTK string arrays (the VTU's SPACE field data): read them as their bytes.
meshio.vtu._vtu.vtu_to_numpy_type.setdefault("String", np.uint8)
d = sys.argv[1]
q = json.load(open(f"{d}/mesh_quality.json"))
assert abs(q["tets"] - 35000) <= 3500, q["tets"]
assert q["inverted_tets"] == 0
# The documented minimum (the perturber's sliver bound is 12 deg since 2026-12-23; measured 12.0005).
assert q["dihedral_angle_deg"]["min"] >= 12.0, q["dihedral_angle_deg"]
names = {o["organ"]: o for o in q["organs"]}
assert set(names) == {"adipose", "prostate", "bladder", "rectal_wall", "pubic_bone", "spine"}, names
for o in q["organs"]:
    assert o["tets"] > 0, o
    if o["voxel_volume_mm3"] > 10000:
        assert abs(o["volume_error_relative"]) < 0.03, o
for path, key in ((f"{d}/mesh.msh", "gmsh:physical"), (f"{d}/mesh.vtu", "organ")):
    m = meshio.read(path)
    organ = m.cell_data_dict[key]["tetra"]
    assert len(m.points) == q["nodes"] and len(organ) == q["tets"], path
    for o in q["organs"]:
        assert (organ == o["id"]).sum() == o["tets"], (path, o["organ"])
    t = m.cells_dict["tetra"]; p = m.points[t]
    vol = np.einsum("ij,ij->i", p[:, 1] - p[:, 0], np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 0]))
    assert (vol > 0).all(), path
m = meshio.read(f"{d}/mesh.msh")
groups = {"outer_boundary", "rectal_lumen", "rigid:pubic_bone", "rigid:spine"}
assert set(m.field_data) == set(names) | groups, m.field_data
s = json.load(open(f"{d}/node_sets.json"))["sets"]
for k in ("rigid:pubic_bone", "rigid:spine", "outer_boundary", "rectal_lumen"):
    assert len(s[k]) > 10, k
# SPACE=RAS in the VTU's field data (Python's XML parser, then meshio), as 3D Slicer reads it.
grid = ET.parse(f"{d}/mesh.vtu").getroot().find("UnstructuredGrid")
space = [a for a in grid.find("FieldData") if a.get("Name") == "SPACE"]
assert len(space) == 1 and space[0].get("type") == "String", space
assert bytes(meshio.read(f"{d}/mesh.vtu").field_data["SPACE"]).rstrip(b"\0") == b"RAS"
# The simulation memory estimate, in MiB: prostasim-simulate --mode dynamic on this mesh peaked at
# 630 MiB (docs/benchmarks/meshing.md).
assert abs(q["simulate_peak_memory_estimate_mib"] / 630 - 1) < 0.10, q["simulate_peak_memory_estimate_mib"]
print("mesh ok:", q["tets"], "tets, min dihedral", round(q["dihedral_angle_deg"]["min"], 2))
PYEOF

# Boundary surface groups in mesh.msh, read by gmsh's own Python API: triangles only, and their
# nodes are the node sets' (outer boundary and lumen exactly; a bone's surface inside its set).
$PY - mesh <<'PYEOF' || fail "mesh.msh surface groups"
import json, sys, gmsh
d = sys.argv[1]
sets = json.load(open(f"{d}/node_sets.json"))["sets"]
gmsh.initialize(); gmsh.option.setNumber("General.Terminal", 0); gmsh.open(f"{d}/mesh.msh")
found = {}
for dim, tag in gmsh.model.getPhysicalGroups(2):
    name = gmsh.model.getPhysicalName(dim, tag)
    nodes, _ = gmsh.model.mesh.getNodesForPhysicalGroup(dim, tag)
    for entity in gmsh.model.getEntitiesForPhysicalGroup(dim, tag):
        types, _, _ = gmsh.model.mesh.getElements(dim, entity)
        assert list(types) == [2], (name, types)  # 3-node triangles
    found[name] = {int(n) - 1 for n in nodes}
gmsh.finalize()
assert set(found) == {"outer_boundary", "rectal_lumen", "rigid:pubic_bone", "rigid:spine"}, found.keys()
for name in ("outer_boundary", "rectal_lumen"):
    assert found[name] == set(sets[name]), name
for name in ("rigid:pubic_bone", "rigid:spine"):
    assert found[name] and found[name] < set(sets[name]), name
print("surface groups:", {k: len(v) for k, v in found.items()})
PYEOF

# Bad input: a clear message naming the setting or the problem, the right exit code, no output.
expect_failure() {  # code, text, out-dir, args...
  local code=$1 text=$2 out=$3; shift 3
  set +e; "$BIN/prostasim-mesh" "$@" --out-dir "$out" > bad.log 2>&1; local rc=$?; set -e
  [[ $rc == "$code" ]] || { cat bad.log; fail "expected exit $code, got $rc for $*"; }
  grep -q "$text" bad.log || { cat bad.log; fail "message does not name '$text'"; }
  [[ ! -e $out ]] || [[ -z $(ls -A "$out") ]] || fail "output left in $out"
}
expect_failure 2 facet_size_mm bad1 --labels phantom/labels.nii.gz --organs phantom/organs.csv --facet-size-mm 1000
expect_failure 2 thin_organ_distance_factor bad1b --labels phantom/labels.nii.gz --organs phantom/organs.csv --thin-organ-distance-factor 11
# Too few tetrahedra for this anatomy: with the facet criteria chosen from the input that is the
# input's fault (3); with the user's own facet criteria, a setting to change (2).
expect_failure 3 "thinnest organ" bad2 --labels phantom/labels.nii.gz --organs phantom/organs.csv --target-tets 2000
expect_failure 2 "pipeline.toml \[stages.mesh.parameters\] facet_size_mm" bad2b --labels phantom/labels.nii.gz --organs phantom/organs.csv --target-tets 2000 --facet-size-mm 4.5 --facet-distance-mm 1
$PY -c "
import nibabel as nib, numpy as np
im = nib.load('phantom/labels.nii.gz'); a = np.zeros(im.shape, np.int16)
nib.save(nib.Nifti1Image(a, im.affine), 'empty.nii.gz')
a = np.asarray(im.dataobj).astype(np.int16); a[a == 5] = 1; a[60, 20, 40] = 5
nib.save(nib.Nifti1Image(a, im.affine), 'tiny_bone.nii.gz')"
expect_failure 3 empty bad3 --labels empty.nii.gz --organs phantom/organs.csv
expect_failure 3 pubic_bone bad4 --labels tiny_bone.nii.gz --organs phantom/organs.csv --cell-size-mm 8 --no-optimise
# A mesh too large to simulate within the budget is refused before anything is written.
expect_failure 3 "memory_limit_mib" bad5 --labels phantom/labels.nii.gz --organs phantom/organs.csv --cell-size-mm 8 --no-optimise --memory-limit-mib 50
echo "mesh_phantom: all checks passed"
