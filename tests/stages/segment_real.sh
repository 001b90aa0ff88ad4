#!/bin/bash
# prostasim-segment on real label maps written by other software (../shared/data/real):
# the prostate-only MSD mask (oblique, 0.6 x 0.6 x 4 mm) gives a usable model; the TotalSegmentator
# map (upper-abdomen organs) is refused with the phantom label table.
set -euo pipefail
BIN=${PROSTASIM_BIN_DIR:?}
REAL=${PROSTASIM_SHARED_DIR:-}/data/real
W=${PROSTASIM_WORK_DIR:?}/segment_real
PY=/usr/bin/python3
export PROSTASIM_QUIET=1
fail() { echo "FAIL: $*" >&2; exit 1; }
if [ ! -f "$REAL/msd_task05_prostate_mask_00.nii" ]; then
  echo "SKIPPED: shared real data not found at $REAL (set PROSTASIM_SHARED_DIR)"
  exit 0
fi
rm -rf "$W" && mkdir -p "$W"

# 1. The MSD prostate mask: resampled to 1 mm, completed with a 15 mm box of surrounding tissue.
"$BIN/prostasim-segment" --labels "$REAL/msd_task05_prostate_mask_00.nii" \
  --label-table "$PROSTASIM_SOURCE_DIR/data/label_tables/msd_task05_prostate.csv" \
  --out-dir "$W/msd" > "$W/msd.log"
"$PY" - "$REAL/msd_task05_prostate_mask_00.nii" "$W/msd" <<'PYEOF'
import json, sys
import nibabel as nib, numpy as np
source, out = sys.argv[1], sys.argv[2]
raw = nib.load(source)
clean = nib.load(f"{out}/labels_clean.nii.gz")
report = json.load(open(f"{out}/segmentation.json"))
def centroid_and_volume(img, labels):
    data = np.asanyarray(img.dataobj)
    idx = np.argwhere(np.isin(data, labels))
    world = nib.affines.apply_affine(img.affine, idx)
    return world.mean(0), len(idx) * abs(np.linalg.det(img.affine[:3, :3]))
c0, v0 = centroid_and_volume(raw, [1, 2])
c1, v1 = centroid_and_volume(clean, [2])
print("prostate centroid input", c0.round(2), "output", c1.round(2), "volume", round(v0), round(v1))
assert np.linalg.norm(c0 - c1) < 1.0, "the world frame moved"
assert abs(v1 / v0 - 1) < 0.05, "the prostate volume changed"
# Axes parallel to the input's (oblique kept), 1 mm isotropic.
for a in range(3):
    axis_in = raw.affine[:3, a] / np.linalg.norm(raw.affine[:3, a])
    axis_out = clean.affine[:3, a]
    assert abs(np.linalg.norm(axis_out) - 1.0) < 1e-4
    assert abs(axis_in @ axis_out - 1.0) < 1e-4
assert report["resampling"]["resampled"] is True
assert set(report["absent_organs"]) == {"bladder", "rectal_wall", "pubic_bone", "spine"}
assert report["cleaning"]["completed_partial_segmentation"] is True
data = np.asanyarray(clean.dataobj)
assert set(np.unique(data)) == {1, 2}, np.unique(data)
# 15 mm of surrounding tissue on every side of the prostate's bounding box, except where the
# input ends sooner (the mask's prostate reaches its last slices): there the map ends with the
# input's box (the segment stage adds no tissue beyond the image), to half an input voxel. The
# resampled grid keeps the input's axes, so axis a of one is axis a of the other.
idx = np.argwhere(data == 2)
below, above = idx.min(0), np.array(data.shape) - 1 - idx.max(0)
to_input = np.linalg.inv(raw.affine) @ clean.affine
faces = [nib.affines.apply_affine(to_input, np.array([[-0.5, -0.5, -0.5]])),
         nib.affines.apply_affine(to_input, np.array(data.shape)[None, :] - 0.5)]
lo_in, hi_in = np.minimum(*faces)[0], np.maximum(*faces)[0]
assert np.allclose(to_input[:3, :3], np.diag(np.diag(to_input[:3, :3])), atol=1e-6), to_input
assert (lo_in >= -0.5 - 1e-6).all() and (hi_in <= np.array(raw.shape[:3]) - 0.5 + 1e-6).all(), (lo_in, hi_in)
for a in range(3):
    for tissue, face, edge in ((below[a], lo_in, -0.5), (above[a], hi_in, raw.shape[a] - 0.5)):
        ends_with_input = abs(face[a] - edge) < 0.5 + 1e-6
        assert tissue >= 15 or ends_with_input, (a, tissue, face, edge)
print("tissue voxels beyond the prostate (below, above):", below, above, "map in input voxels:", lo_in.round(2), hi_in.round(2))
print("msd: OK", report["organs"]["prostate"]["volume_mm3"], "mm3")
PYEOF

# 2. TotalSegmentator's abdominal labels do not match the phantom's table: bad input, exit 3.
set +e
"$BIN/prostasim-segment" --labels "$REAL/totalseg_example_seg_mr.nii.gz" \
  --label-table "$PROSTASIM_SOURCE_DIR/data/label_tables/phantom.csv" \
  --out-dir "$W/totalseg" 2> "$W/totalseg.err"
code=$?
set -e
cat "$W/totalseg.err"
[ $code = 3 ] || fail "TotalSegmentator with the phantom table must exit 3, got $code"
grep -q "not in the label table" "$W/totalseg.err" || fail "unclear message"
grep -q "totalseg_example_seg_mr.nii.gz" "$W/totalseg.err" || fail "the message must name the file"
[ ! -e "$W/totalseg" ] || [ -z "$(ls -A "$W/totalseg")" ] || fail "a failed run left outputs"
echo "segment_real: OK"
