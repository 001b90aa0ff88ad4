#!/bin/bash
# Insertion speed on a model (the target: 60 mm at 1 mm/s, 1 s steps, target <= 3 s of process
# wall time): prostasim-simulate --scenario insertion, responses on first use (the default)
# against all declared responses up front (PROSTASIM_EAGER_RESPONSES=1, the behaviour before),
# each run REPEATS times (one run also with OPENBLAS_NUM_THREADS=1: on a loaded machine two BLAS
# threads spin against each other); prints min and median of the process wall time (/usr/bin/time), the
# set-up and stepping split from summary.json, steps/s and peak RSS, and the machine load.
#   benchmarks/needle_insertion.sh BIN_DIR MODEL_JSON [WORK_DIR]     (REPEATS=3 by default)
set -euo pipefail
BIN=${1:?bin dir}; MODEL=${2:?model.json}; W=${3:-/tmp/needle_insertion_bench}
REPEATS=${REPEATS:-3}
mkdir -p "$W"
export PROSTASIM_QUIET=1
echo "load before: $(uptime)"
run() {  # name, env assignments..., -- simulate options...
  local name=$1; shift
  local envs=()
  while [ "$1" != "--" ]; do envs+=("$1"); shift; done
  shift
  for r in $(seq 1 "$REPEATS"); do
    local out="$W/$name.$r"
    rm -rf "$out"
    env "${envs[@]}" /usr/bin/time -f "%e %U %S %M" -o "$out.time" \
      "$BIN/prostasim-simulate" --model "$MODEL" --scenario insertion --out-dir "$out" "$@" > "$out.log" 2>&1
  done
}
run on_demand_vtu10 PROSTASIM_EAGER_RESPONSES=0 --
run on_demand_vtu10_blas1 PROSTASIM_EAGER_RESPONSES=0 OPENBLAS_NUM_THREADS=1 --
run on_demand_novtu PROSTASIM_EAGER_RESPONSES=0 -- --vtu-every 0
run eager_vtu10 PROSTASIM_EAGER_RESPONSES=1 --
run on_demand_10ms_novtu PROSTASIM_EAGER_RESPONSES=0 -- --vtu-every 0 --time-step 0.01
run eager_10ms_novtu PROSTASIM_EAGER_RESPONSES=1 -- --vtu-every 0 --time-step 0.01
echo "load after: $(uptime)"
/usr/bin/python3 - "$W" "$REPEATS" <<'PY'
import json, statistics, sys
w, repeats = sys.argv[1], int(sys.argv[2])
names = ["on_demand_vtu10", "on_demand_vtu10_blas1", "on_demand_novtu", "eager_vtu10", "on_demand_10ms_novtu", "eager_10ms_novtu"]
print("| run | steps | process wall min / median (s) | cpu user+sys median (s) | set-up min / median (s) | stepping min / median (s) | steps/s median | response columns | peak RSS (MiB) |")
print("|---|---|---|---|---|---|---|---|---|")
wall_median = {}
for n in names:
    walls, cpus, setups, steps_s, rates, rss = [], [], [], [], [], []
    for r in range(1, repeats + 1):
        e, u, s_, m = open(f"{w}/{n}.{r}.time").read().split()[-4:]
        walls.append(float(e)); cpus.append(float(u) + float(s_)); rss.append(float(m) / 1024)
        s = json.load(open(f"{w}/{n}.{r}/summary.json"))
        t = s["timings"]
        setups.append(t["setup_s"]); steps_s.append(t["stepping_s"]); rates.append(t["steps_per_s"])
        steps, cols = s["steps"], t["response_columns"]
    med = statistics.median
    wall_median[n] = med(walls)
    print(f"| {n} | {steps} | {min(walls):.2f} / {med(walls):.2f} | {med(cpus):.2f} | {min(setups):.2f} / {med(setups):.2f} | "
          f"{min(steps_s):.2f} / {med(steps_s):.2f} | {med(rates):.0f} | {cols} | {max(rss):.0f} |")
print(f"1 s steps, VTU every 10: median wall {wall_median['on_demand_vtu10']:.2f} s = "
      f"{60 / wall_median['on_demand_vtu10']:.1f} x faster than the study's 60 s, "
      f"{wall_median['eager_vtu10'] / wall_median['on_demand_vtu10']:.1f} x faster than eager responses")
# Same results: tips of the on-demand and eager runs.
a = json.load(open(f"{w}/on_demand_vtu10.1/summary.json"))["needle"]["final_tip_mm"]
b = json.load(open(f"{w}/eager_vtu10.1/summary.json"))["needle"]["final_tip_mm"]
print("final tip difference on-demand vs eager: %.2e mm" % max(abs(x - y) for x, y in zip(a, b)))
PY
