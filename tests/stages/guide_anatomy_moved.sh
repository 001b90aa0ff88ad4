#!/bin/bash
# The whole case at default settings (only a coarse mesh, to keep it cheap) on a label map whose
# organs are far from the phantom's coordinates: the default phantom moved 80 mm and rotated 30
# degrees about an oblique axis by rewriting its NIfTI affine (sform and qform, with nibabel), the
# markers moved with it. `prostasim init --labels` then `run` (segment, mesh, materials, both
# simulations): the guide must be placed from the anatomy, find the rectal wall (contacts > 0,
# force > 0), push the markers toward the moved prostate (in world coordinates), and the needle
# must go from the guide toward the moved prostate. The phantom's fixed pose would miss by 80 mm.
set -euo pipefail
BIN="$PROSTASIM_BIN_DIR"
SRC="$PROSTASIM_SOURCE_DIR"
W="$PROSTASIM_WORK_DIR/guide_anatomy_moved"
rm -rf "$W" && mkdir -p "$W" && cd "$W"
PY=/usr/bin/python3
fail() { echo "FAIL: $*"; exit 1; }
export PROSTASIM_QUIET=1

"$BIN/prostasim-phantom" --out-dir phantom > phantom.log 2>&1 || { cat phantom.log; fail "phantom"; }

# The moved map: world = R * phantom_world + t, the voxels untouched.
$PY - <<'PY' || fail "moving the phantom"
import csv, json
import nibabel as nib, numpy as np
axis = np.array([1.0, 0.5, 0.3]); axis /= np.linalg.norm(axis)
a = np.radians(30.0)
K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
R = np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K
t = np.array([60.0, -40.0, 34.64])
T = np.eye(4); T[:3, :3] = R; T[:3, 3] = t
img = nib.load("phantom/labels.nii.gz")
moved = nib.Nifti1Image(np.asanyarray(img.dataobj), T @ img.affine, img.header)
moved.set_sform(T @ img.affine, code=2)
moved.set_qform(T @ img.affine, code=1)
nib.save(moved, "moved_labels.nii.gz")
back = nib.load("moved_labels.nii.gz")
assert np.allclose(back.get_sform(), T @ img.affine, atol=1e-4) and np.allclose(back.get_qform(), T @ img.affine, atol=1e-3)
with open("phantom/markers.csv") as f, open("moved_markers.csv", "w", newline="") as g:
    w = csv.writer(g); w.writerow(["marker", "x_mm", "y_mm", "z_mm"])
    for r in csv.DictReader(f):
        x = R @ np.array([float(r[k]) for k in ("x_mm", "y_mm", "z_mm")]) + t
        w.writerow([r["marker"]] + [f"{v:.6f}" for v in x])
geo = json.load(open("phantom/phantom.json"))["geometry"]
json.dump({"R": R.tolist(), "t": t.tolist(),
           "axis_point_mm": (R @ np.array(geo["rectal_axis_point_mm"]) + t).tolist(),
           "axis_direction": (R @ np.array(geo["rectal_axis_direction"])).tolist(),
           "prostate_centre_mm": (R @ np.array(geo["prostate_centre_mm"]) + t).tolist(),
           "anterior": (R @ np.array([0.0, 1.0, 0.0])).tolist()}, open("moved.json", "w"))
PY

"$BIN/prostasim" init case --labels moved_labels.nii.gz --label-table "$SRC/data/label_tables/phantom.csv" \
  --markers moved_markers.csv > init.log 2>&1 || { cat init.log; fail "init"; }
# Default settings except a coarse mesh (the test's cost), and no field output.
cat >> case/pipeline.toml <<'EOF'

[stages.mesh.parameters]
target_tets = 15000
facet_size_mm = 8.0
facet_distance_mm = 2.5

[stages.simulate_indentation.parameters]
vtu_every = 0
EOF
"$BIN/prostasim" run -C case simulate_indentation simulate_insertion > run.log 2>&1 || { tail -40 run.log; fail "run"; }
grep -h "guide pose" case/logs/simulate_*.log || fail "the pose was not printed"

