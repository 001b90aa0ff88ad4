#!/bin/bash
# prostasim-mesh of two builds on the same cleaned label map, one after the other, in one run:
# wall and CPU time (CPU time is steadier on a shared machine), tetrahedra, minimum dihedral,
# the time per phase, and the load average before each run.
#   benchmarks/mesh_before_after.sh OLD_BIN_DIR NEW_BIN_DIR [labels_clean.nii.gz organs.csv]
# Without a label map the default phantom is made and cleaned with NEW_BIN_DIR's stages.
set -euo pipefail
OLD=${1:?old bin dir}; NEW=${2:?new bin dir}
W=$(mktemp -d /tmp/mesh_before_after.XXXXXX)
if [ $# -ge 4 ]; then LABELS=$3; ORGANS=$4; else
  "$NEW/prostasim-phantom" --out-dir "$W/phantom" > /dev/null
  "$NEW/prostasim-segment" --labels "$W/phantom/labels.nii.gz" \
    --label-table "$(dirname "$0")/../data/label_tables/phantom.csv" --out-dir "$W/segment" > /dev/null
  LABELS=$W/segment/labels_clean.nii.gz; ORGANS=$W/segment/organs.csv
fi
printf "%-6s %8s %8s %7s %9s %s\n" build wall_s cpu_s tets min_deg "phases (s) / load average"
for which in old new; do
  bin=$OLD; [ $which = new ] && bin=$NEW
  load=$(cut -d' ' -f1-3 /proc/loadavg)
  start=$(date +%s.%N)
  /usr/bin/time -f "%U %S" -o "$W/$which.time" "$bin/prostasim-mesh" --labels "$LABELS" \
    --organs "$ORGANS" --out-dir "$W/$which" > "$W/$which.log" 2>&1
  end=$(date +%s.%N)
  /usr/bin/python3 - "$W/$which" "$which" "$start" "$end" "$(cat "$W/$which.time")" "$load" <<'PYEOF'
import json, sys
d, which, start, end, cpu, load = sys.argv[1:]
q = json.load(open(f"{d}/mesh_quality.json"))
u, s = map(float, cpu.split())
t = q["time_s"]
print(f"{which:<6} {float(end) - float(start):8.2f} {u + s:8.2f} {q['tets']:7d} {q['dihedral_angle_deg']['min']:9.2f} "
      f"trials {t['size_trials']:.2f} refine {t['refine']:.2f} perturb {t['perturb']:.2f} exude {t['exude']:.2f} / load {load}")
PYEOF
done
echo "outputs in $W"
