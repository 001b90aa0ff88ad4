#!/bin/bash
# One real label map written by other software, end to end through the driver at the default
# settings (sourced by tests/stages/mesh_real_*.sh):
#   run_real_case NAME MAP LABEL_TABLE mesh|refused [segment parameter lines for pipeline.toml...]
# `prostasim init --labels`, then `prostasim run mesh` (segment, mesh), then markers placed in the
# mesh's prostate (six tetrahedron centroids spread over it: the map has none) and
# `prostasim init --force --markers`, then `prostasim run` (surface, materials, both simulations,
# report; segment and mesh stay up to date), `prostasim status` and `prostasim report`. Test-only
# overrides: the indentation in condensed mode without field output (its cost), nothing else.
# "mesh": 35,000 tetrahedra within 10%, no inverted element, every mapped organ meshed, the
# minimum dihedral >= 12 deg (the sliver list empty), every node inside the cleaned label map's
# world box and inside the input label map's world box, to 0.5 mm; every organ's surface written
# and inside the input's box; the guide's pose printed in the simulation log and
# in summary.json (from the anatomy; for a map without a rectal lumen the named fallback), guide
# force > 0 with contacts, the markers move, the needle advances; status has no failed stage.
# "refused": the mesh stage refuses the default count (exit 3) naming the thinnest organ, the
# voxel size and the settings to change, writes nothing, and status records mesh as failed (a
# known limit, docs/meshing.md); nothing after the mesh is run. REFUSED_NAMES (optional) lists
# further words the refusal must hold (the organ, the voxel size).
# Boxes of NIfTI files from nibabel, of .seg.nrrd files from the independent NRRD reader
# tests/segmentation/nrrd_peer.py.
set -euo pipefail
BIN=${PROSTASIM_BIN_DIR:?}
SRC=${PROSTASIM_SOURCE_DIR:?}
REAL=${PROSTASIM_SHARED_DIR:-}/data/real
PY=/usr/bin/python3
export PROSTASIM_QUIET=1
fail() { echo "FAIL: $*" >&2; exit 1; }
TABLES=$SRC/data/label_tables

