#!/usr/bin/env bash
# A label map holding a block of tissue detached from the body (3 voxels of 0 between them):
# prostasim-mesh on it refuses (exit 3, nothing written) naming both pieces with their
# tetrahedra, organs and centroids (the voxel boxes' centres, from the affine) and the
# segmentation; prostasim-segment removes the block (reported) and the mesh of its map is one
# piece (checked with meshio, faces counted independently of the stage). A mesh made elsewhere
# (gmsh: two disjoint boxes) is refused by prostasim-materials, before anything is simulated.
set -euo pipefail
BIN=${PROSTASIM_BIN_DIR:?}
W=${PROSTASIM_WORK_DIR:?}/mesh_detached_piece
PY=/usr/bin/python3
rm -rf "$W" && mkdir -p "$W"
cd "$W"
export PROSTASIM_QUIET=1
fail() { echo "FAIL: $*" >&2; exit 1; }

"$PY" - <<'PYEOF'
import nibabel as nib, numpy as np
d = np.zeros((24, 16, 16), np.int16)
d[2:12, 2:14, 2:14] = 1    # the body: adipose (centre (-7, 5, 45) mm)
d[5:9, 5:11, 5:11] = 2     # around a prostate
d[15:22, 4:12, 4:12] = 1   # a detached adipose block, 448 voxels (centre (16, 5, 45) mm)
affine = np.diag([2.0, 2.0, 2.0, 1.0])
affine[:3, 3] = [-20, -10, 30]
nib.save(nib.Nifti1Image(d, affine), "two_pieces.nii.gz")
PYEOF
printf 'id,organ,kind\n1,adipose,soft\n2,prostate,soft\n' > organs.csv

set +e
"$BIN/prostasim-mesh" --labels two_pieces.nii.gz --organs organs.csv --out-dir refused \
  --target-tets 3000 > refused.log 2> refused.err
code=$?
set -e
cat refused.err
[ $code = 3 ] || fail "a mesh in two pieces must exit 3, got $code"
[ ! -e refused ] || fail "a refused mesh must leave no output"
for words in "two_pieces.nii.gz" "2 separate pieces" "(adipose+prostate) at (-7.0, 5.0, 45.0) mm" \
             "(adipose) at (16.0, 5.0, 45.0) mm" "segmentation"; do
  grep -qF "$words" refused.err || fail "the refusal must say: $words"
done

"$BIN/prostasim-segment" --labels two_pieces.nii.gz --organs organs.csv --out-dir segment \
  > segment.log 2> segment.err
grep -q "removed 1 piece of the label map detached from the body (448 voxels, 3.58 cm^3" segment.err \
  || { cat segment.err; fail "segment must name the removed piece on stderr"; }
"$BIN/prostasim-mesh" --labels segment/labels_clean.nii.gz --organs organs.csv --out-dir mesh \
  --target-tets 3000 > mesh.log || fail "the map of one body must mesh"
"$PY" - <<'PYEOF'
import json
import meshio, numpy as np
detached = json.load(open("segment/segmentation.json"))["cleaning"]["detached_pieces_removed"]
assert detached == {"count": 1, "voxels": 448, "volume_cm3": 3.584, "organs": ["adipose"]}, detached
m = meshio.read("mesh/mesh.msh")
tets = np.vstack([c.data for c in m.cells if c.type == "tetra"])
# Face-connected pieces by union-find over shared sorted node triples.
parent = list(range(len(tets)))
def root(t):
    while parent[t] != t:
        parent[t] = parent[parent[t]]
        t = parent[t]
    return t
owner = {}
for t, tet in enumerate(tets):
    for skip in range(4):
        face = tuple(sorted(np.delete(tet, skip)))
        if face in owner:
            a, b = root(t), root(owner[face])
            parent[max(a, b)] = min(a, b)
        else:
            owner[face] = t
pieces = len({root(t) for t in range(len(tets))})
assert pieces == 1, pieces
print("mesh_detached_piece: one piece,", len(tets), "tetrahedra")
PYEOF
"$PY" - <<'PYEOF'
import gmsh
gmsh.initialize()
gmsh.option.setNumber("General.Terminal", 0)
gmsh.model.add("two_boxes")
a = gmsh.model.occ.addBox(0, 0, 0, 10, 10, 10)
b = gmsh.model.occ.addBox(30, 0, 0, 5, 5, 5)
gmsh.model.occ.synchronize()
gmsh.model.setPhysicalName(3, gmsh.model.addPhysicalGroup(3, [a, b], 1), "adipose")
gmsh.option.setNumber("Mesh.MeshSizeMax", 4)
gmsh.model.mesh.generate(3)
gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
gmsh.write("two_boxes.msh")
gmsh.model.add("one_box")
gmsh.model.occ.addBox(0, 0, 0, 10, 10, 10)
gmsh.model.occ.synchronize()
gmsh.model.setPhysicalName(3, gmsh.model.addPhysicalGroup(3, [1], 1), "adipose")
gmsh.model.mesh.generate(3)
gmsh.write("one_box.msh")
gmsh.finalize()
PYEOF
printf '{"node_index_base": 0, "sets": {"outer_boundary": [0]}}\n' > two_boxes_sets.json
set +e
"$BIN/prostasim-materials" --mesh two_boxes.msh --node-sets two_boxes_sets.json --organs organs.csv \
  --output two_boxes_model.json > materials.log 2> materials.err
code=$?
set -e
cat materials.err
[ $code = 3 ] || fail "materials on a mesh in two pieces must exit 3, got $code"
[ ! -e two_boxes_model.json ] || fail "a refused mesh must leave no model"
for words in "two_boxes.msh" "2 separate pieces" "(adipose) at (5.0, 5.0, 5.0) mm" "(adipose) at (32.5, 2.5, 2.5) mm"; do
  grep -qF "$words" materials.err || fail "the materials refusal must say: $words"
done

# A model made elsewhere (or edited by hand) that points at a mesh in two pieces: the simulate
# stage refuses it when it loads the model (exit 3, naming the pieces), not as an unconstrained
# rigid motion in the factorisation.
"$BIN/prostasim-materials" --mesh one_box.msh --node-sets two_boxes_sets.json --organs organs.csv \
  --output one_box_model.json > one_box_materials.log 2>&1 || fail "materials on one box must pass"
sed 's/one_box\.msh/two_boxes.msh/' one_box_model.json > edited_model.json
grep -q two_boxes.msh edited_model.json || fail "the edited model must point at two_boxes.msh"
set +e
"$BIN/prostasim-simulate" --model edited_model.json --scenario indentation --out-dir simulated \
  > simulate.log 2> simulate.err
code=$?
set -e
cat simulate.err
[ $code = 3 ] || fail "simulate on a model whose mesh is in two pieces must exit 3, got $code"
for words in "two_boxes.msh" "2 separate pieces" "(adipose) at (32.5, 2.5, 2.5) mm"; do
  grep -qF "$words" simulate.err || fail "the simulate refusal must say: $words"
done
echo "mesh_detached_piece: OK"
