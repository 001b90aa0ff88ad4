#!/usr/bin/env bash
# The speed table where users wait, in one run: each figure next to its target, and where a peer
# runs here (gmsh for meshing, CalculiX for the static solve) the ratio measured in the same run.
# Every stage runs as shipped, through the driver, on the phantom demo case.
#   benchmarks/speed_table.sh                      # build/bin, build/bench, case in /tmp/speed_table
#   benchmarks/speed_table.sh --bin /other/build/bin --bench /other/build/bench --work /tmp/before
#   benchmarks/speed_table.sh --demo               # also the demo once built (fresh case, -j 2)
#   benchmarks/speed_table.sh --no-diagnose        # skip the diagnosis row (minutes)
#   benchmarks/speed_table.sh --two-effects        # also the two-effect diagnosis (minutes more)
#   benchmarks/speed_table.sh --tests build        # also ./run-tests.sh's test phase (ctest -j 2 in build)
# Prints a Markdown table (also written to WORK/speed_table.md) and the load before and after.
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
BIN=$ROOT/build/bin
BENCH=$ROOT/build/bench
WORK=/tmp/speed_table
DEMO=0
DIAGNOSE=1
TWO_EFFECTS=0
TESTS_DIR=""
# The two-effect case of docs/benchmarks/diagnosis.md: a boundary penalty and a stiffer prostate.
TWO_EFFECTS_SPEC="boundary_penalty=4.0;organ_stiffness_bias:prostate=1.6"
TWO_EFFECTS_SEED=31
while [ $# -gt 0 ]; do
  case "$1" in
    --bin) BIN=$(cd "$2" && pwd); shift 2 ;;
    --bench) BENCH=$(cd "$2" && pwd); shift 2 ;;
    --work) WORK=$2; shift 2 ;;
    --demo) DEMO=1; shift ;;
    --no-diagnose) DIAGNOSE=0; shift ;;
    --two-effects) TWO_EFFECTS=1; shift ;;
    --tests) TESTS_DIR=$(cd "$2" && pwd); shift 2 ;;
    -h|--help) sed -n 2,11p "$0"; exit 0 ;;
    *) echo "speed_table.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
  esac
done
for exe in prostasim prostasim-mesh prostasim-simulate prostasim-diagnose prostasim-twin; do
  [ -x "$BIN/$exe" ] || { echo "speed_table.sh: $BIN/$exe missing: build it (cmake --build build --target $exe)" >&2; exit 3; }
done
for exe in solver_benchmark mesh_benchmark; do
  [ -x "$BENCH/$exe" ] || { echo "speed_table.sh: $BENCH/$exe missing: build it (cmake --build build --target $exe)" >&2; exit 3; }
done
command -v python3 >/dev/null || { echo "speed_table.sh: python3 is needed to read the JSON reports" >&2; exit 3; }

mkdir -p "$WORK"
CASE=$WORK/case
rm -rf "$CASE"
LOAD_BEFORE=$(cut -d' ' -f1-3 /proc/loadavg)
# timed NAME CMD...: runs CMD (output to WORK/NAME.log); WALL and CPU (user + sys, children
# included: the driver waits for its stages) in seconds.
# Returns CMD's status (time(1) writes a line of its own before the figures when CMD fails).
timed() {
  local name=$1 rc=0; shift
  /usr/bin/time -f "%e %U %S" -o "$WORK/$name.time" "$@" >"$WORK/$name.log" 2>&1 || rc=$?
  read -r WALL u s < <(tail -n 1 "$WORK/$name.time")
  CPU=$(python3 -c "print(f'{$u + $s:.2f}')")
  return $rc
}
json() { python3 -c "import json,sys; d=json.load(open(sys.argv[1])); print(eval(sys.argv[2]))" "$1" "$2"; }
ratio() { python3 -c "a,b=float('$1'),float('$2'); print(f'{a/b:.1f}x' if b>0 else 'n/a')"; }

D="$BIN/prostasim"
"$D" init "$CASE" --phantom >/dev/null
# Inputs of the timed stages, untimed.
"$D" run -C "$CASE" -j 2 phantom segment >"$WORK/prepare.log" 2>&1

# 1. Meshing, the stage as shipped; gmsh on the same surfaces (its generate(3) only).
timed mesh "$D" run -C "$CASE" -j 1 mesh
MESH_S="$WALL s (CPU $CPU s)"
MESH_WALL=$WALL
Q=$CASE/mesh/mesh_quality.json
MESH_TETS=$(json "$Q" "d['tets']")
MESH_MIN=$(json "$Q" "round(d['dihedral_angle_deg']['min'], 2)")
MESH_BENCH_PEER_ONLY=1 "$BENCH/mesh_benchmark" --labels "$CASE/segment/labels_clean.nii.gz" \
  --organs "$CASE/segment/organs.csv" --json "$WORK/gmsh.json" >"$WORK/gmsh.log" 2>&1 || true
