#!/usr/bin/env bash
# The indentation stage as shipped (the speed table's command line; condensed, or --mode dynamic:
# the demo's mode), before and after a change, run alternately on the same case so that both see the same machine load; then the
# outputs compared (markers.csv, force.csv: the largest difference per mm / mN column) and the
# reruns of each side checked byte for byte (determinism).
#   benchmarks/condensed_before_after.sh --before /work/main/build/bin --case /tmp/cond_demo
#   benchmarks/condensed_before_after.sh --before B --after A --case C --runs 5 --work /tmp/cba
#   benchmarks/condensed_before_after.sh --mode dynamic --before /work/main/build/bin --case C
# CASE is a demo case built up to its materials (prostasim init C --phantom && prostasim run -C C
# materials). Prints per run: steps/s, the per-step split and the set-up from summary.json, CPU
# and the load.
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
AFTER=$ROOT/build/bin
BEFORE=""
CASE=""
RUNS=3
WORK=/tmp/condensed_before_after
MODE=condensed
while [ $# -gt 0 ]; do
  case "$1" in
    --before) BEFORE=$(cd "$2" && pwd); shift 2 ;;
    --after) AFTER=$(cd "$2" && pwd); shift 2 ;;
    --case) CASE=$(cd "$2" && pwd); shift 2 ;;
    --runs) RUNS=$2; shift 2 ;;
    --work) WORK=$2; shift 2 ;;
    --mode) MODE=$2; shift 2 ;;
    -h|--help) sed -n 2,11p "$0"; exit 0 ;;
    *) echo "condensed_before_after.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
  esac
done
[ -n "$BEFORE" ] && [ -n "$CASE" ] || { echo "condensed_before_after.sh: --before BIN and --case CASE are required (see --help)" >&2; exit 2; }
for b in "$BEFORE" "$AFTER"; do
  [ -x "$b/prostasim-simulate" ] || { echo "condensed_before_after.sh: $b/prostasim-simulate missing: build it (cmake --build build --target prostasim-simulate)" >&2; exit 3; }
done
[ -f "$CASE/model/model.json" ] || { echo "condensed_before_after.sh: $CASE/model/model.json missing: run prostasim run -C $CASE materials" >&2; exit 3; }
mkdir -p "$WORK"

run() {  # run SIDE BIN K
  local out=$WORK/$1$3
  rm -rf "$out"
  local load
  load=$(cut -d' ' -f1 /proc/loadavg)
  /usr/bin/time -f "%U %S" -o "$out.cpu" "$2/prostasim-simulate" --model "$CASE/model/model.json" \
    --scenario-file "$ROOT/data/scenarios/indentation.json" --markers "$CASE/phantom/markers.csv" \
    --phantom "$CASE/phantom/phantom.json" --scene-labels "$CASE/segment/labels_clean.nii.gz" \
    --scene-organs "$CASE/segment/organs.csv" --mode "$MODE" --out-dir "$out" >"$out.log" 2>&1
  python3 - "$out" "$1" "$load" <<'PY'
import json, sys
out, side, load = sys.argv[1:]
d = json.load(open(out + "/summary.json")); t = d["timings"]; g = d["gauss_seidel"]
user, sys_ = map(float, open(out + ".cpu").read().split())
n = d["steps"]
print(f"{side:6s} load {load:>5s}: {t['steps_per_s']:7.0f} steps/s, stepping {t['stepping_s']:.3f} s; per step "
      f"solve {1e3 * t['solve_s'] / n:.3f} ms, constraints {1e3 * t['constraint_resolution_s'] / n:.3f} ms "
      f"(W {1e3 * t['compliance_s'] / n:.3f}, Gauss-Seidel {1e3 * t['gauss_seidel_s'] / n:.3f}); "
      f"set-up {t['setup_s']:.2f} s (responses {t['response_back_solves_s']:.2f} s), fields {t['field_output_s']:.2f} s; "
      f"whole stage {t['total_s']:.2f} s, CPU {user + sys_:.2f} s; max rows {g['max_rows']}, max sweeps {g['max_iterations_used']}")
PY
}
for k in $(seq 1 "$RUNS"); do
  run before "$BEFORE" "$k"
  run after "$AFTER" "$k"
done
python3 - "$WORK" "$RUNS" "$ROOT/benchmarks" <<'PY'
import filecmp, sys
work, runs, here = sys.argv[1], int(sys.argv[2]), sys.argv[3]
sys.path.insert(0, here)
from compare_case_outputs import csv_difference
for name in ("markers.csv", "force.csv"):
    worst, problem = csv_difference(f"{work}/before1/{name}", f"{work}/after1/{name}")
    if worst is None:
        print(f"{name}: {problem}"); continue
    mm = max([v for h, v in worst.items() if h.endswith("_mm") and not h.startswith("gs_")] or [0.0])
    mn = max([v for h, v in worst.items() if h.endswith("_mN")] or [0.0])
    print(f"{name}: before vs after, largest difference {mm:.3e} mm, {mn:.3e} mN")
    for side in ("before", "after"):
        same = all(filecmp.cmp(f"{work}/{side}1/{name}", f"{work}/{side}{k}/{name}", shallow=False)
                   for k in range(2, runs + 1))
        print(f"  {side} reruns byte-identical: {same}")
PY
