#!/bin/bash
# The cost of realism: the same hidden effects diagnosed on data made by the diagnosis' own model
# (`prostasim-twin --truth same`), by the segmentation meshed again at 3.5x the tetrahedra
# (`--truth fine-mesh`) and by CalculiX (`calculix`: NLGEOM neo-Hookean; `calculix-linear`: its
# linear law, a control that reproduces the model), on a case folder with model/, mesh/, phantom/ (e.g. the coarse
# 14k-tetrahedron phantom of tests/stages/diagnose_coarse_case.sh). Prints one line per trial:
# truth kind, hidden effect, what was named in order, fitted values, magnitude error (each also on
# the refined meshes' scale with --model-floor-gain-meshes in FLOOR_OPTIONS), final RMSE
# over the noise (markers and force, or tip and needle force, before -> after), forward runs and
# the diagnosis' wall time.
#   benchmarks/diagnosis_truth_trials.sh build/bin CASE_DIR [TRUTHS] [TRIALS]
# TRUTHS: "same fine-mesh" (default), also calculix, calculix-linear, calculix-contact and
# calculix-contact-linear (ccx loaded through its own contact with the guide); a kind followed by /floor
# (e.g. fine-mesh/floor) diagnoses with `--model-floor refined` (the refined meshes and their
# predictions kept in truth_trials/model_floor for every trial); TRIALS: "name|effects|seed|insertion?"
# entries, one per line. TRAVEL_MM=10 sets the guide travel of the indentation (twin and diagnosis).
# The last columns: the residual after the last effect over noise + model floor per channel
# (model_floor.unexplained_residual of diagnosis.json; over the noise alone without a floor) and
# whether the diagnosis says the model still misses something outside the library.
# FLOOR_OPTIONS="--model-floor-unknown-fraction 0" adds options to the /floor diagnoses,
# DIAGNOSE_OPTIONS="--max-rounds 1" to every diagnosis, TWIN_OPTIONS="--truth-increments 8" to
# every twin; TRUTH_MESH_SEED=3 makes the fine-mesh
# truth on a mesh of that seed (default: the model mesh's + 1); TAG=x
# suffixes the trial folders (so variants do not overwrite each other). The calculix kinds keep
# ccx's runs in truth_trials/ccx_cache (`--truth-ccx-cache`): trials whose decks are the same bytes
# (the nulls, a hidden relaxation: noise and relaxation are applied after ccx) run ccx once.
set -euo pipefail
B=$(cd "$1" && pwd); cd "$2"
TRUTHS=${3:-"same fine-mesh"}
TRIALS=${4:-"bp|boundary_penalty=1.0|41|
prostate|organ_stiffness_bias:prostate=1.6|42|
null_a||43|
null_b||44|
bevel|bevel_curvature=0.004|45|insertion
friction|shaft_friction=4|46|insertion"}
CASE=(--model model/model.json --phantom phantom/phantom.json --markers phantom/markers.csv)
[ -z "${TRAVEL_MM:-}" ] || CASE+=(--travel-mm "$TRAVEL_MM")
export OPENBLAS_NUM_THREADS=1 PROSTASIM_QUIET=1
while IFS='|' read -r name effects seed insertion; do
  [ -n "$name" ] || continue
  for token in $TRUTHS; do
    truth=${token%/floor}
    floor=(--model-floor none)
    # shellcheck disable=SC2206  # FLOOR_OPTIONS: more --model-floor-* options, split on spaces
    [ "$token" = "$truth" ] || floor=(--model-floor refined --model-floor-dir truth_trials/model_floor ${FLOOR_OPTIONS:-})
    d=truth_trials/${token/\//_}_$name${TRAVEL_MM:+_${TRAVEL_MM}mm}${TAG:+_$TAG}
    rm -rf "$d" && mkdir -p "$d"
    case $truth in
      calculix-linear) kind=(--truth calculix --truth-law linear) ;;
      calculix-contact) kind=(--truth calculix --truth-loading contact) ;;
      calculix-contact-linear) kind=(--truth calculix --truth-law linear --truth-loading contact) ;;
      fine-mesh) kind=(--truth fine-mesh --truth-mesh-dir truth_trials/fine_mesh${TRUTH_MESH_SEED:+_seed$TRUTH_MESH_SEED}
                       ${TRUTH_MESH_SEED:+--truth-mesh-seed $TRUTH_MESH_SEED}) ;;
      *) kind=(--truth "$truth") ;;
    esac
    # ccx's runs kept for later trials: a null and a hidden relaxation give ccx the same deck.
    [[ $truth != calculix* ]] || kind+=(--truth-ccx-cache truth_trials/ccx_cache)
    # shellcheck disable=SC2206  # TWIN_OPTIONS: more prostasim-twin options, split on spaces
    twin=("${kind[@]}" ${TWIN_OPTIONS:-} --effects "$effects" --seed "$seed" --out-dir "$d/measured")
    if [ "$insertion" = insertion ]; then
      "$B/prostasim-twin" "${CASE[@]}" "${twin[@]}" --skip-indentation --no-insertion-markers > "$d/twin.log" 2>&1 \
        || { echo "twin $d failed"; tail -3 "$d/twin.log"; continue; }
      measured=(--measured-tip "$d/measured/tip.csv" --measured-insertion-force "$d/measured/needle_force.csv")
    else
      "$B/prostasim-twin" "${CASE[@]}" "${twin[@]}" > "$d/twin.log" 2>&1 || { echo "twin $d failed"; tail -3 "$d/twin.log"; continue; }
      measured=(--measured-markers "$d/measured/markers.csv" --measured-force "$d/measured/force.csv")
    fi
    s=$(date +%s.%N)
    "$B/prostasim-diagnose" "${CASE[@]}" "${measured[@]}" "${floor[@]}" ${DIAGNOSE_OPTIONS:-} --out-dir "$d/diagnosis" --no-figures --threads 2 \
      > "$d/diagnose.log" 2>&1 || { echo "diagnose $d failed"; tail -3 "$d/diagnose.log"; continue; }
    e=$(date +%s.%N)
    /usr/bin/python3 - "$d" "$token" "$name" "$s" "$e" <<'PY'
