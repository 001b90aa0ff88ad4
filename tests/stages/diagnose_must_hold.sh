#!/bin/bash
# ctest-cost: 100
# ctest-fixture: diagnose_coarse_case
# The issue's must-hold trials on a coarse default phantom (~14k tetrahedra): for hidden effects
# over seeds and magnitudes, prostasim-diagnose names the hidden effect first, the fitted
# magnitude is within 20% of the truth and the final marker RMSE is within 1.2 x the noise RMS;
# two hidden effects are both found in turn; a negative control adds nothing; the hyperelastic
# material (neo-Hookean implicit Euler in the twin) is named only when it is hidden; every
# candidate has its detection limits. Each trial prints its signal-to-noise (from
# truth.json) and its outcome.
# ctest runs seven trials (each effect class: penalty, organ stiffness, relaxation, interface,
# hyperelastic; two hidden effects; a negative control; ~10-30 s of CPU each) and checks that one
# forward run at a time gives the same diagnosis.json as two (the relaxation trial again with
# --threads 1); PROSTASIM_DIAGNOSE_TRIALS=full runs all 15 (the second magnitudes and organs too).
source "$PROSTASIM_SOURCE_DIR/tests/stages/support/diagnose_coarse_work.sh"
# 1. The coarse phantom model of the diagnose_coarse_case fixture, linked read-only.
diagnose_coarse_work diagnose_must_hold

# 2. Trials: name | effects | seed | expected effects in order (space separated; "-" for none)
TRIALS=(
  "bp_low|boundary_penalty=0.3|11|boundary_penalty"
  "bp_high|boundary_penalty=1.5|12|boundary_penalty"
  "prostate_soft|organ_stiffness_bias:prostate=0.6|13|organ_stiffness_bias:prostate"
  "prostate_stiff|organ_stiffness_bias:prostate=1.8|14|organ_stiffness_bias:prostate"
  "adipose_stiff|organ_stiffness_bias:adipose=1.5|15|organ_stiffness_bias:adipose"
  "rectal_soft|organ_stiffness_bias:rectal_wall=0.6|16|organ_stiffness_bias:rectal_wall"
  "visco|viscoelastic_relaxation=4,0.3|17|viscoelastic_relaxation"
  "visco_fast|viscoelastic_relaxation=1.5,0.15|18|viscoelastic_relaxation"
  "interface|interface_sliding=0.2|19|interface_sliding"
  "interface_mild|interface_sliding=0.5|20|interface_sliding"
  "two_effects|boundary_penalty=0.8;viscoelastic_relaxation=3,0.25|21|boundary_penalty viscoelastic_relaxation"
  "hyperelastic|hyperelastic_material=1|24|hyperelastic_material"
  "hyperelastic_half|hyperelastic_material=0.6|25|hyperelastic_material"
  "null_a||22|-"
  "null_b||23|-"
)
if [ "${PROSTASIM_DIAGNOSE_TRIALS:-}" != full ]; then
  TRIALS=("${TRIALS[0]}" "${TRIALS[2]}" "${TRIALS[6]}" "${TRIALS[8]}" "${TRIALS[10]}" "${TRIALS[11]}" "${TRIALS[13]}")
fi

failures=0
for trial in "${TRIALS[@]}"; do
  IFS='|' read -r name effects seed expected <<< "$trial"
  rm -rf "t_$name" && mkdir -p "t_$name"
  "$BIN/prostasim-twin" "${CASE[@]}" --effects "$effects" --seed "$seed" --out-dir "t_$name/measured" \
    > "t_$name/twin.log" 2>&1 || { cat "t_$name/twin.log"; fail "twin $name"; }
  cp model/model.json "t_$name/model_before.json"
  start=$(date +%s.%N)
  "$BIN/prostasim-diagnose" "${CASE[@]}" --measured-markers "t_$name/measured/markers.csv" \
    --measured-force "t_$name/measured/force.csv" --out-dir "t_$name/diagnosis" --no-figures --threads 2 \
    > "t_$name/diagnose.log" 2>&1 || { tail -20 "t_$name/diagnose.log"; fail "diagnose $name"; }
  end=$(date +%s.%N)
  cmp -s model/model.json "t_$name/model_before.json" || fail "$name: the input model changed"
  if ! $PY - "t_$name" "$expected" "$start" "$end" <<'PY'; then failures=$((failures + 1)); fi
import json, sys
folder, expected, start, end = sys.argv[1], sys.argv[2].split(), float(sys.argv[3]), float(sys.argv[4])
expected = [] if expected == ["-"] else expected
truth = json.load(open(f"{folder}/measured/truth.json"))
report = json.load(open(f"{folder}/diagnosis/diagnosis.json"))
added = report["diagnosis"]["added_effects"]
values = report["diagnosis"]["final_values"]
snr = ", ".join(f"{k}: noncentrality {v['noncentrality']:.0f}, marker SNR {v['marker_snr']:.2f}, force SNR {v['force_snr']:.1f}"
                for k, v in truth["signal_to_noise"].items())
ok, notes = True, []
if added != expected and sorted(added) != sorted(expected):
    ok = False; notes.append(f"added {added}, expected {expected}")
elif expected and added[0] != expected[0] and len(expected) == 1:
    ok = False; notes.append(f"named {added[0]} first")
