#!/bin/bash
# ctest-cost: 40
# ctest-fixture: diagnose_coarse_case
# The insertion side of the discrepancy workflow on a coarse default phantom (~14k tetrahedra):
# prostasim-twin --skip-indentation writes ultrasound tips (tip.csv), markers during the
# insertion and the insertion device's axial force with a hidden needle effect;
# prostasim-diagnose --measured-tip names it first, fits it within 20% and ends with a tip RMSE
# within 1.2 x the noise RMSE; two hidden effects are both found in turn (full list); a
# noise-only data set adds nothing; bad tip files (missing column, other unit, depth beyond the
# scenario, depth in the wrong unit, too few samples, unknown markers) exit 3 with the problem
# named, nothing written and the model untouched. ctest runs the short list (~3 minutes under
# load); PROSTASIM_DIAGNOSE_TRIALS=full runs every trial.
source "$PROSTASIM_SOURCE_DIR/tests/stages/support/diagnose_coarse_work.sh"
# 1. The coarse phantom model of the diagnose_coarse_case fixture, linked read-only.
diagnose_coarse_work diagnose_insertion
sum_before=$(sha256sum model/model.json)

# 2. Trials: name | hidden effects | seed | expected effects in order ("-" for none) | twin options
# Shaft friction is invisible in the tip (the wire is axially stiff: 0.03 sigma at 8 mN/mm) and
# nearly so in the markers (0.15 sigma); the insertion device's axial force shows it.
TRIALS=(
  "bevel_up|bevel_curvature=0.002|31|bevel_curvature|--no-insertion-markers"
  "bevel_down|bevel_curvature=-0.003|32|bevel_curvature|--no-insertion-markers"
  "friction|shaft_friction=3|36|shaft_friction|--no-insertion-markers"
  "null|none|34|-|"
  "bevel_strong|bevel_curvature=0.008|33|bevel_curvature|--no-insertion-markers"
  "friction_strong|shaft_friction=10|37|shaft_friction|--no-insertion-markers"
  "null_tip_only|none|35|-|--no-insertion-markers --no-insertion-force"
  "two_effects|bevel_curvature=0.004;shaft_friction=4|38|shaft_friction bevel_curvature|--no-insertion-markers"
)
if [ "${PROSTASIM_DIAGNOSE_TRIALS:-}" != full ]; then
  TRIALS=("${TRIALS[0]}" "${TRIALS[1]}" "${TRIALS[2]}" "${TRIALS[3]}")
fi

failures=0
for trial in "${TRIALS[@]}"; do
  IFS='|' read -r name effects seed expected twin_options <<< "$trial"
  [ "$effects" = none ] && effects=""
  rm -rf "t_$name" && mkdir -p "t_$name"
  # shellcheck disable=SC2086
  "$BIN/prostasim-twin" "${CASE[@]}" --skip-indentation --effects "$effects" --seed "$seed" $twin_options \
    --out-dir "t_$name/measured" > "t_$name/twin.log" 2>&1 || { cat "t_$name/twin.log"; fail "twin $name"; }
  markers_args=()
  [ -f "t_$name/measured/insertion_markers.csv" ] && markers_args=(--measured-insertion-markers "t_$name/measured/insertion_markers.csv")
  [ -f "t_$name/measured/needle_force.csv" ] && markers_args+=(--measured-insertion-force "t_$name/measured/needle_force.csv")
  start=$(date +%s.%N)
  "$BIN/prostasim-diagnose" "${CASE[@]}" --measured-tip "t_$name/measured/tip.csv" "${markers_args[@]}" \
    --out-dir "t_$name/diagnosis" --no-figures > "t_$name/diagnose.log" 2>&1 \
    || { tail -20 "t_$name/diagnose.log"; fail "diagnose $name"; }
  end=$(date +%s.%N)
  [ "$(sha256sum model/model.json)" = "$sum_before" ] || fail "$name: the input model changed"
  if ! $PY - "t_$name" "$expected" "$start" "$end" <<'PY'; then failures=$((failures + 1)); fi
import json, sys
folder, expected, start, end = sys.argv[1], sys.argv[2].split(), float(sys.argv[3]), float(sys.argv[4])
expected = [] if expected == ["-"] else expected
truth = json.load(open(f"{folder}/measured/truth.json"))["insertion"]
report = json.load(open(f"{folder}/diagnosis/diagnosis.json"))
added = report["diagnosis"]["added_effects"]
values = report["diagnosis"]["final_values"]
snr = ", ".join(f"{k}: tip SNR {v['tip_snr']:.2f}, marker SNR {v['marker_snr']:.2f}, force SNR {v['force_snr']:.2f}, "
                f"noncentrality {v['noncentrality']:.0f}"
                for k, v in truth["signal_to_noise"].items())
ok, notes = True, []
if not expected and added:
    ok = False; notes.append(f"added {added} to noise-only data")
if len(expected) == 1 and (not added or added[0] != expected[0]):
    ok = False; notes.append(f"added {added}, expected {expected} first")
if len(expected) > 1 and sorted(added) != sorted(expected):
    ok = False; notes.append(f"added {added}, expected {expected} (both, in turn)")
