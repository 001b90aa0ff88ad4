#!/bin/bash
# ctest-fixture: phantom_case
# prostasim-simulate on the shared phantom case: the guide pose from the anatomy (printed, in
# summary.json, close to the phantom's known rectal axis), the Slicer files of both runs
# (.mrk.json validated by python3-jsonschema against the fields Slicer requires, LPS = RAS with x,
# y negated; scene.mrml naming files that exist), a pose given on the command line, and refusals:
# a guide buried in tissue, a measured file with time_ms, a Poisson ratio of 0.4999999999.
source "$PROSTASIM_SOURCE_DIR/tests/stages/support/phantom_case_work.sh"
phantom_case_work simulate_slicer_out

# 1. Both scenarios with the default (anatomy) pose, the scene over the case's label map.
"$BIN/prostasim-simulate" --model model/model.json --scenario indentation --markers phantom/markers.csv \
  --phantom phantom/phantom.json --mode condensed --vtu-every 500 --scene-labels segment/labels_clean.nii.gz \
  --scene-organs segment/organs.csv --out-dir results/indentation > indentation.log 2>&1 ||
  { cat indentation.log; fail "simulate indentation"; }
"$BIN/prostasim-simulate" --model model/model.json --scenario insertion --scene-labels segment/labels_clean.nii.gz \
  --scene-organs segment/organs.csv --out-dir results/insertion > insertion.log 2>&1 ||
  { cat insertion.log; fail "simulate insertion"; }
grep -h "guide pose" indentation.log insertion.log

$PY - "$SRC/tests/segmentation/slicer_markups_required.schema.json" <<'PY' || fail "pose or Slicer files"
import csv, json, os, sys
import xml.etree.ElementTree as ET
import jsonschema, numpy as np
schema = json.load(open(sys.argv[1]))
s = json.load(open("results/indentation/summary.json"))
pose = s["guide"]["pose"]
ref = pose["reference_axis"]
print("indentation pose", pose["source"], np.round(pose["axis_point_mm"], 2), "travel", np.round(pose["travel_direction"], 3),
      "phantom axis off by", round(ref["distance_from_used_axis_mm"], 2), "mm,", round(ref["angle_to_used_axis_deg"], 2), "deg")
assert pose["source"] == "anatomy" and ref["distance_from_used_axis_mm"] < 1.5 and ref["angle_to_used_axis_deg"] < 3.0, pose
assert s["guide"]["final_contact_force_mN"] > 0 and s["guide"]["final_active_contacts"] > 0
ins = json.load(open("results/insertion/summary.json"))
print("needle", ins["needle"]["pose"])
# The needle goes through the prostate: its tip passes within 10 mm of the centroid.
centroid = np.array(ins["needle"]["pose"]["target_mm"])
path = np.array([[float(r[k]) for k in ("x_mm", "y_mm", "z_mm")] for r in csv.DictReader(open("results/insertion/tip.csv"))])
print("needle passes", round(float(np.linalg.norm(path - centroid, axis=1).min()), 2), "mm from the prostate centroid")
assert np.linalg.norm(path - centroid, axis=1).min() < 10.0
for run in ("indentation", "insertion"):
    files = json.load(open(f"results/{run}/summary.json"))["outputs_slicer"]
    assert "scene.mrml" in files, files
    for name in files:
        assert os.path.isfile(f"results/{run}/{name}"), name
        if not name.endswith(".mrk.json"):
            continue
        doc = json.load(open(f"results/{run}/{name}"))
        errors = [e.message for e in jsonschema.Draft7Validator(schema).iter_errors(doc)]
        assert not errors, (run, name, errors)
        assert all(m["coordinateSystem"] == "LPS" for m in doc["markups"]), name
    # Every file the scene loads exists, relative to the scene.
    root = ET.parse(f"results/{run}/scene.mrml").getroot()
    for node in root.iter():
        f = node.get("fileName")
        if f:
            assert os.path.isfile(os.path.join(f"results/{run}", f.replace("%20", " "))), (run, f)