$PY - <<'PY' || fail "guide, markers or needle"
import csv, json
import numpy as np
m = json.load(open("moved.json"))
R, anterior = np.array(m["R"]), np.array(m["anterior"])
s = json.load(open("case/results/indentation/summary.json"))
pose = s["guide"]["pose"]
print("pose:", pose["source"], np.round(pose["axis_point_mm"], 2), np.round(pose["axis_direction"], 3),
      np.round(pose["travel_direction"], 3))
assert pose["source"] == "anatomy", pose
# The anatomy's axis is the moved phantom's rectal axis (within the mesh's facets) ...
a, p = np.array(pose["axis_direction"]), np.array(pose["axis_point_mm"])
assert a @ np.array(m["axis_direction"]) > 0.99, a
d = p - np.array(m["axis_point_mm"])
assert np.linalg.norm(d - (d @ a) * a) < 3.0, ("axis off the moved rectal axis", d)
# ... and it travels anteriorly in the moved frame.
assert np.array(pose["travel_direction"]) @ anterior > 0.98, pose["travel_direction"]
g = s["guide"]
print("guide: final force", g["final_contact_force_mN"], "mN, contacts", g["final_active_contacts"])
assert g["final_contact_force_mN"] > 0 and g["final_active_contacts"] > 0, g
assert not any("never pressed" in w for w in s["warnings"]), s["warnings"]
# Markers: at their moved positions, pushed toward the moved prostate (world coordinates).
rows = list(csv.DictReader(open("case/results/indentation/markers.csv")))
end = max(float(r["time_s"]) for r in rows)
final = [r for r in rows if float(r["time_s"]) == end]
ref = {int(r["marker"]): np.array([float(r[k]) for k in ("x_mm", "y_mm", "z_mm")]) for r in csv.DictReader(open("moved_markers.csv"))}
disp = {int(r["marker"]): np.array([float(r[k]) for k in ("dx_mm", "dy_mm", "dz_mm")]) for r in final}
for r in final:
    x = np.array([float(r[k]) for k in ("x_mm", "y_mm", "z_mm")])
    assert np.linalg.norm(x - disp[int(r["marker"])] - ref[int(r["marker"])]) < 1e-3, r
moving = {k: v for k, v in disp.items() if np.linalg.norm(v) > 0.1}
print("marker displacement (mm):", {k: round(float(np.linalg.norm(v)), 3) for k, v in disp.items()})
assert len(moving) >= 4, disp
mean = sum(moving.values()) / len(moving)
assert mean @ anterior / np.linalg.norm(mean) > 0.8, ("markers do not move anteriorly in the moved frame", mean)
# The needle: from the guide toward the moved prostate.
ins = json.load(open("case/results/insertion/summary.json"))
npose = ins["needle"]["pose"]
tips = list(csv.DictReader(open("case/results/insertion/tip.csv")))
first = np.array([float(tips[0][k]) for k in ("x_mm", "y_mm", "z_mm")])
last = np.array([float(tips[-1][k]) for k in ("x_mm", "y_mm", "z_mm")])
path = np.array([[float(r[k]) for k in ("x_mm", "y_mm", "z_mm")] for r in tips])
closest = np.linalg.norm(path - np.array(m["prostate_centre_mm"]), axis=1).min()
print("needle:", npose["source"], "tip", np.round(first, 1), "->", np.round(last, 1),
      "passes", round(float(closest), 2), "mm from the moved prostate centre")
assert ins["guide"]["pose"]["source"] == "anatomy"
assert np.linalg.norm(last - first) > 40, "the needle did not advance"
assert (last - first) @ anterior / np.linalg.norm(last - first) > 0.9, "needle not anterior in the moved frame"
assert closest < 10.0, "the needle misses the moved prostate"
print("guide_anatomy_moved: OK")
PY
