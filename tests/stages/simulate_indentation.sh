#!/bin/bash
# ctest-fixture: phantom_case
# The indentation chain on the default phantom (the shared phantom_case fixture: phantom ->
# segment -> mesh -> materials) ->
# simulate (condensed and dynamic, the full 1,000-step protocol) -> compare against a measured
# file made here from the simulation plus known offsets. Checks the outputs (CSV columns, VTU
# series read by meshio, summary), the physics (markers 6 and 8 move most, compressive contact,
# no penetration, dynamic = condensed within 0.01 mm) and bad input (exit code 3, named problem,
# no outputs left).
source "$PROSTASIM_SOURCE_DIR/tests/stages/support/phantom_case_work.sh"
phantom_case_work simulate_indentation copy

# 1. Condensed quasi-static, the full protocol, with a VTU every 250 steps.
"$BIN/prostasim-simulate" --model model/model.json --scenario indentation --markers phantom/markers.csv \
  --phantom phantom/phantom.json --mode condensed --vtu-every 250 --out-dir results/condensed \
  > condensed.log 2>&1 || { cat condensed.log; fail "simulate condensed"; }
# 2. Dynamic (implicit Euler), same protocol, markers only.
"$BIN/prostasim-simulate" --model model/model.json --scenario indentation --markers phantom/markers.csv \
  --phantom phantom/phantom.json --mode dynamic --vtu-every 0 --out-dir results/dynamic \
  > dynamic.log 2>&1 || { cat dynamic.log; fail "simulate dynamic"; }
grep -E "steps in|guide:" condensed.log dynamic.log

$PY - <<'PY' || fail "simulation outputs"
import csv, json, math
import meshio, meshio.vtu._vtu, numpy
# meshio 5 refuses VTK string arrays (our VTUs' SPACE field data): read them as their bytes.
meshio.vtu._vtu.vtu_to_numpy_type.setdefault("String", numpy.uint8)
def rows(path):
    with open(path) as f:
        return list(csv.DictReader(f))
m = rows("results/condensed/markers.csv")
assert list(m[0].keys()) == ["time_s", "marker", "x_mm", "y_mm", "z_mm", "dx_mm", "dy_mm", "dz_mm"], m[0].keys()
times = sorted({float(r["time_s"]) for r in m})
assert len(times) == 1001 and abs(times[-1] - 10.0) < 1e-9, (len(times), times[-1])
final = {int(r["marker"]): [float(r[k]) for k in ("dx_mm", "dy_mm", "dz_mm")] for r in m if float(r["time_s"]) == times[-1]}
assert sorted(final) == list(range(1, 9)), sorted(final)
mag = {k: math.sqrt(sum(c * c for c in v)) for k, v in final.items()}
top2 = sorted(mag, key=mag.get, reverse=True)[:2]
assert sorted(top2) == [6, 8], ("markers nearest the guide must move most", mag)
assert all(final[k][1] > 0 for k in (6, 8)), final   # pushed anteriorly (+y), toward the prostate
first = {int(r["marker"]): float(r["dx_mm"]) for r in m if float(r["time_s"]) == 0.0}
assert all(v == 0.0 for v in first.values())

f = rows("results/condensed/force.csv")
assert len(f) == 1000
for k in ("time_s", "guide_depth_mm", "contact_force_mN", "active_contacts", "gs_iterations", "gs_residual_mm"):
    assert k in f[0], k
assert all(float(r["contact_force_along_travel_mN"]) >= 0 for r in f), "tensile contact force"
assert abs(float(f[-1]["guide_depth_mm"]) - 5.0) < 1e-9
assert all(r["gs_converged"] == "1" for r in f)
assert float(f[-1]["contact_force_mN"]) > 0 and int(f[-1]["active_contacts"]) > 0

for mode in ("condensed", "dynamic"):
    s = json.load(open(f"results/{mode}/summary.json"))
    assert s["mode"] == mode and s["steps"] == 1000
    assert s["max_penetration_mm"] <= 0.01, s["max_penetration_mm"]
    assert s["gauss_seidel"]["unconverged_steps"] == 0
    for k in ("total_s", "wall_s", "per_step_solve_ms", "per_step_constraint_ms", "steps_per_s", "peak_memory_mib"):
        assert k in s["timings"], k
    assert len(s["final_markers"]) == 8
    # The bundled scenario's contact points lie on the curved lumen (the default), not its facets.
    assert s["settings"]["guide"]["contact"]["surface_shape"] == "curved", s["settings"]["guide"]["contact"]
    print(mode, "steps/s", round(s["timings"]["steps_per_s"]), "wall", round(s["timings"]["wall_s"], 3), "s")

