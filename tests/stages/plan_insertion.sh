#!/bin/bash
# ctest-fixture: phantom_case
# prostasim-plan on the default phantom: one target in the prostate is planned (plan.json with
# the variables, predicted tip and deformed target, the straight-line error; plan.mrk.json read
# back; path VTU, field PVD, figure), and bad input exits 3 naming the problem with nothing
# written: a target outside the mesh, one in the pubic bone, malformed markups, an unknown
# coordinate system, an empty list.
set -euo pipefail
BIN="$PROSTASIM_BIN_DIR"
W="$PROSTASIM_WORK_DIR/plan_insertion"
rm -rf "$W" && mkdir -p "$W" && cd "$W"
PY=/usr/bin/python3
fail() { echo "FAIL: $*"; exit 1; }
export PROSTASIM_QUIET=1
CASE="$PROSTASIM_WORK_DIR/phantom_case"
[ -f "$CASE/ready" ] || fail "the phantom_case fixture is missing (run through ctest: stage.phantom_case)"
M="$CASE/model/model.json"

printf 'target,x_mm,y_mm,z_mm\nmid,3,4,-14\n' > one.csv
"$BIN/prostasim-plan" --model "$M" --targets one.csv --out-dir plan > plan.log 2>&1 || { cat plan.log; fail "plan"; }
grep -E "^mid:|reached" plan.log
$PY - <<'PY' || fail "plan outputs"
import json, os
j = json.load(open("plan/plan.json"))
p = j["plans"][0]
assert p["target"] == "mid" and p["status"] == "reached", p["status"]
assert p["residual_error_mm"] <= 0.5, p["residual_error_mm"]
tip, tgt = p["predicted"]["tip_mm"], p["predicted"]["target_deformed_mm"]
assert sum((a - b) ** 2 for a, b in zip(tip, tgt)) ** 0.5 == p["residual_error_mm"] or \
    abs(sum((a - b) ** 2 for a, b in zip(tip, tgt)) ** 0.5 - p["residual_error_mm"]) < 1e-9
assert "error_mm" in p["straight_line"] and p["forward_runs"] >= 1
for k in ("offset_along_mm", "offset_lateral_mm", "tilt_along_deg", "tilt_lateral_deg", "depth_mm", "bevel_deg"):
    assert k in p["variables"], k
m = json.load(open("plan/plan.mrk.json"))
names = [x["label"] for x in m["markups"][0]["controlPoints"]]
assert m["markups"][0]["coordinateSystem"] == "LPS" and names == ["mid"], names
pos = m["markups"][0]["controlPoints"][0]["position"]
assert abs(pos[0] + 3) < 1e-9 and abs(pos[1] + 4) < 1e-9 and abs(pos[2] + 14) < 1e-9, pos
for f in ("plan/paths/mid_planned.vtu", "plan/paths/mid_straight.vtu", "plan/fields/mid.pvd", "plan/plan.png"):
    assert os.path.getsize(f) > 0, f
PY
# The markups file written is a valid targets file.
"$BIN/prostasim-plan" --model "$M" --targets plan/plan.mrk.json --out-dir again --field-every 0 --no-figures \
  > again.log 2>&1 || { cat again.log; fail "plan from plan.mrk.json"; }
grep -q "^mid: reached" again.log || fail "replanning from plan.mrk.json"

expect_exit3() {  # name, message fragment, targets file
  local name=$1 fragment=$2 targets=$3
  set +e
  "$BIN/prostasim-plan" --model "$M" --targets "$targets" --out-dir "bad_$name" > "bad_$name.log" 2>&1
  local rc=$?
  set -e
  [ $rc -eq 3 ] || { cat "bad_$name.log"; fail "$name: exit $rc, expected 3"; }
  grep -q -- "$fragment" "bad_$name.log" || { cat "bad_$name.log"; fail "$name: message lacks '$fragment'"; }
  [ ! -e "bad_$name" ] || fail "$name: wrote bad_$name"
}
printf 'target,x_mm,y_mm,z_mm\nfar,0,0,90\n' > outside.csv
expect_exit3 outside "outside the mesh" outside.csv
printf 'target,x_mm,y_mm,z_mm\nbone,0,38,-8\n' > bone.csv
expect_exit3 bone "rigid organ" bone.csv
printf '{"markups": [ {"type": "Fiducial",' > broken.mrk.json
expect_exit3 malformed "broken.mrk.json" broken.mrk.json
cat > frame.mrk.json <<'JSON'
{"@schema": "https://raw.githubusercontent.com/slicer/slicer/master/Modules/Loadable/Markups/Resources/Schema/markups-schema-v1.0.3.json#",
 "markups": [{"type": "Fiducial", "coordinateSystem": "XYZ",
   "controlPoints": [{"label": "p", "position": [0, -5, -12], "positionStatus": "defined"}]}]}
JSON
expect_exit3 frame "coordinateSystem" frame.mrk.json
printf 'target,x_mm,y_mm,z_mm\n' > empty.csv
expect_exit3 empty "empty" empty.csv
echo "plan_insertion: ok"
