#!/bin/bash
# Smoke test: prostasim-phantom, then prostasim-segment on its labels and on its MR image
# (Dice against the phantom's truth), plus exit codes and no outputs on failure.
set -euo pipefail
BIN=${PROSTASIM_BIN_DIR:?}
W=${PROSTASIM_WORK_DIR:?}/phantom_segment
PY=/usr/bin/python3
rm -rf "$W" && mkdir -p "$W"
export PROSTASIM_QUIET=1
fail() { echo "FAIL: $*" >&2; exit 1; }

# 1. Phantom.
"$BIN/prostasim-phantom" --out-dir "$W/phantom" > "$W/phantom.log"
for f in labels.nii.gz mr.nii.gz organs.csv markers.csv phantom.json; do
  [ -s "$W/phantom/$f" ] || fail "phantom did not write $f"
done
[ "$(head -1 "$W/phantom/markers.csv")" = "marker,x_mm,y_mm,z_mm" ] || fail "markers.csv header"
[ "$(tail -n +2 "$W/phantom/markers.csv" | wc -l)" = 8 ] || fail "markers.csv must hold 8 markers"

# 2. Segment the label map (phantom label table): a clean map must come back unchanged.
"$BIN/prostasim-segment" --labels "$W/phantom/labels.nii.gz" \
  --label-table "$PROSTASIM_SOURCE_DIR/data/label_tables/phantom.csv" \
  --truth "$W/phantom/labels.nii.gz" --out-dir "$W/from_labels" > "$W/from_labels.log"
# 3. Segment the MR image automatically, Dice against the truth.
"$BIN/prostasim-segment" --mr "$W/phantom/mr.nii.gz" --phantom-json "$W/phantom/phantom.json" \
  --truth "$W/phantom/labels.nii.gz" --out-dir "$W/from_mr" > "$W/from_mr.log"
for d in from_labels from_mr; do
  for f in labels_clean.nii.gz organs.csv segmentation.json; do
    [ -s "$W/$d/$f" ] || fail "segment ($d) did not write $f"
  done
done
"$PY" - "$W" <<'PYEOF'
import json, sys
import nibabel as nib, numpy as np
w = sys.argv[1]
truth = nib.load(f"{w}/phantom/labels.nii.gz")
for case, floor in (("from_labels", 0.9999), ("from_mr", 0.90)):
    report = json.load(open(f"{w}/{case}/segmentation.json"))
    clean = nib.load(f"{w}/{case}/labels_clean.nii.gz")
    assert np.allclose(clean.affine, truth.affine, atol=1e-4), (case, clean.affine)
    assert clean.shape == truth.shape, case
    for organ in ("adipose", "prostate", "bladder", "rectal_wall"):
        dice = report["organs"][organ]["dice"]
        assert dice >= floor, f"{case}: {organ} Dice {dice} < {floor}"
    for organ, entry in report["organs"].items():
        for key in ("voxel_count", "volume_mm3", "components_found", "components_dropped",
                    "dropped_voxels", "bounding_box_world_mm"):
            assert key in entry, (case, organ, key)
    assert report["absent_organs"] == [], report["absent_organs"]
    print(case, {o: round(e["dice"], 4) for o, e in report["organs"].items()})
# The labels path must reproduce the phantom exactly.
a = np.asanyarray(truth.dataobj)
b = np.asanyarray(nib.load(f"{w}/from_labels/labels_clean.nii.gz").dataobj)
assert (a == b).all(), "a clean phantom changed under clean-up"
PYEOF

# 4. Bad input and bad usage: distinct exit codes, no outputs left behind.
set +e
"$BIN/prostasim-segment" --labels "$W/missing.nii.gz" --out-dir "$W/missing" 2> "$W/missing.err"
code=$?
set -e
[ $code = 3 ] || fail "missing input must exit 3, got $code"
grep -q "missing.nii.gz" "$W/missing.err" || fail "the message must name the missing file"
[ ! -e "$W/missing" ] || [ -z "$(ls -A "$W/missing")" ] || fail "a failed run left outputs"
set +e
"$BIN/prostasim-segment" --labels "$W/phantom/labels.nii.gz" --out-dir "$W/bad" --no-such-option 2> /dev/null
code=$?
"$BIN/prostasim-phantom" --out-dir "$W/bad_phantom" --spacing 99 2> /dev/null
code2=$?
printf 'not a nifti file at all\n%.0s' {1..40} > "$W/garbage.nii"
"$BIN/prostasim-segment" --labels "$W/garbage.nii" --out-dir "$W/garbage" 2> "$W/garbage.err"
code3=$?
set -e
[ $code = 2 ] || fail "bad option must exit 2, got $code"
[ $code2 = 2 ] || fail "phantom out-of-range option must exit 2, got $code2"
[ $code3 = 3 ] || fail "a non-NIfTI input must exit 3, got $code3"
for d in bad bad_phantom garbage; do
  [ ! -e "$W/$d" ] || [ -z "$(ls -A "$W/$d")" ] || fail "a failed run left outputs in $d"
done
echo "phantom_segment: OK"
