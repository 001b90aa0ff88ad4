#!/bin/bash
# The twin loop of insertion planning: per case a hidden needle effect in the truth (bevel
# curvature: the truth's kappa = the scenario's + DELTA), a first insertion "measured" by
# prostasim-twin (ultrasound tip, seeded noise), prostasim-diagnose fits it from that insertion;
# then seeded prostate targets are planned on the uncorrected model and on the corrected
# model + scenario, and both plans are executed in the truth (prostasim-plan --execute). Prints
# per case the truth, the fitted value and the RMS / max target error of both plans.
#   benchmarks/planning_twin.sh BIN_DIR CASE_DIR [WORK_DIR]
# CASE_DIR: model/model.json, mesh/mesh.vtu, phantom/{phantom.json,markers.csv}.
# CASES: "seed:delta_kappa" list (default 5 cases); TARGETS per case (default 4).
set -euo pipefail
BIN=${1:?bin dir}; CASE=${2:?case dir}; W=${3:-/tmp/planning_twin}
TOOLS=${TOOLS_BIN:-$BIN}  # prostasim-twin and prostasim-diagnose (another build may give them)
SRC=$(cd "$(dirname "$0")/.." && pwd)
CASES=${CASES:-"41:0.006 42:0.010 43:0.015 44:-0.003 45:0.008"}
TARGETS=${TARGETS:-4}
PY=/usr/bin/python3
mkdir -p "$W"
export PROSTASIM_QUIET=1 OPENBLAS_NUM_THREADS=1
M="$CASE/model/model.json"
TWIN_CASE=(--model "$M" --phantom "$CASE/phantom/phantom.json" --markers "$CASE/phantom/markers.csv")
echo "load before: $(uptime)"
# The planning section used for every model (tight tolerance: the plan's own error stays far
# below the errors compared).
with_planning() {  # in.json out.json [kappa_override]
  $PY - "$@" <<'PY'
import json, sys
j = json.load(open(sys.argv[1]))
if len(sys.argv) > 3:
    j["needle"]["kappa_bevel_per_mm"] = float(sys.argv[3])
j["planning"] = {"tolerance_mm": 0.01}
json.dump(j, open(sys.argv[2], "w"), indent=1)
PY
}
KAPPA=$($PY -c "import json; print(json.load(open('$SRC/data/scenarios/insertion.json'))['needle']['kappa_bevel_per_mm'])")
with_planning "$SRC/data/scenarios/insertion.json" "$W/uncorrected.json"
for c in $CASES; do
  seed=${c%%:*}; delta=${c#*:}
  D="$W/case_$seed"; rm -rf "$D"; mkdir -p "$D"
  "$TOOLS/prostasim-twin" "${TWIN_CASE[@]}" --skip-indentation --no-insertion-markers --effects "bevel_curvature=$delta" \
    --seed "$seed" --out-dir "$D/measured" > "$D/twin.log" 2>&1 || { cat "$D/twin.log"; exit 1; }
  "$TOOLS/prostasim-diagnose" "${TWIN_CASE[@]}" --measured-tip "$D/measured/tip.csv" --out-dir "$D/diagnosis" \
    --no-figures > "$D/diagnose.log" 2>&1 || { tail -20 "$D/diagnose.log"; exit 1; }
  with_planning "$SRC/data/scenarios/insertion.json" "$D/truth.json" "$($PY -c "print($KAPPA + $delta)")"
  with_planning "$D/diagnosis/scenario_corrected.json" "$D/corrected.json"
  $PY "$SRC/benchmarks/prostate_targets.py" "$CASE/mesh/mesh.vtu" "$D/targets.csv" "$seed" "$TARGETS" > /dev/null
  "$BIN/prostasim-plan" --model "$M" --scenario-file "$W/uncorrected.json" --targets "$D/targets.csv" \
    --out-dir "$D/plan_uncorrected" --field-every 0 --no-figures > "$D/plan_uncorrected.log" 2>&1 || { cat "$D/plan_uncorrected.log"; exit 1; }
  "$BIN/prostasim-plan" --model "$D/diagnosis/model_corrected.json" --scenario-file "$D/corrected.json" \
    --targets "$D/targets.csv" --out-dir "$D/plan_corrected" --field-every 0 --no-figures > "$D/plan_corrected.log" 2>&1 \
    || { cat "$D/plan_corrected.log"; exit 1; }
  for which in uncorrected corrected; do
    "$BIN/prostasim-plan" --model "$M" --scenario-file "$D/truth.json" --execute "$D/plan_$which/plan.json" \
      --out-dir "$D/executed_$which" > "$D/executed_$which.log" 2>&1 || { cat "$D/executed_$which.log"; exit 1; }
  done
done
echo "load after: $(uptime)"
$PY - "$W" "$KAPPA" $CASES <<'PY'
import json, sys
w, kappa, cases = sys.argv[1], float(sys.argv[2]), sys.argv[3:]
print("| case (seed) | truth kappa (1/mm) | diagnosed kappa (1/mm) | added effects | uncorrected plan in truth, RMS / max (mm) | corrected plan in truth, RMS / max (mm) | ratio |")
print("|---|---|---|---|---|---|---|")
ratios = []
for c in cases:
    seed, delta = c.split(":")
    d = f"{w}/case_{seed}"
    diag = json.load(open(f"{d}/diagnosis/diagnosis.json"))
    corrected = json.load(open(f"{d}/corrected.json"))["needle"]["kappa_bevel_per_mm"]
    u = json.load(open(f"{d}/executed_uncorrected/execution.json"))
    k = json.load(open(f"{d}/executed_corrected/execution.json"))
    ratio = k["rms_error_mm"] / u["rms_error_mm"] if u["rms_error_mm"] > 0 else float("nan")
    ratios.append(ratio)
    print(f"| {seed} | {kappa + float(delta):.4f} | {corrected:.4f} | {', '.join(diag['diagnosis']['added_effects']) or '-'} | "
          f"{u['rms_error_mm']:.4f} / {u['max_error_mm']:.4f} | {k['rms_error_mm']:.4f} / {k['max_error_mm']:.4f} | {ratio:.2f} |")
print(f"\ncorrected / uncorrected RMS target error: max {max(ratios):.2f}, all <= 0.5: {all(r <= 0.5 for r in ratios)}")
PY
