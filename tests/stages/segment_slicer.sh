#!/bin/bash
# prostasim-segment and `prostasim init --labels` on the two 3D Slicer segmentations of
# ../shared/data/real/slicer (a thorax: data/label_tables/slicer_segmentation.csv maps its segments
# by name to stand-in organs). Checked against the independent NRRD reader
# (tests/segmentation/nrrd_peer.py) and nibabel: every mapped segment's voxels counted, organs
# present, the cleaned map inside the input's world box, the left/right sides kept, one body.
set -euo pipefail
BIN=${PROSTASIM_BIN_DIR:?}
SRC=${PROSTASIM_SOURCE_DIR:?}
REAL=${PROSTASIM_SHARED_DIR:-}/data/real/slicer
W=${PROSTASIM_WORK_DIR:?}/segment_slicer
PY=/usr/bin/python3
TABLE=$SRC/data/label_tables/slicer_segmentation.csv
export PROSTASIM_QUIET=1
fail() { echo "FAIL: $*" >&2; exit 1; }
if [ ! -f "$REAL/Segmentation.seg.nrrd" ]; then
  echo "SKIPPED: shared real data not found at $REAL (set PROSTASIM_SHARED_DIR)"
  exit 0
fi
rm -rf "$W" && mkdir -p "$W"

for name in Segmentation SegmentationOverlapping; do
  "$BIN/prostasim-segment" --labels "$REAL/$name.seg.nrrd" --label-table "$TABLE" \
    --out-dir "$W/$name" > "$W/$name.log" 2> "$W/$name.err"
  grep -q "detached from the body" "$W/$name.err" || fail "$name: the removed pieces must be named on stderr"
  "$PY" - "$SRC/tests/segmentation/nrrd_peer.py" "$REAL/$name.seg.nrrd" "$W/$name" "$TABLE" <<'PYEOF'
import csv, importlib.util, json, sys
import nibabel as nib, numpy as np
peer_path, source, out, table = sys.argv[1:5]
spec = importlib.util.spec_from_file_location("nrrd_peer", peer_path)
peer = importlib.util.module_from_spec(spec)
spec.loader.exec_module(peer)
truth = peer.describe(source)
rows = [r for r in csv.reader(l for l in open(table) if not l.startswith("#"))][1:]
organ_of = {name.strip().lower(): organ.strip() for name, organ in rows}
report = json.load(open(f"{out}/segmentation.json"))
# Every voxel the peer flattens into a mapped segment reached the mapping.
flat = truth["flattened_voxel_count"]
expected_mapped = sum(flat[str(s["index"] + 1)] for s in truth["segments"]
                      if s["name"].lower() in organ_of)
assert report["mapping"]["mapped_voxels"] == expected_mapped, (report["mapping"], expected_mapped)
assert report["mapping"]["unmapped_label_voxels"] == {}
# The report tells the segments and their overlap as the peer counts them.
source = report["source"]
assert [s["name"] for s in source["segments"]] == [s["name"] for s in truth["segments"]]
assert [s["voxel_count"] for s in source["segments"]] == [s["voxel_count"] for s in truth["segments"]]
assert source["overlap_voxel_count"] == truth["overlap_voxel_count"]
# Organs present: those of the segments in this file.
expected_organs = {organ_of[s["name"].lower()] for s in truth["segments"]}
assert set(report["organs"]) == expected_organs, (set(report["organs"]), expected_organs)
# The cleaned map's tissue lies inside the input's world box (voxel extents, to 0.5 mm).
clean = nib.load(f"{out}/labels_clean.nii.gz")
data = np.asanyarray(clean.dataobj)
corners = np.array([[i, j, k, 1.0] for i in (-0.5, truth["dims"][0] - 0.5)
                    for j in (-0.5, truth["dims"][1] - 0.5)
                    for k in (-0.5, truth["dims"][2] - 0.5)]) @ np.asarray(truth["voxel_to_world"]).T
in_lo, in_hi = corners[:, :3].min(0), corners[:, :3].max(0)
tissue = nib.affines.apply_affine(clean.affine, np.argwhere(data > 0))
out_lo, out_hi = tissue.min(0), tissue.max(0)
assert (out_lo >= in_lo - 0.5).all() and (out_hi <= in_hi + 0.5).all(), (in_lo, in_hi, out_lo, out_hi)
# Left stays left: the prostate stand-in (left lung) lies at smaller RAS x than the bladder
# stand-in (right lung), as the peer's segment centroids say, to within one voxel.
def centroid(label):
    idx = np.argwhere(data == label)
    return nib.affines.apply_affine(clean.affine, idx).mean(0)
ids = {row["organ"]: int(row["id"]) for row in csv.DictReader(open(f"{out}/organs.csv"))}
peer_centroid = {s["name"]: np.array(s["centroid_mm"]) for s in truth["segments"]}
for organ, segment in (("prostate", "left lung"), ("bladder", "right lung")):
    if truth["overlap_voxel_count"] == 0:
        distance = np.linalg.norm(centroid(ids[organ]) - peer_centroid[segment])
        assert distance < 3.1, (organ, distance)