# Markers in the file: LPS of the simulated end positions (markers.csv, RAS).
doc = json.load(open("results/indentation/markers.mrk.json"))
rows = list(csv.DictReader(open("results/indentation/markers.csv")))
end = max(float(r["time_s"]) for r in rows)
ras = {f"marker {r['marker']}": np.array([float(r[k]) for k in ("x_mm", "y_mm", "z_mm")]) for r in rows if float(r["time_s"]) == end}
for p in doc["markups"][1]["controlPoints"]:
    assert np.allclose(p["position"], ras[p["label"]] * np.array([-1, -1, 1]), atol=1e-6), p
tips = list(csv.DictReader(open("results/insertion/tip.csv")))
curve = json.load(open("results/insertion/tip.mrk.json"))["markups"][0]
assert curve["type"] == "Curve" and len(curve["controlPoints"]) == len(tips)
last = np.array([float(tips[-1][k]) for k in ("x_mm", "y_mm", "z_mm")])
assert np.allclose(curve["controlPoints"][-1]["position"], last * np.array([-1, -1, 1]), atol=1e-6)
print("Slicer files: OK")
PY

# 2. A pose given on the command line is used as given (source "scenario").
"$BIN/prostasim-simulate" --model model/model.json --scenario indentation --mode condensed --vtu-every 0 \
  --travel-mm 1 --guide-axis-point-mm 0 -23 -12 --guide-axis-direction 0 0 1 --guide-travel-direction 0 1 0 \
  --out-dir results/given > given.log 2>&1 || { cat given.log; fail "simulate with a given pose"; }
$PY -c "
import json; p = json.load(open('results/given/summary.json'))['guide']['pose']
assert p['source'] == 'scenario' and p['axis_point_mm'] == [0.0, -23.0, -12.0], p"

# 3. Refusals: exit 3, the problem named, nothing left behind.
expect_refusal() {  # name, pattern, command...
  local name=$1 pattern=$2; shift 2
  set +e; "$@" > "$name.log" 2>&1; local code=$?; set -e
  [ $code = 3 ] || { cat "$name.log"; fail "$name: exit $code, expected 3"; }
  grep -q -- "$pattern" "$name.log" || { cat "$name.log"; fail "$name: message lacks '$pattern'"; }
}
# A guide wholly inside the prostate (as given): it would touch nothing.
expect_refusal buried "lies inside the tissue" "$BIN/prostasim-simulate" --model model/model.json --scenario indentation \
  --mode condensed --vtu-every 0 --guide-axis-point-mm 0 5 -25 --out-dir results/buried
grep -q "guide pose from the scenario: axis point (0.00, 5.00, -25.00)" buried.log || { cat buried.log; fail "pose not named"; }
[ ! -e results/buried/summary.json ] || fail "a refused run left summary.json"
# Measured markers in milliseconds.
sed '1s/^time_s/time_ms/' results/indentation/markers.csv > markers_ms.csv
expect_refusal time_ms '"time_ms" where "time_s"' "$BIN/prostasim-compare" --simulated results/indentation/markers.csv \
  --measured markers_ms.csv --out-dir comparison --no-figures
grep -q "markers_ms.csv" time_ms.log || fail "time_ms: file not named"
# A nearly incompressible material.
sed 's/,0\.495,/,0.4999999999,/' "$SRC/data/materials.csv" > materials_nu.csv
expect_refusal poisson "poisson_ratio = 0.4999999999" "$BIN/prostasim-materials" --mesh mesh/mesh.msh \
  --organs "$SRC/data/organs.csv" --materials materials_nu.csv --output model_nu/model.json
grep -q "materials_nu.csv" poisson.log || { cat poisson.log; fail "poisson: file not named"; }
echo "simulate_slicer_out: OK"
