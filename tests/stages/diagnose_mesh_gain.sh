#!/bin/bash
# ctest-cost: 40
# ctest-fixture: diagnose_coarse_case
# prostasim-diagnose --model-floor-gain-meshes on the coarse phantom (short push and hold), data
# made noise-free by the floor's own refined mesh (seed 101) with a stiffer prostate:
# 1. the gain diagnosis.json records equals the one computed independently from the twin's
#    noise-free files: the model's sensitivity (`--truth same`, prostate x 1.005 minus x 1) and the
#    refined mesh's (`--truth fine-mesh` of seed 101, the same two), projected in the metric of
#    model_floor.csv's noise and floor sigma; and the refined value is null (fitted / null)^(1/gain);
# 2. on those data the refined meshes' scale brings the fitted factor nearer the hidden 1.6 than
#    the model's mesh does;
# 3. a second run reads the refined prediction back; bad values exit 2, naming the option, and
#    write nothing (more gain meshes than refined meshes, a negative count, no refined floor).
source "$PROSTASIM_SOURCE_DIR/tests/stages/support/diagnose_coarse_work.sh"
diagnose_coarse_work diagnose_mesh_gain
rm -rf same same_probe fine101 fine_probe fine_hidden floor1 d_gain d_again bad*
SHORT=(--travel-mm 3 --hold-s 1 --forward-time-step 0.5)
PROBE="organ_stiffness_bias:prostate=1.005"  # the stiffness factor's finite-difference step (0.005)
twin() {  # out folder, then options
  local out=$1; shift
  "$BIN/prostasim-twin" "${CASE[@]}" "${SHORT[@]}" --noise-free --seed 5 --out-dir "$out" "$@" > "$out.log" 2>&1 \
    || { cat "$out.log"; fail "twin $out"; }
}
diagnose() {  # out folder, then options
  local out=$1; shift
  "$BIN/prostasim-diagnose" "${CASE[@]}" "${SHORT[@]}" --measured-markers fine_hidden/markers.csv \
    --measured-force fine_hidden/force.csv --out-dir "$out" --no-figures --threads 1 "$@" > "$out.log" 2>&1 \
    || { tail -30 "$out.log"; fail "diagnose $out"; }
}
# The twin meshes seed 101 into the floor's own folder, where the floor finds it under the same key.
FINE=(--truth fine-mesh --truth-mesh-seed 101 --truth-mesh-dir floor1/mesh_seed101)
FLOOR=(--model-floor refined --model-floor-meshes 1 --model-floor-seed 101 --model-floor-dir floor1 --max-rounds 1)
twin same
twin same_probe --effects "$PROBE"
twin fine101 "${FINE[@]}"
twin fine_probe "${FINE[@]}" --effects "$PROBE"
twin fine_hidden "${FINE[@]}" --effects "organ_stiffness_bias:prostate=1.6"
diagnose d_gain "${FLOOR[@]}" --model-floor-gain-meshes 1
$PY - <<'PY' || fail "the mesh gain"
import csv, json, math
from measured_rows import rows
floor = list(csv.DictReader(open("d_gain/model_floor.csv")))
same, same_probe, fine, fine_probe = rows("same"), rows("same_probe"), rows("fine101"), rows("fine_probe")
assert len(floor) == len(same) == len(fine_probe), (len(floor), len(same), len(fine_probe))
# The model's sensitivity through the floor's correction (a ratio on the force: scale x), the
# refined mesh's as it is; weights 1 / (noise^2 + floor^2).
num = den = 0.0
for f, m0, m1, r0, r1 in zip(floor, same, same_probe, fine, fine_probe):
    s, r = float(f["scale"]) * (m1 - m0), r1 - r0
    w = 1.0 / (float(f["noise_sigma"]) ** 2 + float(f["floor_sigma"]) ** 2)
    num += w * s * r
    den += w * s * s
expected = num / den
j = json.load(open("d_gain/diagnosis.json"))
assert j["diagnosis"]["added_effects"] == ["organ_stiffness_bias:prostate"], j["diagnosis"]["added_effects"]
[g] = j["model_floor"]["mesh_gains"]
print("gain recorded", g["gain"], "from the files", expected, "; fitted", g["fitted_value"], "refined", g["refined_value"])
assert g["effect"] == "organ_stiffness_bias:prostate" and g["parameter"] == "stiffness_factor" and len(g["gains"]) == 1, g
assert abs(g["gain"] - expected) <= 2e-3 * abs(expected), (g["gain"], expected)  # the files' 5 and 3 decimals
assert abs(expected - 1.0) > 0.01, expected  # a real difference between the meshes, not none
fitted = j["diagnosis"]["final_values"]["organ_stiffness_bias:prostate"][0]
assert g["fitted_value"] == fitted, (g, fitted)
assert abs(g["refined_value"] - math.exp(math.log(fitted) / g["gain"])) <= 1e-12, g
# 2. Nearer the hidden value on the refined meshes' scale (in log about the null).
assert abs(math.log(g["refined_value"] / 1.6)) < 0.5 * abs(math.log(fitted / 1.6)), (fitted, g["refined_value"])
PY
grep -q "on the refined meshes' scale" d_gain/diagnosis.txt || fail "diagnosis.txt does not give the refined value"
# 3. The refined prediction kept; bad values.
diagnose d_again "${FLOOR[@]}" --model-floor-gain-meshes 1
grep -q "mesh gain: the prediction from .* (made earlier)" d_again.log || { cat d_again.log; fail "the second run ran the refined mesh again"; }
$PY -c 'import json,sys; a,b=(json.load(open(f"{d}/diagnosis.json"))["model_floor"]["mesh_gains"] for d in sys.argv[1:]); sys.exit(a != b)' \
  d_gain d_again || fail "the kept prediction gave another gain"
MEASURED=("${SHORT[@]}" --measured-markers fine_hidden/markers.csv --measured-force fine_hidden/force.csv)
refused_diagnose bad1 "--model-floor-gain-meshes 2 must lie in 0..--model-floor-meshes (1)" "${MEASURED[@]}" "${FLOOR[@]}" \
  --model-floor-gain-meshes 2
refused_diagnose bad2 "--model-floor-gain-meshes -1 must lie in" "${MEASURED[@]}" "${FLOOR[@]}" --model-floor-gain-meshes -1
refused_diagnose bad3 "--model-floor-gain-meshes needs --model-floor refined" "${MEASURED[@]}" --model-floor-gain-meshes 1
echo "PASS"