GMSH_S=$(json "$WORK/gmsh.json" "round(d[0]['seconds'], 2)" 2>/dev/null || echo n/a)
GMSH_MIN=$(json "$WORK/gmsh.json" "round(d[0]['quality']['dihedral_angle_deg']['min'], 2)" 2>/dev/null || echo n/a)
GMSH_TETS=$(json "$WORK/gmsh.json" "d[0]['quality']['tets']" 2>/dev/null || echo n/a)
GMSH_RATIO=$(ratio "$MESH_WALL" "$GMSH_S" 2>/dev/null || echo n/a)

"$D" run -C "$CASE" -j 1 materials >>"$WORK/prepare.log" 2>&1

# 2. Indentation, dynamic (the demo's mode), the stage as shipped.
timed dynamic "$D" run -C "$CASE" -j 1 simulate_indentation
DYN_S="$WALL s (CPU $CPU s)"
S=$CASE/results/indentation/summary.json
DYN_SOLVE=$(json "$S" "round(d['timings']['per_step_solve_ms'], 2)")
DYN_CONS=$(json "$S" "round(d['timings']['per_step_constraint_ms'], 2)")
DYN_STEP=$(json "$S" "round(d['timings']['stepping_s'], 2)")
DYN_SETUP=$(json "$S" "round(d['timings']['setup_s'], 2)")

# 3. Indentation, condensed: the same stage with --mode condensed (what the driver runs, mode changed).
timed condensed "$BIN/prostasim-simulate" --model "$CASE/model/model.json" --scenario-file "$ROOT/data/scenarios/indentation.json" \
  --markers "$CASE/phantom/markers.csv" --phantom "$CASE/phantom/phantom.json" \
  --scene-labels "$CASE/segment/labels_clean.nii.gz" --scene-organs "$CASE/segment/organs.csv" \
  --mode condensed --out-dir "$WORK/condensed"
CON_S="$WALL s (CPU $CPU s)"
S=$WORK/condensed/summary.json
CON_RATE=$(json "$S" "round(d['timings']['steps_per_s'])")
CON_CONS=$(json "$S" "round(d['timings']['per_step_constraint_ms'], 3)")
CON_SOLVE=$(json "$S" "round(d['timings']['per_step_solve_ms'], 3)")

# 4. Insertion 60 mm (condensed, as the demo runs it).
timed insertion "$D" run -C "$CASE" -j 1 simulate_insertion
INS_S="$WALL s (CPU $CPU s)"

# 5. Static solve against CalculiX on the same problem (the solver benchmark's push).
"$BENCH/solver_benchmark" --model "$CASE/model/model.json" \
  --steps 1 --repeats 1 --ccx >"$WORK/static.log" 2>&1
OURS_STATIC=$(sed -n 's/^static solve (ours, whole): \([0-9.]*\) s.*/\1/p' "$WORK/static.log")
CCX_STATIC=$(sed -n 's/^calculix: \([0-9.]*\) s wall.*/\1/p' "$WORK/static.log")
CCX_L2=$(sed -n 's/.*relative L2 \(.*\)$/\1/p' "$WORK/static.log")

# 6. Diagnosis of the indentation on the demo case (measurements from the twin).
DIAG_S="skipped (--no-diagnose)"; DIAG_RUNS=""
if [ "$DIAGNOSE" = 1 ]; then
  "$D" run -C "$CASE" -j 2 twin >>"$WORK/prepare.log" 2>&1
  timed diagnose "$D" run -C "$CASE" -j 1 diagnose
  DIAG_S="$WALL s (CPU $CPU s)"
  DIAG_RUNS=$(json "$CASE/diagnosis/diagnosis.json" "', '.join(d['added_effects']) + f'; {d[\"elastic_runs\"]} elastic runs'" 2>/dev/null || true)
fi

# 6b. The two-effect diagnosis: the twin's indentation with both effects hidden, diagnosed as the
# driver's diagnose stage runs it (same inputs and parameters, the other measurements).
TWO_S="not run (--two-effects)"; TWO_RUNS=""
if [ "$TWO_EFFECTS" = 1 ]; then
  TWO=$WORK/two_effects
  rm -rf "$TWO"
  "$BIN/prostasim-twin" --model "$CASE/model/model.json" --scenario-file "$ROOT/data/scenarios/indentation.json" \
    --markers "$CASE/phantom/markers.csv" --phantom "$CASE/phantom/phantom.json" --out-dir "$TWO/measured" \
    --effects "$TWO_EFFECTS_SPEC" --seed "$TWO_EFFECTS_SEED" >"$WORK/two_effects_twin.log" 2>&1
  if timed two_effects "$BIN/prostasim-diagnose" --model "$CASE/model/model.json" \
      --scenario-file "$ROOT/data/scenarios/indentation.json" --markers "$CASE/phantom/markers.csv" \
      --phantom "$CASE/phantom/phantom.json" --measured-markers "$TWO/measured/markers.csv" \
      --measured-force "$TWO/measured/force.csv" --out-dir "$TWO/diagnosis" --significance 0.01; then
    TWO_S="$WALL s (CPU $CPU s)"
    TWO_RUNS=$(json "$TWO/diagnosis/diagnosis.json" "', '.join(d['added_effects']) + f'; {d[\"elastic_runs\"]} elastic runs'" 2>/dev/null || true)
  else
    TWO_S="failed (see $WORK/two_effects.log)"
  fi
