#!/bin/bash
# prostasim-twin and prostasim-diagnose on bad input: measured markers the model lacks, unit
# mismatches, too few observations, unknown or out-of-range effects: exit code 3, a message
# naming the problem, no output written and the model file untouched. Plus the twin's files.
set -euo pipefail
BIN="$PROSTASIM_BIN_DIR"
W="$PROSTASIM_WORK_DIR/diagnose_bad_input"
PY=/usr/bin/python3
fail() { echo "FAIL: $*"; exit 1; }
rm -rf "$W" && mkdir -p "$W" && cd "$W"
export OPENBLAS_NUM_THREADS=1 PROSTASIM_QUIET=1

"$BIN/prostasim-phantom" --out-dir phantom > phantom.log 2>&1 || { cat phantom.log; fail "phantom"; }
"$BIN/prostasim-mesh" --labels phantom/labels.nii.gz --organs phantom/organs.csv --out-dir mesh \
  --target-tets 14000 --facet-size-mm 11 --facet-distance-mm 2.5 --seed 1 > mesh.log 2>&1 || { cat mesh.log; fail "mesh"; }
"$BIN/prostasim-materials" --mesh mesh/mesh.msh --organs phantom/organs.csv --output model.json \
  > materials.log 2>&1 || { cat materials.log; fail "materials"; }
CASE=(--model model.json --phantom phantom/phantom.json)
sum_before=$(sha256sum model.json)

# The twin: files in the exchange format, truth with the signal-to-noise.
"$BIN/prostasim-twin" "${CASE[@]}" --markers phantom/markers.csv --effects "boundary_penalty=0.5" --seed 3 \
  --out-dir measured > twin.log 2>&1 || { cat twin.log; fail "twin"; }
$PY - <<'PY' || fail "twin outputs"
import csv, json
rows = list(csv.DictReader(open("measured/markers.csv")))
assert list(rows[0].keys()) == ["time_s", "marker", "x_mm", "y_mm", "z_mm", "dx_mm", "dy_mm", "dz_mm"], rows[0].keys()
assert len({r["marker"] for r in rows}) == 8
force = list(csv.DictReader(open("measured/force.csv")))
assert list(force[0].keys()) == ["time_s", "contact_force_mN"]
assert float(force[-1]["time_s"]) == 20.0  # 10 s push + 10 s hold
t = json.load(open("measured/truth.json"))
assert t["effects"]["boundary_penalty"]["boundary_stiffness_kpa_per_mm"] == 0.5
s = t["signal_to_noise"]["boundary_penalty"]
assert s["marker_snr"] > 0 and s["force_snr"] > 0 and 0 <= s["detection_probability"] <= 1
PY

expect_code() {  # expected code, words the message must contain, then the command
  local want=$1 words=$2; shift 2
  set +e; "$@" > bad.log 2>&1; local rc=$?; set -e
  [ $rc -eq "$want" ] || { cat bad.log; fail "exit $rc instead of $want: $*"; }
  grep -q -- "$words" bad.log || { cat bad.log; fail "message lacks \"$words\": $*"; }
}

# Twin: unknown effect, value outside the documented range, wrong count.
expect_code 3 "unknown effect" "$BIN/prostasim-twin" "${CASE[@]}" --markers phantom/markers.csv --effects "magic=1" --out-dir t1
expect_code 3 "outside its documented range" "$BIN/prostasim-twin" "${CASE[@]}" --markers phantom/markers.csv \
  --effects "organ_stiffness_bias:prostate=10" --out-dir t2
expect_code 3 "takes 2 value" "$BIN/prostasim-twin" "${CASE[@]}" --markers phantom/markers.csv \
  --effects "viscoelastic_relaxation=3" --out-dir t3
[ ! -e t1 ] && [ ! -e t2 ] && [ ! -e t3 ] || fail "the twin wrote output on bad input"

# Diagnose: a measured marker the model lacks.
$PY - <<'PY'
import csv
rows = list(csv.DictReader(open("measured/markers.csv")))
with open("extra_marker.csv", "w") as f:
    w = csv.DictWriter(f, fieldnames=rows[0].keys()); w.writeheader()
    for r in rows: w.writerow(r)
    w.writerow(dict(rows[0], marker="99"))
with open("unit_cm.csv", "w") as f:
    f.write("time_s,marker,dx_cm,dy_cm,dz_cm\n")
    for r in rows: f.write(f"{r['time_s']},{r['marker']},{float(r['dx_mm'])/10},{float(r['dy_mm'])/10},{float(r['dz_mm'])/10}\n")
with open("force_newton.csv", "w") as f:
    f.write("time_s,contact_force_N\n0,0\n1,1.5\n")
with open("too_few.csv", "w") as f:
    f.write("time_s,marker,x_mm,y_mm,z_mm,dx_mm,dy_mm,dz_mm\n")
    for r in rows[:1]: f.write(",".join(r.values()) + "\n")
PY
expect_code 3 "measured markers 99" "$BIN/prostasim-diagnose" "${CASE[@]}" --markers phantom/markers.csv \
  --measured-markers extra_marker.csv --measured-force measured/force.csv --out-dir d1
expect_code 3 "unit mismatch: column \"dx_cm\"" "$BIN/prostasim-diagnose" "${CASE[@]}" --markers phantom/markers.csv \
  --measured-markers unit_cm.csv --out-dir d2
expect_code 3 "contact_force_N" "$BIN/prostasim-diagnose" "${CASE[@]}" --markers phantom/markers.csv \
  --measured-markers measured/markers.csv --measured-force force_newton.csv --out-dir d3
expect_code 3 "too few to fit" "$BIN/prostasim-diagnose" "${CASE[@]}" --markers phantom/markers.csv \
  --measured-markers too_few.csv --out-dir d4
expect_code 2 '--held-out-rows "markers": give all or measurements' "$BIN/prostasim-diagnose" "${CASE[@]}" \
  --markers phantom/markers.csv --measured-markers measured/markers.csv --held-out-rows markers --out-dir d5
mkdir -p again && cp model.json again/model_corrected.json
expect_code 2 "would overwrite the input model" "$BIN/prostasim-diagnose" --model again/model_corrected.json \
  --phantom phantom/phantom.json --measured-markers measured/markers.csv --out-dir again
for d in d1 d2 d3 d4 d5; do [ ! -e $d ] || fail "diagnose wrote $d on bad input"; done
[ "$(sha256sum model.json)" = "$sum_before" ] || fail "the model file changed"
echo "bad input: all refused with clear messages, nothing written, model untouched"