assert centroid(ids["prostate"])[0] < centroid(ids["bladder"])[0] - 100
# One body: the labelled voxels form one face-connected piece (scipy's default structure); the
# rib pieces outside the tissue segment (adipose here) were removed and reported.
from scipy import ndimage
pieces = ndimage.label(data > 0)[1]
assert pieces == 1, pieces
detached = report["cleaning"]["detached_pieces_removed"]
assert detached["count"] > 0 and detached["organs"] == ["adipose"], detached
assert abs(detached["volume_cm3"] - detached["voxels"] * abs(np.linalg.det(clean.affine[:3, :3])) / 1000) < 1e-6
print(out, "OK: mapped voxels", expected_mapped, "organs", sorted(expected_organs))
PYEOF
done

# A plain NRRD label map: the MSD prostate mask (oblique) rewritten as LPS NRRD by the peer gives
# the same cleaned map, byte for byte, as the NIfTI original.
MSD=${PROSTASIM_SHARED_DIR:-}/data/real/msd_task05_prostate_mask_00.nii
"$PY" - "$SRC/tests/segmentation/nrrd_peer.py" "$MSD" "$W/msd_lps.nrrd" <<'PYEOF'
import gzip, importlib.util, sys
import nibabel as nib, numpy as np
spec = importlib.util.spec_from_file_location("nrrd_peer", sys.argv[1])
peer = importlib.util.module_from_spec(spec)
spec.loader.exec_module(peer)
img = nib.load(sys.argv[2])
data = np.asanyarray(img.dataobj).astype(np.uint8)
lps = np.diag([-1.0, -1.0, 1.0]) @ img.affine[:3]
fields = [("type", "uchar"), ("dimension", "3"), ("space", "left-posterior-superior"),
          ("sizes", " ".join(map(str, data.shape))),
          ("space directions", " ".join(peer.vec(lps[:, a]) for a in range(3))),
          ("kinds", "domain domain domain"), ("encoding", "gzip"), ("space origin", peer.vec(lps[:, 3]))]
peer.write(sys.argv[3], fields, gzip.compress(data.transpose(2, 1, 0).tobytes()))
PYEOF
for input in "$MSD" "$W/msd_lps.nrrd"; do
  out="$W/msd_$(basename "$input" | tr . _)"
  "$BIN/prostasim-segment" --labels "$input" --label-table "$SRC/data/label_tables/msd_task05_prostate.csv" \
    --out-dir "$out" > "$out.log"
done
cmp <(gzip -dc "$W/msd_msd_task05_prostate_mask_00_nii/labels_clean.nii.gz") \
    <(gzip -dc "$W/msd_msd_lps_nrrd/labels_clean.nii.gz") || fail "NRRD and NIfTI of one map differ"

# A table without one of the file's segments is refused, naming the segment and the setting.
grep -v '^ribs,' "$TABLE" > "$W/no_ribs.csv"
set +e
"$BIN/prostasim-segment" --labels "$REAL/Segmentation.seg.nrrd" --label-table "$W/no_ribs.csv" \
  --out-dir "$W/no_ribs" 2> "$W/no_ribs.err"
code=$?
set -e
cat "$W/no_ribs.err"
[ $code = 3 ] || fail "a segment missing from the table must exit 3, got $code"
grep -q '"ribs"' "$W/no_ribs.err" || fail "the message must name the segment"
grep -q "ignore_unmapped" "$W/no_ribs.err" || fail "the message must name the pipeline.toml key"
"$BIN/prostasim-segment" --labels "$REAL/Segmentation.seg.nrrd" --label-table "$W/no_ribs.csv" \
  --ignore-unmapped --out-dir "$W/no_ribs" > /dev/null || fail "--ignore-unmapped must accept it"

# A label,organ table cannot number a Slicer segmentation; no table and no organ names: refused.
set +e
"$BIN/prostasim-segment" --labels "$REAL/Segmentation.seg.nrrd" \
  --label-table "$SRC/data/label_tables/phantom.csv" --out-dir "$W/numeric" 2> "$W/numeric.err"
code=$?
"$BIN/prostasim-segment" --labels "$REAL/Segmentation.seg.nrrd" --out-dir "$W/no_table" 2> "$W/no_table.err"
code2=$?
set -e
cat "$W/numeric.err" "$W/no_table.err"
[ $code = 3 ] && [ $code2 = 3 ] || fail "numeric table / no table must exit 3, got $code / $code2"
grep -q "segment,organ" "$W/numeric.err" || fail "the message must say which table to write"
grep -q "left lung" "$W/no_table.err" || fail "the message must list the segment names"

# The driver takes the file as it is: init copies it with its extension, segment runs on it.
"$BIN/prostasim" init "$W/case" --labels "$REAL/SegmentationOverlapping.seg.nrrd" --label-table "$TABLE" > /dev/null
[ -f "$W/case/input/labels.seg.nrrd" ] || fail "init must keep the .seg.nrrd extension"
"$BIN/prostasim" run -C "$W/case" segment > "$W/case.log" 2>&1 || { cat "$W/case.log"; fail "driver segment"; }
cmp <(gzip -dc "$W/case/segment/labels_clean.nii.gz") <(gzip -dc "$W/SegmentationOverlapping/labels_clean.nii.gz") \
  || fail "the driver's segment output differs from the stage run by hand"
echo "segment_slicer: OK"