# Dynamic against condensed over the whole protocol: within 0.01 mm at 0.5 mm/s.
d = rows("results/dynamic/markers.csv")
assert len(d) == len(m)
worst = max(math.dist([float(a[k]) for k in ("dx_mm", "dy_mm", "dz_mm")], [float(b[k]) for k in ("dx_mm", "dy_mm", "dz_mm")])
            for a, b in zip(m, d))
print("dynamic vs condensed, worst marker difference: %.2e mm" % worst)
assert worst < 0.01, worst

# The VTU series: a .pvd listing 5 files (steps 0, 250, 500, 750, 1000) that meshio reads.
import xml.etree.ElementTree as ET
entries = ET.parse("results/condensed/fields.pvd").getroot().findall(".//DataSet")
assert len(entries) == 5, len(entries)
assert abs(float(entries[-1].get("timestep")) - 10.0) < 1e-9
last = meshio.read("results/condensed/" + entries[-1].get("file"))
mesh = meshio.read("mesh/mesh.vtu")
assert last.points.shape == mesh.points.shape and len(last.cells_dict["tetra"]) == len(mesh.cells_dict["tetra"])
u = last.point_data["displacement_mm"]
assert u.shape == (len(mesh.points), 3) and abs(u).max() > 1.0
assert set(last.cell_data["organ"][0].tolist()) >= {1, 2, 3, 4}
zero = meshio.read("results/condensed/" + entries[0].get("file"))
# 3D Slicer shows a VTU without SPACE = RAS mirrored (it assumes LPS): the field series says RAS.
assert bytes(last.field_data["SPACE"]).rstrip(b"\0") == b"RAS", last.field_data
assert abs(zero.point_data["displacement_mm"]).max() == 0.0
PY

# 3. Compare against a "measured" file: the simulated final displacements plus known offsets
#    (0.1 mm per marker id along x, so the RMSE is sqrt(mean((0.1 k)^2))).
$PY - <<'PY' || fail "make measured"
import csv
rows = list(csv.DictReader(open("results/condensed/markers.csv")))
last = max(float(r["time_s"]) for r in rows)
with open("measured.csv", "w") as f:
    f.write("marker,dx_mm,dy_mm,dz_mm\n")
    for r in rows:
        if float(r["time_s"]) == last:
            k = int(r["marker"])
            f.write("%d,%.12g,%s,%s\n" % (k, float(r["dx_mm"]) + 0.1 * k, r["dy_mm"], r["dz_mm"]))
PY
"$BIN/prostasim-compare" --simulated results/condensed/markers.csv --measured measured.csv \
  --out-dir comparison --no-figures > compare.log 2>&1 || { cat compare.log; fail "compare"; }
$PY - <<'PY' || fail "comparison"
import json, math
r = json.load(open("comparison/comparison.json"))
expected = math.sqrt(sum((0.1 * k) ** 2 for k in range(1, 9)) / 8)
assert abs(r["rmse_mm"] - expected) < 1e-6, (r["rmse_mm"], expected)
assert r["max_error_marker"] == 8
PY