import json, sys
d, truth_kind, name, s, e = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4]), float(sys.argv[5])
t = json.load(open(f"{d}/measured/truth.json"))
r = json.load(open(f"{d}/diagnosis/diagnosis.json"))
hidden = dict(t["effects"])
added = list(r["diagnosis"]["added_effects"])
values = r["diagnosis"]["final_values"]
# --model-floor-gain-meshes: each fitted value also on the refined meshes' scale, its error beside.
refined = {(g["effect"], g["parameter"]): g["refined_value"] for g in r.get("model_floor", {}).get("mesh_gains", [])}
fitted, errors = [], []
for effect, v in values.items():
    spec = [c for c in r["candidates"] if c["effect"] == effect][0]
    on_refined = [refined.get((effect, q["name"])) for q in spec["parameters"]]
    fitted.append(f"{effect} {','.join(f'{x:.4g}' for x in v)}"
                  + (f" (refined {','.join(f'{x:.4g}' for x in on_refined if x is not None)})" if any(on_refined) else ""))
def error(effect, i, f, v):
    if effect.startswith(("organ", "interface")):  # relative to the distance from "no effect" (1)
        spec = [c for c in r["candidates"] if c["effect"] == effect][0]
        return abs(f - v) / abs(v - spec["parameters"][i]["null"])
    return abs(f - v) / abs(v)
for effect, params in hidden.items():
    if effect not in values: continue
    spec = [c for c in r["candidates"] if c["effect"] == effect][0]
    for i, (p, v) in enumerate(params.items()):
        on_model = f"{100 * error(effect, i, values[effect][i], v):.1f}%"
        g = refined.get((effect, spec["parameters"][i]["name"]))
        errors.append(on_model + (f" (refined {100 * error(effect, i, g, v):.1f}%)" if g is not None else ""))
hid = "; ".join(f"{k} {','.join(f'{x:.4g}' for x in p.values())}" for k, p in hidden.items()) or "none"
q = r["rmse"]
if "tip_before_mm" in q:  # insertion: tip over its noise, the device's axial force in mN
    fit = (f"tip {q['tip_before_mm'] / q['tip_noise_rmse_mm']:.2f} -> {q['tip_after_over_noise']:.2f}; "
           f"force {q['axial_force_before_mN']:.1f} -> {q['axial_force_after_mN']:.1f} mN")
else:  # indentation: markers and the guide force over their noise
    fit = (f"markers {q['before_over_noise']:.2f} -> {q['after_over_noise']:.2f}; force "
           f"{q['force_before_mN'] / q['force_noise_mN']:.1f} -> {q['force_after_mN'] / q['force_noise_mN']:.2f}")
u = r.get("model_floor", {}).get("unexplained_residual", {})
if r.get("model_floor", {}).get("mode") == "refined":  # "after" of the model with the floor's correction
    fit += " (with the floor's correction: " + ", ".join(f"{c} {v['rms_over_noise']:.2f}" for c, v in u["channels"].items()) + ")"
left = "; ".join(f"{c} {v['rms_over_noise_and_floor']:.2f}" for c, v in u.get("channels", {}).items()) or "-"
at = "the floor" if r.get("model_floor", {}).get("mode") == "refined" else "the noise"
left += " (misses something)" if u.get("unexplained") else f" (at {at})" if u else ""
print(f"| {truth_kind} | {name} | {hid} | {' then '.join(added) or 'nothing'} | {'; '.join(fitted) or '-'} | "
      f"{', '.join(errors) or '-'} | {fit} | {left} | {r.get('elastic_runs', r.get('runs'))} | {e - s:.0f} |", flush=True)
PY
  done
done <<< "$TRIALS"
