#!/usr/bin/env bash
# prostasim-surface on the default phantom: closed manifold organ surfaces that overlay the label
# map in world RAS, files that say SPACE=RAS, read back by meshio.
set -euo pipefail
BIN=${PROSTASIM_BIN_DIR:?}
WORK=${PROSTASIM_WORK_DIR:?}/surface_phantom
PY=/usr/bin/python3
rm -rf "$WORK" && mkdir -p "$WORK"
cd "$WORK"
fail() { echo "FAIL: $*" >&2; exit 1; }

"$BIN/prostasim-phantom" --out-dir phantom > phantom.log
"$BIN/prostasim-surface" --labels phantom/labels.nii.gz --organs phantom/organs.csv \
  --out-dir surfaces > surface.log 2>&1 || { cat surface.log; fail "prostasim-surface failed"; }
for organ in adipose prostate bladder rectal_wall pubic_bone spine; do
  [[ -s surfaces/$organ.stl && -s surfaces/$organ.ply ]] || fail "missing $organ surface"
  head -c 80 "surfaces/$organ.stl" | grep -q "SPACE=RAS" || fail "$organ.stl header lacks SPACE=RAS"
  grep -q "comment SPACE=RAS" "surfaces/$organ.ply" || fail "$organ.ply lacks SPACE=RAS"
done
[[ -s surfaces/surfaces.vtp && -s surfaces/surfaces.json ]] || fail "missing surfaces.vtp/json"

$PY - <<'PYEOF' || fail "surface checks"
import json, meshio, nibabel as nib, numpy as np
r = json.load(open("surfaces/surfaces.json"))
# (The mean over all triangles is the adipose's, which has most of them: each organ is checked.)
# Every organ's own mean edge near 4.5 mm, recomputed from its PLY's distinct edges. The aim is
# 0.5 mm, met by five organs (4.23-4.83 mm) but not the pubic bone (3.71: a longer edge costs it
# more than its 5% of volume), so this guards 0.8 mm until it is (docs/meshing.md, known limits).
for o in r["organs"]:
    m = meshio.read(f"surfaces/{o['organ']}.ply")
    e = np.sort(np.concatenate([m.cells_dict["triangle"][:, [a, b]] for a, b in ((0, 1), (1, 2), (2, 0))]), axis=1)
    e = np.unique(e, axis=0)
    mean = np.linalg.norm(m.points[e[:, 0]] - m.points[e[:, 1]], axis=1).mean()
    assert abs(mean - 4.5) <= 0.8 and abs(mean - o["edge_length_mm"]["mean"]) < 1e-6, (o["organ"], mean)
    print(f"{o['organ']}: mean edge {mean:.2f} mm")
assert r["organs_written"] == 6 and r["organs_failed"] == 0 and "wall_s" in r and "time_s" not in r, r
im = nib.load("phantom/labels.nii.gz"); lab = np.asarray(im.dataobj)
for o in r["organs"]:
    assert o["closed"] and o["manifold"] and not o["self_intersecting"] and o["outward_oriented"], o
    if o["voxel_volume_mm3"] > 10000:
        assert abs(o["volume_error_relative"]) < 0.05, o
    # Overlay: the surface's vertex centroid sits on the organ's voxel centroid in world RAS
    # (an LPS/RAS mix-up would negate x and y).
    m = meshio.read(f"surfaces/{o['organ']}.ply")
    assert len(m.cells_dict["triangle"]) == o["triangles"]
    ijk = np.argwhere(lab == o["id"])
    voxel_centroid = (im.affine @ np.append(ijk.mean(0), 1))[:3]
    # Volume centroid of the closed surface (divergence theorem over origin-based tetrahedra).
    tri = m.points[m.cells_dict["triangle"]]
    vol = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])) / 6
    centroid = (vol[:, None] * tri.sum(1) / 4).sum(0) / vol.sum()
    assert vol.sum() > 0, o["organ"]  # outward: positive enclosed volume in RAS
    if o["organ"] != "adipose":
        assert np.linalg.norm(centroid - voxel_centroid) < 1.0, (o["organ"], centroid, voxel_centroid)
    # Every vertex lies on the organ's boundary: within a voxel of a voxel of that organ.
    inv = np.linalg.inv(im.affine)
    v = np.rint((inv @ np.c_[m.points, np.ones(len(m.points))].T)[:3].T).astype(int)
    v = np.clip(v, 0, np.array(lab.shape) - 1)
    near = np.zeros(len(v), bool)
    for di in (-1, 0, 1):
        for dj in (-1, 0, 1):
            for dk in (-1, 0, 1):
                w = np.clip(v + [di, dj, dk], 0, np.array(lab.shape) - 1)
                near |= lab[w[:, 0], w[:, 1], w[:, 2]] == o["id"]
    # With the junction curves protected every vertex where three materials meet lies on them
    # (measured: 100% for five organs, 99.95% for the adipose); unprotected, 2-3% of the
    # prostate's and bladder's vertices were more than a voxel away (docs/benchmarks/meshing.md).
    assert near.mean() > 0.995, (o["organ"], near.mean())
print("surfaces ok: mean edge", round(r["mean_edge_mm"], 2))
PYEOF
echo "surface_phantom: all checks passed"
