#!/bin/bash
# Insertion planning on a meshed case: N seeded random targets inside the prostate (uniform by
# volume over the mesh's prostate tetrahedra, read from mesh/mesh.vtu), planned with
# prostasim-plan in one process (set-up once) and, for the first three, one process per target
# (set-up included per target; no field output or figure in either). Prints per target the
# straight-line plan's miss, the planned miss, iterations, forward runs and wall seconds, and the
# counts within 0.5 mm; the machine load.
#   benchmarks/planning.sh BIN_DIR CASE_DIR [WORK_DIR] [SCENARIO_FILE]
# CASE_DIR holds model/model.json and mesh/mesh.vtu (tests/stages/phantom_case.sh makes one).
# SEED (default 1) and TARGETS (default 20) from the environment.
set -euo pipefail
BIN=${1:?bin dir}; CASE=${2:?case dir}; W=${3:-/tmp/planning_bench}; SCENARIO=${4:-}
SEED=${SEED:-1}; TARGETS=${TARGETS:-20}
PY=/usr/bin/python3
mkdir -p "$W"
export PROSTASIM_QUIET=1
echo "load before: $(uptime)"
$PY "$(dirname "$0")/prostate_targets.py" "$CASE/mesh/mesh.vtu" "$W/targets.csv" "$SEED" "$TARGETS"
SCEN=()
[ -n "$SCENARIO" ] && SCEN=(--scenario-file "$SCENARIO")
rm -rf "$W/all"
/usr/bin/time -f "%e %U %S %M" -o "$W/all.time" "$BIN/prostasim-plan" --model "$CASE/model/model.json" "${SCEN[@]}" \
  --targets "$W/targets.csv" --out-dir "$W/all" --field-every 0 --no-figures > "$W/all.log" 2>&1 || { cat "$W/all.log"; exit 1; }
for k in 1 2 3; do
  head -1 "$W/targets.csv" > "$W/single_$k.csv"; sed -n "$((k + 1))p" "$W/targets.csv" >> "$W/single_$k.csv"
  rm -rf "$W/single_$k"
  /usr/bin/time -f "%e %U %S %M" -o "$W/single_$k.time" "$BIN/prostasim-plan" --model "$CASE/model/model.json" \
    "${SCEN[@]}" --targets "$W/single_$k.csv" --out-dir "$W/single_$k" --field-every 0 --no-figures > "$W/single_$k.log" 2>&1 || { cat "$W/single_$k.log"; exit 1; }
done
echo "load after: $(uptime)"
$PY - "$W" <<'PY'
import json, sys
w = sys.argv[1]
j = json.load(open(f"{w}/all/plan.json"))
wall, user, sys_, rss = open(f"{w}/all.time").read().split()
print(f"| target | x, y, z (mm) | straight-line miss (mm) | planned miss (mm) | iterations | forward runs | wall (s) | status |")
print("|---|---|---|---|---|---|---|---|")
within = 0
for p in j["plans"]:
    t = p["target_ras_mm"]
    within += p["residual_error_mm"] <= 0.5 and p["reached"]
    extra = "" if p["reached"] else f"; closest {[round(c, 2) for c in p['closest_reachable_point_mm']]}, binding: {'; '.join(p['binding_constraints'])}"
    print(f"| {p['target']} | {t[0]:.1f}, {t[1]:.1f}, {t[2]:.1f} | {p['straight_line']['error_mm']:.3f} | "
          f"{p['residual_error_mm']:.4f} | {p['iterations']} | {p['forward_runs']} | {p['wall_s']:.2f} | {p['status']}{extra} |")
n = len(j["plans"])
sm = sorted(p["straight_line"]["error_mm"] for p in j["plans"])
runs = [p["forward_runs"] for p in j["plans"]]
secs = [p["wall_s"] for p in j["plans"]]
print(f"\nwithin 0.5 mm (reached): {within}/{n}; straight-line miss median {sm[n // 2]:.3f} mm, max {sm[-1]:.3f} mm; "
      f"planned miss max {max(p['residual_error_mm'] for p in j['plans']):.4f} mm")
print(f"forward runs per plan: mean {sum(runs) / n:.1f}, max {max(runs)}; planning wall per target: mean {sum(secs) / n:.2f} s, "
      f"max {max(secs):.2f} s; set-up {j['setup_s']:.2f} s")
print(f"one process, {n} targets: wall {float(wall):.1f} s ({float(wall) / n:.2f} s per target), CPU {float(user) + float(sys_):.1f} s, "
      f"peak RSS {int(rss) / 1024:.0f} MiB; response nodes {j['response_nodes']}")
for k in (1, 2, 3):
    wall, user, sys_, rss = open(f"{w}/single_{k}.time").read().split()
    s = json.load(open(f"{w}/single_{k}/plan.json"))["plans"][0]
    print(f"single-target process {k} ({s['target']}, no fields or figure): wall {float(wall):.2f} s, "
          f"planning {s['wall_s']:.2f} s, {s['forward_runs']} runs")
PY
