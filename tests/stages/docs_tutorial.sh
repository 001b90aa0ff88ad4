#!/bin/bash
# ctest-cost: 70
# Runs every ```bash block of docs/tutorial.md, in order, as a user would from the project root
# (here: a scratch folder whose data/ is the project's), so the tutorial cannot rot. Then checks
# what the tutorial promises: the diagnosis names the hidden boundary penalty and the corrected
# model's marker RMSE falls to within 1.2 times the camera noise.
set -euo pipefail
BIN="$PROSTASIM_BIN_DIR"
SRC="$PROSTASIM_SOURCE_DIR"
W="$PROSTASIM_WORK_DIR/docs_tutorial"
rm -rf "$W" && mkdir -p "$W" && cd "$W"
ln -s "$SRC/data" data
PY=/usr/bin/python3
fail() { echo "FAIL: $*"; exit 1; }
export PROSTASIM_QUIET=1
export PATH="$BIN:$PATH"

awk '/^```bash$/ {on = 1; next} /^```$/ {on = 0} on' "$SRC/docs/tutorial.md" > tutorial_commands.sh
blocks=$(grep -c '^```bash$' "$SRC/docs/tutorial.md")
[ "$blocks" -ge 8 ] || fail "docs/tutorial.md has $blocks bash blocks, expected the 8+ steps"
echo "running $blocks blocks ($(grep -c '^prostasim-' tutorial_commands.sh) commands) of docs/tutorial.md"
bash -euo pipefail -x tutorial_commands.sh > tutorial.log 2>&1 || { tail -n 40 tutorial.log; fail "a tutorial command failed"; }

$PY - <<'PY' || fail "the tutorial's promises"
import json
noise = json.load(open("data/instruments.json"))["camera_marker_tracking"]["sigma_mm_per_axis"] * 3 ** 0.5
before = json.load(open("tutorial/comparison/comparison.json"))["rmse_mm"]
after = json.load(open("tutorial/comparison_corrected/comparison.json"))["rmse_mm"]
d = json.load(open("tutorial/diagnosis/diagnosis.json"))
added = list(d["added_effects"])  # name -> fitted parameters, in the order added
assert added[:1] == ["boundary_penalty"], added
assert after < before, (before, after)
assert after <= 1.2 * noise, (after, noise)
print(f"tutorial: {added} named; marker RMSE {before:.3f} -> {after:.3f} mm (noise {noise:.3f} mm)")
PY
echo "docs_tutorial: OK"
