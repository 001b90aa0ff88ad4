#!/bin/bash
# ctest-fixture: phantom_case
# The insertion chain on the default phantom: phantom -> segment -> mesh -> materials ->
# simulate --scenario insertion (guide fixed on the rectal wall, 1 mm Nitinol needle, 60 mm at
# 1 mm/s, 1 s steps). Checks tip.csv (columns, depth reaching 60 mm, the tip on the insertion
# axis within the bevel plane, tip advancing ~1 mm per step), needle.csv, the VTU series and the
# summary (constraint residual), and bad input (a needle starting inside the tissue: exit 3).
source "$PROSTASIM_SOURCE_DIR/tests/stages/support/phantom_case_work.sh"
phantom_case_work simulate_insertion copy

"$BIN/prostasim-simulate" --model model/model.json --scenario insertion --out-dir results/insertion \
  > insertion.log 2>&1 || { cat insertion.log; fail "simulate insertion"; }
grep -E "steps in|needle:" insertion.log

$PY - <<'PY' || fail "insertion outputs"
import csv, json, math
import meshio, meshio.vtu._vtu, numpy
# meshio 5 refuses VTK string arrays (our VTUs' SPACE field data): read them as their bytes.
meshio.vtu._vtu.vtu_to_numpy_type.setdefault("String", numpy.uint8)
def rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))
t = rows("results/insertion/tip.csv")
assert list(t[0].keys())[:5] == ["time_s", "depth_mm", "x_mm", "y_mm", "z_mm"], t[0].keys()
assert abs(float(t[-1]["depth_mm"]) - 60.0) < 1e-9, t[-1]
s = json.load(open("results/insertion/summary.json"))
# The needle's axis: the guide's travel from the anatomy's pose (across the rectal axis, toward
# the prostate centroid: anterior on the default phantom).
pose = s["needle"]["pose"]
axis = pose["axis"]
assert pose["source"] == "the guide's travel direction" and axis[1] > 0.99, pose
dot = lambda u, v: sum(p * q for p, q in zip(u, v))
tip = [[float(r[k]) for k in ("x_mm", "y_mm", "z_mm")] for r in t]
along = [dot(p, axis) for p in tip]
gap = 1.0 - float(t[1]["depth_mm"])  # the first 1 mm step: gap to the wall, then cutting
# Each step advances the tip by more than half of its travel: 1 mm, the last what is left of the
# 60 mm depth after the gap (0.44 mm on the curved contact points, which place the guide 0.14 mm
# nearer the wall than facets did).
travel = [min(1.0, 60.0 + gap - k) for k in range(len(along) - 1)]
advance = [b - a for a, b in zip(along, along[1:])]
assert all(d > 0.5 * c for d, c in zip(advance, travel)), ("the tip advances along the needle axis every step", advance, travel)
assert abs((along[-1] - along[0]) - (60.0 + gap)) < 0.5, (along[0], along[-1], gap)
# Bevel side +z: the tip turns toward +z (across the axis) and stays in the bevel plane (the
# axis and that side), within 5 % of the deflection.
side = [0.0 - axis[2] * axis[0], 0.0 - axis[2] * axis[1], 1.0 - axis[2] * axis[2]]
side = [c / math.sqrt(dot(side, side)) for c in side]
normal = [axis[1] * side[2] - axis[2] * side[1], axis[2] * side[0] - axis[0] * side[2], axis[0] * side[1] - axis[1] * side[0]]
offset = [[q - p for p, q in zip(tip[0], x)] for x in tip]
deflection = dot(offset[-1], side)
assert deflection > 0, (offset[-1], axis)
assert max(abs(dot(o, normal)) for o in offset) < 0.05 * deflection + 1e-3, (deflection, axis)
n = s["needle"]
assert n["worst_constraint_residual_mm"] < 1e-3, n
assert n["final_depth_mm"] == 60.0
assert s["gauss_seidel"]["unconverged_steps"] == 0, s["gauss_seidel"]
shape = rows("results/insertion/needle.csv")
assert list(shape[0].keys()) == ["time_s", "node", "x_mm", "y_mm", "z_mm"]
nodes = len({r["node"] for r in shape})
assert nodes == 41 and len(shape) == nodes * len(t), (nodes, len(shape), len(t))
m = meshio.read("results/insertion/fields/" + sorted(__import__("os").listdir("results/insertion/fields"))[-1])
assert "displacement_mm" in m.point_data
print("insertion outputs ok: tip", t[-1]["x_mm"], t[-1]["y_mm"], t[-1]["z_mm"], "residual", n["worst_constraint_residual_mm"])
PY

# Shaft friction from the scenario file reaches the run: f x depth in tip.csv (1 mN/mm, 60 mm).
$PY - "$SRC/data/scenarios/insertion.json" <<'PY'
import json, sys
j = json.load(open(sys.argv[1]))
j["needle"]["shaft_friction_mN_per_mm"] = 1.0
json.dump(j, open("friction.json", "w"))
PY
"$BIN/prostasim-simulate" --model model/model.json --scenario-file friction.json --vtu-every 0 \
  --out-dir results/friction > friction.log 2>&1 || { cat friction.log; fail "simulate with shaft friction"; }
$PY - <<'PY' || fail "shaft friction outputs"
import csv
t = list(csv.DictReader(open("results/friction/tip.csv")))
f = [float(r["shaft_friction_mN"]) for r in t]
assert all(abs(fi - float(r["depth_mm"])) < 1e-6 * 60 for fi, r in zip(f, t)), "friction = 1 mN/mm x depth"
assert abs(f[-1] - 60.0) < 1e-6, f[-1]
base = list(csv.DictReader(open("results/insertion/tip.csv")))
assert all(float(r["shaft_friction_mN"]) == 0.0 for r in base)
print("shaft friction: %.3f mN at %.1f mm" % (f[-1], float(t[-1]["depth_mm"])))
PY

# Bad input: the needle tip starting 5 mm inside the tissue.
$PY - "$SRC/data/scenarios/insertion.json" <<'PY'
import json, sys
j = json.load(open(sys.argv[1]))
j["needle"]["tip_start_mm"] = [0.0, -7.0, -7.0]  # the wall is at y = -12.2 on the default phantom
json.dump(j, open("inside.json", "w"))
PY
set +e
"$BIN/prostasim-simulate" --model model/model.json --scenario-file inside.json --out-dir results/bad > bad.log 2>&1
code=$?
set -e
[ "$code" -eq 3 ] || { cat bad.log; fail "a needle starting inside the tissue: exit $code, expected 3"; }
grep -q "inside the tissue" bad.log || { cat bad.log; fail "message does not name the problem"; }
echo "simulate_insertion: ok"
