#!/bin/bash
# The default-size phantom case of the full-size fine-mesh trials (docs/benchmarks/diagnosis.md,
# "The fine-mesh truth on the default-size phantom"): the bundled phantom through the default chain
# (36,019 tetrahedra), its model, and curved.json (data/scenarios/indentation.json with the guide's
# contact points on its curved surface, which is the default now: the trials' commands name it).
#   benchmarks/full_size_case.sh BIN CASE [element|nodal_average]
# then the trials (the truth mesh and the floor's 16 refined meshes are made by the first trial and
# kept in CASE/truth_trials; one line of benchmarks/trials/indentation_effects22_nulls5.txt per trial):
#   FLOOR_OPTIONS="--model-floor-form modal --model-floor-meshes 16 --model-floor-along-candidates" \
#   TWIN_OPTIONS="--scenario-file curved.json" DIAGNOSE_OPTIONS="--scenario-file curved.json --screen-past-noise" \
#   TAG=x benchmarks/diagnosis_truth_trials.sh BIN CASE "fine-mesh/floor" "$(cat benchmarks/trials/indentation_effects22_nulls5.txt)"
# (the eighth session adds --model-floor-along-size largest to FLOOR_OPTIONS: the floor that holds on other truth
# meshes, TRUTH_MESH_SEED=3..9; the ninth meshes truth and floor at one cell size instead, with the mean:
# FLOOR_OPTIONS += --model-floor-cell-size-mm 4.15, TWIN_OPTIONS += --truth-cell-size-mm 4.15, see
# docs/benchmarks/diagnosis.md "Truth and floor meshes at one cell size")
set -euo pipefail
B=$(cd "$1" && pwd); R=$(cd "$(dirname "$0")/.." && pwd)
VOLUMETRIC=()  # the product's default (element) as the materials stage writes it without the option
[ "${3:-element}" = element ] || VOLUMETRIC=(--volumetric "$3")
mkdir -p "$2" && cd "$2"
export OPENBLAS_NUM_THREADS=1
"$B/prostasim-phantom" --out-dir phantom --seed 1
"$B/prostasim-segment" --labels phantom/labels.nii.gz --label-table "$R/data/label_tables/phantom.csv" --out-dir segment
"$B/prostasim-mesh" --labels segment/labels_clean.nii.gz --organs segment/organs.csv --out-dir mesh --target-tets 35000 --seed 1
"$B/prostasim-materials" --mesh mesh/mesh.msh --node-sets mesh/node_sets.json --organs segment/organs.csv \
  --materials "$R/data/materials.csv" --output model/model.json --element linear --mass lumped "${VOLUMETRIC[@]}"
/usr/bin/python3 - "$R/data/scenarios/indentation.json" curved.json <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
s['guide']['contact']['surface_shape'] = 'curved'
json.dump(s, open(sys.argv[2], 'w'), indent=2)
PY