fi

# 7. ./run-demo.sh once built: what it runs after setup.sh (whose build step would be timed too
# when anything is out of date): the driver on a fresh phantom case, two stages at once.
DEMO_S="not run (--demo)"
if [ "$DEMO" = 1 ]; then
  rm -rf "$WORK/demo_case"
  "$D" init "$WORK/demo_case" --phantom >/dev/null
  if timed demo "$D" run -C "$WORK/demo_case" -j 2; then
    DEMO_S="$WALL s (CPU $CPU s)"
  else
    DEMO_S="failed (see $WORK/demo.log)"
  fi
fi

# 8. ./run-tests.sh's test phase: the command it runs after the build (ctest -j 2 in the build
# folder), last, so its load does not touch the rows above.
TESTS_S="not run (--tests BUILD_DIR)"
if [ -n "$TESTS_DIR" ]; then
  [ -f "$TESTS_DIR/CTestTestfile.cmake" ] || { echo "speed_table.sh: $TESTS_DIR is not a configured build folder" >&2; exit 3; }
  if timed tests ctest --test-dir "$TESTS_DIR" -j 2 --timeout 1500; then
    TESTS_S="$WALL s (CPU $CPU s), $(grep -o '[0-9]*% tests passed, [0-9]* tests failed out of [0-9]*' "$WORK/tests.log" | tail -n 1)"
  else
    TESTS_S="failed after $WALL s (see $WORK/tests.log)"
  fi
fi
LOAD_AFTER=$(cut -d' ' -f1-3 /proc/loadavg)

{
  echo "Speed table, $(date -u +%Y-%m-%dT%H:%MZ), $(nproc) cores, binaries $BIN"
  echo "load average before: $LOAD_BEFORE; after: $LOAD_AFTER"
  echo
  echo "| what | measured | target | peer, same run |"
  echo "|---|---|---|---|"
  echo "| prostasim-mesh (phantom), whole stage | $MESH_S, $MESH_TETS tets, min dihedral $MESH_MIN° | ≤ 6 s, min dihedral ≥ 12° | gmsh 4.8 generate(3) on our surfaces: $GMSH_S s, $GMSH_TETS tets, min dihedral $GMSH_MIN°; ours / gmsh $GMSH_RATIO |"
  echo "| indentation, dynamic (1,000 steps of 0.01 s), whole stage | $DYN_S (setup $DYN_SETUP s, stepping $DYN_STEP s: $DYN_SOLVE ms solve + $DYN_CONS ms constraints a step) | ≤ 6 s | SOFA (study / here): 80 s / 35.8 s |"
  echo "| indentation, condensed, the stage as shipped | $CON_S, stepping $CON_RATE steps/s ($CON_SOLVE ms solve + $CON_CONS ms constraints a step) | ≥ 1,000 steps/s | haptic rate 1 kHz |"
  echo "| insertion 60 mm, whole stage | $INS_S | ≤ 3 s | study 60 s |"
  echo "| static solve vs CalculiX (same problem, whole process) | ours $OURS_STATIC s, ccx $CCX_STATIC s: $(ratio "$CCX_STATIC" "$OURS_STATIC") (relative L2 $CCX_L2) | ≥ 2x | CalculiX 2.20 |"
  echo "| prostasim-diagnose (indentation), demo case | $DIAG_S${DIAG_RUNS:+ (named: $DIAG_RUNS)} | ≤ 60 s quiet | — |"
  echo "| prostasim-diagnose (indentation), two effects ($TWO_EFFECTS_SPEC, seed $TWO_EFFECTS_SEED), demo case | $TWO_S${TWO_RUNS:+ (named: $TWO_RUNS)} | ≤ 3 min quiet | — |"
  echo "| ./run-demo.sh once built (prostasim run -j 2, fresh case) | $DEMO_S | ≤ 90 s quiet | — |"
  echo "| ./run-tests.sh test phase (ctest -j 2) | $TESTS_S | ≤ 8 min | — |"
} | tee "$WORK/speed_table.md"