run_real_case() {  # name, label map, table, mesh|refused, extra pipeline.toml segment parameter lines...
  local name=$1 map=$2 table=$3 expect=$4; shift 4
  if [ ! -f "$map" ]; then
    echo "SKIPPED: shared real data not found: $map (set PROSTASIM_SHARED_DIR)"
    exit 0
  fi
  local W=${PROSTASIM_WORK_DIR:?}/mesh_real_$name
  rm -rf "$W" && mkdir -p "$W"
  local C=$W/case
  local segment_lines=("$@")
  init_case() {  # extra init options
    "$BIN/prostasim" init "$C" --labels "$map" --label-table "$table" "$@" >> "$W/init.log" 2>&1 \
      || { cat "$W/init.log"; fail "$name: init"; }
    {
      echo
      if [ ${#segment_lines[@]} -gt 0 ]; then echo "[stages.segment.parameters]"; printf '%s\n' "${segment_lines[@]}"; fi
      printf '[stages.simulate_indentation.parameters]\nmode = "condensed"\nvtu_every = 0\n\n'
      printf '[stages.simulate_insertion.parameters]\nvtu_every = 0\n'
    } >> "$C/pipeline.toml"
  }
  init_case
  set +e
  "$BIN/prostasim" run -C "$C" mesh > "$W/run_mesh.log" 2>&1
  local code=$?
  set -e
  local mesh_log
  mesh_log=$(ls "$C"/logs/mesh-*.log 2>/dev/null | tail -1)
  if [ "$expect" = refused ]; then
    [ $code != 0 ] || fail "$name: the mesh was made, expected the documented refusal"
    [ -f "$mesh_log" ] || { cat "$W/run_mesh.log"; fail "$name: no mesh log"; }
    for word in "thinnest organ" "voxels" "target_tets" "facet_size_mm" "facet_distance_mm" ${REFUSED_NAMES[@]+"${REFUSED_NAMES[@]}"}; do
      grep -qF -- "$word" "$mesh_log" || { cat "$mesh_log"; fail "$name: the refusal does not name '$word'"; }
    done
    [ ! -e "$C/mesh" ] || [ -z "$(ls -A "$C/mesh")" ] || fail "$name: a refused mesh left files"
    grep "bad input" "$mesh_log"
    "$BIN/prostasim" status -C "$C" > "$W/status.log" 2>&1 || true
    grep -E "^mesh +stale: last run failed: exit code 3" "$W/status.log" \
      || { cat "$W/status.log"; fail "$name: status does not show mesh as failed (exit 3)"; }
    echo "NOTE: $name: nothing after the mesh run (known limit, docs/meshing.md)"
    echo "mesh_real_$name: OK (refused as documented)"
    return 0
  fi
  [ $code = 0 ] || { cat "$W/run_mesh.log"; [ -f "$mesh_log" ] && tail -30 "$mesh_log"; fail "$name: mesh"; }
  grep -E "refined|warning|meshing|final pass" "$mesh_log" || true
  # Markers inside the mesh's prostate (this map has none): six tetrahedron centroids, the one
  # nearest the organ's centroid and those nearest +-30% of its extent along x, y and z.
  "$PY" - "$C" <<'PYEOF' || fail "$name: placing markers"
import sys
import meshio, meshio.vtu._vtu, numpy as np
meshio.vtu._vtu.vtu_to_numpy_type.setdefault("String", np.uint8)
case = sys.argv[1]
ids = {l.split(",")[1]: int(l.split(",")[0]) for l in open(f"{case}/segment/organs.csv").read().split()[1:]}
m = meshio.read(f"{case}/mesh/mesh.vtu")
tets = m.cells_dict["tetra"][m.cell_data_dict["organ"]["tetra"] == ids["prostate"]]
centroids = m.points[tets].mean(axis=1)
c, extent = centroids.mean(0), centroids.max(0) - centroids.min(0)
aims = [c] + [c + s * 0.3 * extent[a] * np.eye(3)[a] for a in range(3) for s in (-1, 1)][:5]
with open(f"{case}/../markers.csv", "w") as f:
    f.write("marker,x_mm,y_mm,z_mm\n")
    for i, aim in enumerate(aims):
        p = centroids[np.argmin(np.linalg.norm(centroids - aim, axis=1))]
        f.write(f"{i + 1},{p[0]:.4f},{p[1]:.4f},{p[2]:.4f}\n")
PYEOF
  init_case --force --markers "$W/markers.csv"
  # The stages that make sense without measurements (the markers enable twin, compare and
  # diagnose too; those are the phantom case's and cost minutes).
  local stages=(segment mesh surface materials simulate_indentation simulate_insertion)
  "$BIN/prostasim" run -C "$C" "${stages[@]}" > "$W/run.log" 2>&1 || { tail -40 "$W/run.log"; fail "$name: run"; }
  grep -E "ran|up to date" "$W/run.log" | tail -3
  grep -hE "try |written|FAILED" "$C"/logs/surface-*.log || true
  grep -h "guide pose" "$C"/logs/simulate_indentation-*.log "$C"/logs/simulate_insertion-*.log \
    || fail "$name: the guide pose was not printed"
  "$BIN/prostasim" status -C "$C" > "$W/status.log" 2>&1 || true
  local stage
  for stage in "${stages[@]}"; do
    grep -qE "^$stage +up to date" "$W/status.log" || { cat "$W/status.log"; fail "$name: status: $stage is not up to date"; }
  done
  "$BIN/prostasim" report -C "$C" > "$W/report.log" 2>&1 || { cat "$W/report.log"; fail "$name: report"; }
  [ -s "$C/report.html" ] || fail "$name: no report.html"
  "$PY" - "$C" "$map" "$SRC/tests/segmentation/nrrd_peer.py" "$SRC/tests/stages/support" <<'PYEOF' || fail "$name: checks"
import csv, json, sys
sys.path.insert(0, sys.argv[4])
import meshio, numpy as np
from real_case_checks import MeshChecks
case, source, peer_path = sys.argv[1], sys.argv[2], sys.argv[3]
checks = MeshChecks(case, source, peer_path)
problems, organs, ids, inside = checks.problems, checks.organs, checks.ids, checks.inside
input_box, clean_box = checks.input_box, checks.clean_box
q = checks.mesh()
slivers, minimum = q["slivers_below_min_dihedral"], q["dihedral_angle_deg"]["min"]
if minimum < 12.0 or slivers:
    problems.append(f"min dihedral {minimum:.2f} deg < 12, {len(slivers)} listed: " + "; ".join(
        f"{s['organ']} at {[round(x, 1) for x in s['centroid_mm']]} mm {s['min_dihedral_deg']:.2f} deg"
        for s in slivers[:3]))
s = json.load(open(f"{case}/surfaces/surfaces.json"))
unwritten = [o["organ"] for o in s["organs"] if not o["written"]]
if unwritten or {o["organ"] for o in s["organs"]} != set(organs):
    problems.append(f"surfaces not written: {unwritten}")
for o in s["organs"]:
    if o["written"]:
        p = meshio.read(f"{case}/surfaces/{o['organ']}.ply").points
        inside(o["organ"] + " surface", p, input_box)
edges = {o["organ"]: round(o["edge_length_mm"]["mean"], 2) for o in s["organs"]}
print(f"{case}: {q['tets']} tets, min dihedral {minimum:.2f} deg ({len(slivers)} below 12), organs {organs}, "
      f"surface mean edges {edges} mm")
# Both simulations: the guide's pose from the anatomy (or the named fallback), in summary.json.
for sim in ("indentation", "insertion"):
    summary = json.load(open(f"{case}/results/{sim}/summary.json"))
    pose = summary["guide"]["pose"]
    print(f"{sim}: guide pose {pose['source']}, axis point {np.round(pose['axis_point_mm'], 1)} mm, axis "
          f"{np.round(pose['axis_direction'], 2)}, travel {np.round(pose['travel_direction'], 2)}"
          + (f", fallback: {pose['fallback']} ({pose.get('reason')})" if "fallback" in pose
             else f", from {pose.get('lumen_nodes')} rectal lumen nodes"))
    if pose["source"] != "anatomy": problems.append(f"{sim}: guide pose from {pose['source']}, not the anatomy")
    if "lumen_nodes" not in pose and not ("fallback" in pose and pose.get("reason")):
        problems.append(f"{sim}: a pose neither from the rectal lumen nor a named fallback: {pose}")
g = json.load(open(f"{case}/results/indentation/summary.json"))
guide = g["guide"]
print("indentation: final guide force", round(guide["final_contact_force_mN"], 1), "mN,",
      guide["final_active_contacts"], "contacts; warnings", g["warnings"])
if not (guide["final_contact_force_mN"] > 0 and guide["final_active_contacts"] > 0):
    problems.append(f"the guide pressed nothing: {guide}")
rows = list(csv.DictReader(open(f"{case}/results/indentation/markers.csv")))
end = max(float(r["time_s"]) for r in rows)
moved = {r["marker"]: float(np.linalg.norm([float(r[k]) for k in ("dx_mm", "dy_mm", "dz_mm")]))
         for r in rows if float(r["time_s"]) == end}
print("marker displacement (mm):", {k: round(v, 3) for k, v in moved.items()})
if len(moved) < 6 or sum(v > 0.01 for v in moved.values()) < 3:
    problems.append(f"markers do not move: {moved}")
tips = list(csv.DictReader(open(f"{case}/results/insertion/tip.csv")))
first, last = (np.array([float(t[k]) for k in ("x_mm", "y_mm", "z_mm")]) for t in (tips[0], tips[-1]))
print("insertion: tip", np.round(first, 1), "->", np.round(last, 1), "mm")
if np.linalg.norm(last - first) < 10: problems.append("the needle did not advance")
if problems:
    print("FAIL:\n  " + "\n  ".join(problems)); sys.exit(1)
PYEOF
  echo "mesh_real_$name: OK"
}