# 4. Bad input: exit code 3, the problem named, no summary left behind.
expect_code() {  # expected exit code, then the command
  local want=$1; shift
  set +e; "$@" > bad.log 2>&1; local rc=$?; set -e
  [ "$rc" = "$want" ] || { cat bad.log; fail "exit code $rc, expected $want: $*"; }
}
SIM=("$BIN/prostasim-simulate" --model model/model.json --markers phantom/markers.csv --mode condensed)
# A guide placed as given 8 mm anterior of the lumen axis reaches 3 mm into the anterior wall.
$PY - "$SRC/data/scenarios/indentation.json" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
s["guide"]["placement"] = "as_given"
s["guide"]["axis_point_mm"] = [0.0, -15.0, -12.0]
json.dump(s, open("inside.json", "w"))
PY
expect_code 3 "${SIM[@]}" --scenario-file inside.json --out-dir bad1
grep -q "starts inside the tissue" bad.log || { cat bad.log; fail "guide inside tissue not named"; }
[ ! -e bad1/summary.json ] || fail "failed run left bad1/summary.json"
printf 'time_s,displacement_mm\n0,0\n2,1\n1.5,2\n' > backwards.csv
expect_code 3 "${SIM[@]}" --trajectory backwards.csv --out-dir bad2
grep -q "not increasing" bad.log || { cat bad.log; fail "non-monotonic trajectory not named"; }
printf 'marker,x_mm,y_mm\n1,0,0\n' > no_z.csv
expect_code 3 "$BIN/prostasim-simulate" --model model/model.json --markers no_z.csv --out-dir bad3
grep -q "z_mm" bad.log || { cat bad.log; fail "missing marker column not named"; }
printf 'marker,x_mm,y_mm,z_mm\n1,0,5,-12\n42,0,0,200\n' > outside.csv
expect_code 3 "${SIM[@]/phantom\/markers.csv/outside.csv}" --out-dir bad4
grep -q "marker 42" bad.log || { cat bad.log; fail "marker outside the mesh not named"; }
expect_code 2 "$BIN/prostasim-simulate" --model model/model.json --mode fastest --out-dir bad5
expect_code 2 "$BIN/prostasim-simulate" --model model/model.json --scenario no_such_scenario --out-dir bad6
# 5. A corrected model's prediction effect (force relaxation, as prostasim-diagnose writes it):
# force.csv gains the relaxed columns, equal to an independent numpy hereditary integral.
$PY - <<'PY'
import json
m = json.load(open("model/model.json"))
m["prediction_effects"] = {"viscoelastic_relaxation": {"relaxation_time_s": 2.0, "relaxed_fraction": 0.3}}
json.dump(m, open("model/model_relaxed.json", "w"))
PY
"$BIN/prostasim-simulate" --model model/model_relaxed.json --scenario indentation --markers phantom/markers.csv \
  --phantom phantom/phantom.json --mode condensed --time-step 0.25 --vtu-every 0 --out-dir results/relaxed \
  > relaxed.log 2>&1 || { cat relaxed.log; fail "simulate with prediction effects"; }
grep -q "applied viscoelastic_relaxation" relaxed.log || { cat relaxed.log; fail "relaxation not reported"; }
$PY - <<'PY' || fail "relaxed force columns"
import csv, json, math
rows = list(csv.DictReader(open("results/relaxed/force.csv")))
t = [0.0] + [float(r["time_s"]) for r in rows]
f = [0.0] + [float(r["contact_force_along_travel_mN"]) for r in rows]
tau, g = 2.0, 0.3
def relaxed(n):  # exact for piecewise-linear F: sum of slope * integral of R over each interval
    total = 0.0
    for k in range(1, n + 1):
        s = (f[k] - f[k - 1]) / (t[k] - t[k - 1])
        total += s * ((t[k] - t[k - 1]) * (1 - g) + g * tau * (math.exp(-(t[n] - t[k]) / tau) - math.exp(-(t[n] - t[k - 1]) / tau)))
    return total
worst = max(abs(float(r["contact_force_along_travel_relaxed_mN"]) - relaxed(i + 1)) for i, r in enumerate(rows))
assert worst < 1e-6 * max(f), worst
last = rows[-1]
assert float(last["contact_force_along_travel_relaxed_mN"]) < float(last["contact_force_along_travel_mN"])
assert json.load(open("results/relaxed/summary.json"))["prediction_effects"]["applied"]["viscoelastic_relaxation"]
print("relaxed force: final %.1f of %.1f mN elastic, worst difference to numpy %.2e mN" % (
    float(last["contact_force_along_travel_relaxed_mN"]), float(last["contact_force_along_travel_mN"]), worst))
PY
# Each organ's law is in the summary; a model whose prostate is neo-Hookean cannot run in the
# condensed mode (linear elements only): exit 2 saying which laws and the mode to use, nothing written.
$PY - <<'PY' || fail "organ laws"
import json
s = json.load(open("results/relaxed/summary.json"))
laws = s["organ_laws"]
assert set(laws.values()) == {"linear"} and "prostate" in laws and s["formulation"] == "linear", laws
m = json.load(open("model/model.json"))
for organ in m["organs"]:
    if organ.get("organ") == "prostate": organ["law"] = "neo_hookean"
json.dump(m, open("model/model_nh_prostate.json", "w"))
PY
set +e
"$BIN/prostasim-simulate" --model model/model_nh_prostate.json --scenario indentation --markers phantom/markers.csv \
  --phantom phantom/phantom.json --mode condensed --out-dir results/nh_condensed > nh_condensed.log 2>&1
rc=$?
set -e
[ $rc -eq 2 ] || { cat nh_condensed.log; fail "neo-Hookean prostate in condensed mode: exit $rc, expected 2"; }
grep -q "neo-Hookean" nh_condensed.log && grep -q -- "--mode dynamic" nh_condensed.log || { cat nh_condensed.log; fail "message"; }
[ ! -e results/nh_condensed ] || fail "wrote results/nh_condensed"
echo "simulate_indentation: OK"
