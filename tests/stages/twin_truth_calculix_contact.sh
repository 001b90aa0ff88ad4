#!/bin/bash
# ctest-cost: 90
# ctest-fixture: diagnose_coarse_case
# prostasim-twin --truth calculix --truth-loading contact on the coarse phantom (2 mm push, 1 s
# hold, noise-free, the linear law), on the default curved contact points
# (guide.contact.surface_shape "curved"): CalculiX loads the tissue through its own frictionless
# contact with the guide as a rigid body (quadratic wedges where the model's linear run touches
# it, the model's guide contact points tied to the tissue by *EQUATION, ccx's point nodes placed
# where the model's points are), not through the linear run's history. With the same law the data
# must be the diagnosis' own linear contact model: the guide force within 8 mN (measured 4.45 at
# most, 2.10 RMS: the penalty's penetration and the model's 0.1 s steps; the load cell's sigma is
# 20 mN), the markers within 0.01 mm (measured 0.0024 mm, the camera's noise is 0.08 mm), the
# points no deeper than 0.005 mm in the exact guide (measured 0.00056); truth.json says how the data
# were made.
# The faceted model (a copy of the bundled scenario with surface_shape "facets") differs from the
# curved one by far more (measured 2,392 mN: the facets' sag), so a deck that kept faceted points
# would fail. (ccx on the faceted points agreed with the faceted model to 1.5 mN, 0.0025 mm; that
# second ccx run, 84 s, left the suite for its time on 2026-12-24.) A bad --truth-loading is
# refused. Skipped (77) without ccx.
source "$PROSTASIM_SOURCE_DIR/tests/stages/support/diagnose_coarse_work.sh"
command -v ccx > /dev/null || { echo "SKIP: ccx (CalculiX) is not installed"; exit 77; }
diagnose_coarse_work twin_truth_calculix_contact
rm -rf own own_curved lin_curved facets.json curved.json bad*
SHORT=(--travel-mm 2 --hold-s 1 --noise-free --seed 2)
$PY - "$PROSTASIM_SOURCE_DIR/data/scenarios/indentation.json" <<'PY'
import json, sys
for shape in ("facets", "curved"):
    s = json.load(open(sys.argv[1]))
    s["guide"]["contact"]["surface_shape"] = shape
    json.dump(s, open(f"{shape}.json", "w"), indent=2)
PY
run() {  # out folder, then options
  local out=$1; shift
  "$BIN/prostasim-twin" "${CASE[@]}" "${SHORT[@]}" --out-dir "$out" "$@" > "$out.log" 2>&1 || { cat "$out.log"; fail "twin $out"; }
}
run own --scenario-file facets.json
run own_curved --scenario-file curved.json
run lin_curved --scenario-file curved.json --truth calculix --truth-law linear --truth-loading contact
$PY - <<'PY' || fail "contact-loaded calculix truth on curved contact points"
import csv, json
import numpy as np
t = json.load(open("lin_curved/truth.json"))["truth"]
assert t["kind"] == "calculix" and t["law"] == "linear" and t["loading"] == "contact" and not t["nlgeom"], t
assert t["contact_surface_shape"] == "curved", t.get("contact_surface_shape")
assert "driven_nodes" not in t and t["contact_points"] >= t["contact_candidates"] > 0, t
g = t["guide_mesh"]
assert g["element"] == "C3D15" and g["wedges"] > 0 and g["arc_to_mm"] > g["arc_from_mm"], g
assert t["final_touching_points"] > 0, t
print(f"points {t['contact_points']}, guide wedges {g['wedges']}, ccx increments {t['increments']}, "
      f"deepest point {t['max_penetration_mm']:.2e} mm")
assert 0 <= t["max_penetration_mm"] < 0.005, t["max_penetration_mm"]
def force(d):
    return {float(r["time_s"]): float(r["contact_force_mN"]) for r in csv.DictReader(open(f"{d}/force.csv"))}
def markers(d):
    return {(float(r["time_s"]), r["marker"]): np.array([float(r[k]) for k in ("dx_mm", "dy_mm", "dz_mm")])
            for r in csv.DictReader(open(f"{d}/markers.csv"))}
fo, fc, ff = force("own_curved"), force("lin_curved"), force("own")
assert fo.keys() == fc.keys() == ff.keys(), "the samples differ"
assert fo[4.0] > 5000, fo[4.0]
mo, mc = markers("own_curved"), markers("lin_curved")
df = np.array([fc[k] - fo[k] for k in fo])
dm = max(np.abs(mc[k] - mo[k]).max() for k in mo)
shape = max(abs(fo[k] - ff[k]) for k in fo)
print(f"curved: linear ccx contact vs model: force {np.abs(df).max():.2f} mN at most, {np.sqrt(np.mean(df**2)):.2f} RMS; "
      f"markers {dm:.5f} mm at most; curved vs faceted model: force {shape:.0f} mN at most")
assert np.abs(df).max() <= 8.0, df
assert dm <= 0.01, dm
assert shape > 100 * np.abs(df).max(), shape
PY

set +e; "$BIN/prostasim-twin" "${CASE[@]}" "${SHORT[@]}" --out-dir bad --truth calculix --truth-loading pinned > bad.log 2>&1; rc=$?; set -e
[ $rc -eq 2 ] && grep -q "give driven or contact" bad.log || { cat bad.log; fail "a bad --truth-loading: exit $rc"; }
[ ! -e bad ] || fail "the twin wrote bad/ on bad input"
echo "PASS"