for name in expected:
    if name not in values: continue
    for p, v in truth["effects"][name].items():
        spec = [c for c in report["candidates"] if c["effect"] == name][0]
        index = [q["name"] for q in spec["parameters"]].index(p)
        null = spec["parameters"][index]["null"]
        fitted = values[name][index]
        # Relative to the distance from "no effect" (a factor 0.6 is 40% away from 1).
        err = abs(fitted - v) / abs(v - null) if name.startswith(("organ", "interface")) else abs(fitted - v) / abs(v)
        notes.append(f"{p} {fitted:.4g} (truth {v:.4g}, error {100 * err:.1f}%)")
        if err > 0.2: ok = False
ratio = report["rmse"]["after_over_noise"]
notes.append(f"RMSE after/noise {ratio:.2f}")
if ratio > 1.2: ok = False
# The corrected model read back from its files must reproduce the fit in the same experiment
# (it once moved the anatomy pose with interface_sliding's layers: 56 mN, 0.03 mm).
rerun = report["rerun_mismatch"]
notes.append(f"rerun mismatch {rerun['marker_rms_mm']:.1e} mm, {rerun['force_rms_mN']:.1e} mN")
if rerun["marker_rms_mm"] > 0.05 * 0.08 or rerun["force_rms_mN"] > 0.05 * 20:
    ok = False; notes.append("corrected files do not reproduce the fit")
# Detection limits: every candidate has them (against the model as given), and the 90 % limit of
# each parameter lies farther from its null than the 50 % one.
limits = report["diagnosis"]["detection_limits"]
every = [c["effect"] for c in report["candidates"]]
if sorted(limits) != sorted(every):
    ok = False; notes.append(f"detection limits for {sorted(limits)}, expected {sorted(every)}")
for effect, entries in limits.items():
    shift = {(d["parameter"], d["power"]): d["shift"] for d in entries}
    for (parameter, power), s in shift.items():
        if power == 0.5 and s is not None and not s < shift[(parameter, 0.9)]:
            ok = False; notes.append(f"{effect} {parameter}: 90 % limit {shift[(parameter, 0.9)]} not beyond 50 % {s}")
if not expected and "smallest changes these data would show" not in open(f"{folder}/diagnosis/diagnosis.txt").read():
    ok = False; notes.append("the story does not give the detection limits")
if "hyperelastic_material" in added and "hyperelastic_material" not in expected:
    ok = False; notes.append("named hyperelastic_material, which is not hidden")
print(f"{'PASS' if ok else 'FAIL'} {folder}: added {added or 'nothing'}; {'; '.join(notes)}; "
      f"{end - start:.1f} s, {report['elastic_runs']} runs; SNR: {snr or 'none (no hidden effect)'}")
sys.exit(0 if ok else 1)
PY
done
# 3. The same diagnosis with one forward run at a time: the same statistics to the last bit.
"$BIN/prostasim-diagnose" "${CASE[@]}" --measured-markers t_visco/measured/markers.csv \
  --measured-force t_visco/measured/force.csv --out-dir t_visco/diagnosis_serial --no-figures --threads 1 \
  > t_visco/diagnose_serial.log 2>&1 || { tail -20 t_visco/diagnose_serial.log; fail "diagnose visco --threads 1"; }
$PY - t_visco <<'PY' || failures=$((failures + 1))
import json, sys
two = json.load(open(f"{sys.argv[1]}/diagnosis/diagnosis.json"))
one = json.load(open(f"{sys.argv[1]}/diagnosis_serial/diagnosis.json"))
same = all(json.dumps(two[k], sort_keys=True) == json.dumps(one[k], sort_keys=True)
           for k in ("diagnosis", "rmse", "added_effects", "elastic_runs"))
print(f"{'PASS' if same else 'FAIL'} visco with --threads 1 and 2: {'the same' if same else 'different'} diagnosis "
      f"({one['elastic_runs']} elastic runs, {one['wall_s']:.1f} s against {two['wall_s']:.1f} s)")
sys.exit(0 if same else 1)
PY
# 4. --no-detection-limits: the same diagnosis of a null without the limits and their runs.
"$BIN/prostasim-diagnose" "${CASE[@]}" --measured-markers t_null_a/measured/markers.csv \
  --measured-force t_null_a/measured/force.csv --out-dir t_null_a/diagnosis_no_limits --no-figures --threads 2 \
  --no-detection-limits > t_null_a/diagnose_no_limits.log 2>&1 \
  || { tail -20 t_null_a/diagnose_no_limits.log; fail "diagnose null_a --no-detection-limits"; }
$PY - t_null_a <<'PY' || failures=$((failures + 1))
import json, sys
with_limits = json.load(open(f"{sys.argv[1]}/diagnosis/diagnosis.json"))
without = json.load(open(f"{sys.argv[1]}/diagnosis_no_limits/diagnosis.json"))
same = all(with_limits["diagnosis"][k] == without["diagnosis"][k] for k in ("added_effects", "final_values", "conclusion"))
ok = same and not without["diagnosis"]["detection_limits"] and with_limits["diagnosis"]["detection_limits"] \
    and without["elastic_runs"] < with_limits["elastic_runs"]
print(f"{'PASS' if ok else 'FAIL'} null_a with --no-detection-limits: {'the same' if same else 'a different'} diagnosis, "
      f"{len(without['diagnosis']['detection_limits'])} limits, {without['elastic_runs']} elastic runs "
      f"(with the limits: {with_limits['elastic_runs']})")
sys.exit(0 if ok else 1)
PY
[ $failures -eq 0 ] || fail "$failures trial(s) failed"
echo "all ${#TRIALS[@]} trials hold"
