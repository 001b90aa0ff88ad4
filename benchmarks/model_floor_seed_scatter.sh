#!/bin/bash
# What drives the fine-mesh seed scatter (docs/benchmarks/diagnosis.md, "What drives the seed
# scatter"): noise-free twin data of the model and of its fine meshes (--truth fine-mesh) of seeds
# 2..5 under variants that each change one suspect: the Poisson ratio (locking), the organs'
# stiffness contrast (material interfaces) and the guide's contact sampling (surface_subdivision,
# surface_shape). The suspects' variants keep the contact points on the facets, as they were
# measured (the default then); `curved` and `curved_sub4` are the shape now the default.
#   benchmarks/model_floor_seed_scatter.sh BIN CASE OUT
# CASE: a case folder with model/, phantom/ and fine meshes CASE/floor/mesh_S (made by
# `prostasim-twin --truth fine-mesh --truth-mesh-seed S --truth-mesh-dir CASE/floor/mesh_S`).
# Each variant reuses those meshes: a copy whose model.json carries the variant's materials and
# whose truth_mesh.json key names the variant model's hash (the mesh itself is the same bytes, so
# meshing again would only cost time). Then: benchmarks/model_floor_seed_scatter.py OUT
set -euo pipefail
B=$(cd "$1" && pwd); C=$(cd "$2" && pwd); O=$3
mkdir -p "$O"; O=$(cd "$O" && pwd)
export OPENBLAS_NUM_THREADS=1 PROSTASIM_QUIET=1
SCEN=$(dirname "$B")/../data/scenarios/indentation.json
[ -e "$SCEN" ] || SCEN=$(cd "$(dirname "$0")/.." && pwd)/data/scenarios/indentation.json
variant() {  # name, python edit of an organ dict o (or of the scenario s)
  local name=$1 model_edit=$2 scenario_edit=$3 d=$O/$1
  mkdir -p "$d/model"
  /usr/bin/python3 - "$C" "$d" "$model_edit" "$scenario_edit" "$SCEN" <<'PY'
import hashlib, json, os, shutil, sys
case, d, model_edit, scenario_edit, scen = sys.argv[1:]
def edit(m):
    for o in m["organs"]:
        if "poisson_ratio" in o: exec(model_edit)
    return m
m = edit(json.load(open(f"{case}/model/model.json")))
for k in ("mesh", "node_sets"): m[k] = os.path.normpath(os.path.join(case, "model", m[k]))
json.dump(m, open(f"{d}/model/model.json", "w"), indent=2)
sha = hashlib.sha256(open(f"{d}/model/model.json", "rb").read()).hexdigest()
s = json.load(open(scen)); exec(scenario_edit); json.dump(s, open(f"{d}/scenario.json", "w"), indent=2)
for seed in (2, 3, 4, 5):
    t = f"{d}/mesh_{seed}"; shutil.rmtree(t, ignore_errors=True); shutil.copytree(f"{case}/floor/mesh_{seed}", t)
    json.dump(edit(json.load(open(f"{t}/model.json"))), open(f"{t}/model.json", "w"), indent=2)
    r = json.load(open(f"{t}/truth_mesh.json")); r["key"]["model_sha256"] = sha; json.dump(r, open(f"{t}/truth_mesh.json", "w"))
PY
  local twin=("$B/prostasim-twin" --model "$d/model/model.json" --phantom "$C/phantom/phantom.json" --markers "$C/phantom/markers.csv"
              --scenario-file "$d/scenario.json" --noise-free --seed 1)
  nice -n 10 "${twin[@]}" --out-dir "$d/same" > "$d/same.log" 2>&1
  for seed in 2 3 4 5; do
    nice -n 10 "${twin[@]}" --truth fine-mesh --truth-mesh-seed $seed --truth-mesh-dir "$d/mesh_$seed" --out-dir "$d/fine_$seed" > "$d/fine_$seed.log" 2>&1
    grep -q "made earlier" "$d/fine_$seed.log" || { echo "$name seed $seed: the fine mesh was made again"; exit 1; }
  done
  echo "$name done"
}
facets="s['guide']['contact']['surface_shape'] = 'facets'"
variant base "pass" "$facets"
variant nu_0.3 "o['poisson_ratio'] = 0.3" "$facets"
variant E_75_everywhere "o['young_modulus_kpa'] = 75.0" "$facets"
variant subdivision_4 "pass" "$facets; s['guide']['contact']['surface_subdivision'] = 4"
variant subdivision_8 "pass" "$facets; s['guide']['contact']['surface_subdivision'] = 8"
variant curved "pass" "s['guide']['contact']['surface_shape'] = 'curved'"
variant curved_sub4 "pass" "s['guide']['contact']['surface_shape'] = 'curved'; s['guide']['contact']['surface_subdivision'] = 4"
