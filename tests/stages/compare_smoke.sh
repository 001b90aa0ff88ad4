#!/usr/bin/env bash
# prostasim-compare on small hand-made files: outputs, figures, exit codes, nothing left on failure.
set -euo pipefail
BIN=${PROSTASIM_BIN_DIR:?}
WORK=${PROSTASIM_WORK_DIR:?}/compare_smoke
rm -rf "$WORK"; mkdir -p "$WORK"; cd "$WORK"
printf 'time_s,marker,x_mm,y_mm,z_mm,dx_mm,dy_mm,dz_mm\n0,1,0,0,0,0,0,0\n10,1,0.5,1,0,0.5,1,0\n0,2,20,0,0,0,0,0\n10,2,21,2,0,1,2,0\n' > sim.csv
printf 'marker,dx_mm,dy_mm,dz_mm\n1,0.5,1,0.3\n2,1,2,0.4\n' > meas.csv
"$BIN/prostasim-compare" --simulated sim.csv --measured meas.csv --out-dir out > log.txt
for f in comparison.json comparison.txt marker_arrows.png marker_errors.png; do
  test -s "out/$f" || { echo "missing out/$f"; exit 1; }
done
# RMSE of errors 0.3 and 0.4 is sqrt(0.125) = 0.35355...
/usr/bin/python3 -c "import json,math; r=json.load(open('out/comparison.json')); assert abs(r['rmse_mm']-math.sqrt(0.125))<1e-12, r['rmse_mm']; assert r['max_error_marker']==2"
printf 'marker,dx_mm,dy_mm,dz_mm\n1,0,0,0\n3,0,0,0\n' > wrong_ids.csv
set +e
"$BIN/prostasim-compare" --simulated sim.csv --measured wrong_ids.csv --out-dir bad 2> err.txt; rc=$?
set -e
[ "$rc" -eq 3 ] || { echo "mismatched ids: exit $rc, expected 3"; exit 1; }
grep -q "marker ids differ" err.txt
[ ! -e bad/comparison.json ] || { echo "failed run left bad/comparison.json"; exit 1; }
set +e
"$BIN/prostasim-compare" --simulated sim.csv --out-dir bad 2> /dev/null; rc=$?
set -e
[ "$rc" -eq 2 ] || { echo "missing --measured: exit $rc, expected 2"; exit 1; }
echo "compare smoke: ok"