for name in expected:
    if name not in values: continue
    for p, v in truth["effects"][name].items():
        fitted = values[name][0]
        err = abs(fitted - v) / abs(v)
        notes.append(f"{p} {fitted:.4g} (truth {v:.4g}, error {100 * err:.1f}%)")
        if err > 0.2: ok = False
ratio = report["rmse"]["tip_after_over_noise"]
notes.append(f"tip RMSE {report['rmse']['tip_before_mm']:.3f} -> {report['rmse']['tip_after_mm']:.3f} mm, after/noise {ratio:.2f}")
if ratio > 1.2: ok = False
# The corrected files rerun on a fresh condensation, the fit on reset ones: equal for the bevel
# (0 measured), within a few hundredths of a millimetre with shaft friction (its known loads).
mismatch = report["rerun_mismatch"]["tip_rms_mm"]
notes.append(f"rerun mismatch {mismatch:.2e} mm")
if mismatch > 0.05 * 0.1: ok = False; notes.append("corrected files do not reproduce the fit")
print(f"{'PASS' if ok else 'FAIL'} {folder}: added {added or 'nothing'}; {'; '.join(notes)}; "
      f"{end - start:.1f} s, {report['runs']} runs, {report['condensations']} condensations; SNR: {snr or 'none (no hidden effect)'}")
sys.exit(0 if ok else 1)
PY
done

# 3. The twin's tip file: columns, depths inside the tissue, truth kept apart.
$PY - <<'PY' || fail "twin tip outputs"
import csv, json
rows = list(csv.DictReader(open("t_bevel_up/measured/tip.csv")))
assert list(rows[0].keys()) == ["time_s", "depth_mm", "x_mm", "y_mm", "z_mm"], rows[0].keys()
depths = [float(r["depth_mm"]) for r in rows]
assert min(depths) > 0 and max(depths) <= 60.0 + 1e-6 and len(rows) >= 100, (min(depths), max(depths), len(rows))
t = json.load(open("t_bevel_up/measured/truth.json"))
assert t["insertion"]["effects"]["bevel_curvature"]["delta_kappa_per_mm"] == 0.002
PY

# 4. Bad input: exit 3, the problem named, nothing written, the model untouched.
expect_code() {  # expected code, words the message must contain, then the command
  local want=$1 words=$2; shift 2
  set +e; "$@" > bad.log 2>&1; local rc=$?; set -e
  [ $rc -eq "$want" ] || { cat bad.log; fail "exit $rc instead of $want: $*"; }
  grep -q -- "$words" bad.log || { cat bad.log; fail "message lacks \"$words\": $*"; }
}
GOOD=t_bevel_up/measured/tip.csv
mkdir -p bad
$PY - "$GOOD" <<'PY'
import csv, sys
rows = list(csv.DictReader(open(sys.argv[1])))
def write(name, header, rows_out):
    with open(f"bad/{name}", "w") as f:
        f.write(",".join(header) + "\n")
        for r in rows_out: f.write(",".join(str(x) for x in r) + "\n")
cols = ["time_s", "depth_mm", "x_mm", "y_mm", "z_mm"]
full = [[r[c] for c in cols] for r in rows]
write("no_z.csv", cols[:4], [r[:4] for r in full])
write("cm.csv", ["time_s", "depth_mm", "x_cm", "y_cm", "z_cm"], full)
write("deep.csv", cols, full + [[float(full[-1][0]) + 0.5, 75.0] + full[-1][2:]])
write("depth_cm.csv", cols, [[r[0], float(r[1]) / 10] + r[2:] for r in full])
write("few.csv", cols, full[:5])
PY
for f in no_z:z_mm cm:"unit mismatch" deep:"beyond the scenario" depth_cm:"disagrees with the scenario" few:"too few"; do
  file=${f%%:*}; words=${f#*:}
  expect_code 3 "$words" "$BIN/prostasim-diagnose" "${CASE[@]}" --measured-tip "bad/$file.csv" --out-dir "out_$file" --no-figures
  [ ! -e "out_$file" ] || fail "$file: output written on bad input"
done
# Markers during the insertion that the model's marker file lacks.
sed 's/^\([^,]*\),1,/\1,99,/' t_null/measured/insertion_markers.csv > bad/markers_unknown.csv
expect_code 3 "not among the model's markers" "$BIN/prostasim-diagnose" "${CASE[@]}" --measured-tip "$GOOD" \
  --measured-insertion-markers bad/markers_unknown.csv --out-dir out_markers --no-figures
[ ! -e out_markers ] || fail "markers: output written on bad input"
# Both experiments at once is a usage error.
expect_code 2 "one experiment per run" "$BIN/prostasim-diagnose" "${CASE[@]}" --measured-tip "$GOOD" \
  --measured-markers t_null/measured/insertion_markers.csv --out-dir out_both --no-figures
[ "$(sha256sum model/model.json)" = "$sum_before" ] || fail "the input model changed"

[ $failures -eq 0 ] || fail "$failures trial(s) failed"
echo "all ${#TRIALS[@]} trials hold; bad input refused"
