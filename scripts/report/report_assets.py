#!/usr/bin/python3
"""The data-heavy parts of a case's report, written into the report's asset folder:

  scene.js          the 3D view's data (window.PROSTASIM_SCENE): organ surfaces, the mesh's organ
                    boundaries with their displacement at a few times per experiment, markers
                    (simulated and measured), needle shapes and tip tracks. A script, not JSON,
                    because browsers refuse fetch() from file:// pages.
  over_time_*.png   marker, force and tip curves over time (simulated, measured, corrected).
  assets.json       what was written, with captions, for the page to link.

  report_assets.py PLAN.json OUT_DIR

PLAN.json (written by `prostasim report` from the pipeline's stage graph) names the case folder,
the mesh, the surfaces, the organ table and, per experiment, its results folder, measured files,
comparison and diagnosis folders. Missing pieces are skipped and said so in assets.json.
Meshes are read with meshio; figures drawn with matplotlib (Agg).
"""
import base64
import csv
import json
import math
import os
import sys
import xml.etree.ElementTree as ElementTree

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import meshio  # noqa: E402
import numpy  # noqa: E402

MAX_FRAMES = 12  # displacement snapshots kept per experiment (the slider's stops)
ORGAN_COLOURS = {
    "prostate": "#d95f5f", "bladder": "#e8c547", "rectal_wall": "#b07aa1", "rectum": "#b07aa1",
    "pubic_bone": "#e6e1d3", "spine": "#d8d2c0", "bone": "#e6e1d3", "adipose": "#f3c9a5",
    "urethra": "#4e9fd1", "seminal_vesicles": "#7fbf7b",
}
FALLBACK_COLOURS = ["#8dd3c7", "#bebada", "#fb8072", "#80b1d3", "#fdb462", "#b3de69"]
HIDDEN_BY_DEFAULT = {"adipose"}  # the body outline would hide every organ inside it


def f32(array):
    return base64.b64encode(numpy.ascontiguousarray(array, dtype="<f4").tobytes()).decode()


def u32(array):
    return base64.b64encode(numpy.ascontiguousarray(array, dtype="<u4").tobytes()).decode()


def read_csv(path):
    """Rows of a numeric CSV as a dict of columns (floats); None when absent or empty."""
    if not path or not os.path.isfile(path):
        return None
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return None
    columns = {}
    for key in rows[0]:
        try:
            columns[key] = numpy.array([float(r[key]) for r in rows])
        except (TypeError, ValueError):
            columns[key] = [r[key] for r in rows]
    return columns


def read_mesh(path):
    """meshio.read, except that meshio 5 ends the process (sys.exit) on a file it cannot read."""
    # Our VTUs carry field data SPACE = "RAS" as a VTK string array (3D Slicer reads it); meshio 5
    # refuses that type, so it reads string arrays as their bytes.
    import meshio.vtu._vtu
    meshio.vtu._vtu.vtu_to_numpy_type.setdefault("String", numpy.uint8)
    try:
        return meshio.read(path)
    except SystemExit:
        raise RuntimeError(f"meshio cannot read {path}") from None


def read_json(path):
    if not path or not os.path.isfile(path):
        return None
    with open(path) as f:
        return json.load(f)


def organ_table(path):
    names = {}
    if path and os.path.isfile(path):
        with open(path, newline="") as f:
            for row in csv.DictReader(f):
                try:
                    names[int(row["id"])] = row["organ"]
                except (KeyError, ValueError):
                    pass
    return names


def colour_of(name, index):
    return ORGAN_COLOURS.get(name, FALLBACK_COLOURS[index % len(FALLBACK_COLOURS)])


def organ_surfaces(surfaces_dir, notes):
    """The surface stage's per-organ PLY (or STL) files, as drawn in the view."""
    out = []
    if not surfaces_dir or not os.path.isdir(surfaces_dir):
        notes.append("no surfaces folder: the 3D view shows the mesh only")
        return out
    names = sorted({os.path.splitext(n)[0] for n in os.listdir(surfaces_dir)
                    if n.endswith((".ply", ".stl")) and not n.startswith(".")})
    for i, name in enumerate(names):
        path = os.path.join(surfaces_dir, name + (".ply" if os.path.exists(
            os.path.join(surfaces_dir, name + ".ply")) else ".stl"))
        try:
            mesh = read_mesh(path)
        except Exception as e:  # an unreadable surface must not stop the report
            notes.append(f"{os.path.relpath(path)}: unreadable ({e})")
            continue
        triangles = [c.data for c in mesh.cells if c.type == "triangle"]
        if not triangles:
            continue
        out.append({"name": name, "colour": colour_of(name, i), "visible": name not in HIDDEN_BY_DEFAULT,
                    "positions": f32(mesh.points), "indices": u32(numpy.vstack(triangles)),
                    "triangles": int(sum(len(t) for t in triangles))})
    return out


def organ_boundaries(tets, organ_ids):
    """Per organ, the tetrahedron faces on its boundary (to another organ or outside), oriented
    outward from that organ's side."""
    faces = numpy.concatenate([tets[:, [1, 2, 3]], tets[:, [0, 3, 2]], tets[:, [0, 1, 3]],
                               tets[:, [0, 2, 1]]])
    owner = numpy.tile(numpy.arange(len(tets)), 4)
    keys = numpy.sort(faces, axis=1)
    order = numpy.lexsort(keys.T[::-1])
    keys, faces, owner = keys[order], faces[order], owner[order]
    same_as_next = numpy.all(keys[1:] == keys[:-1], axis=1)
    paired = numpy.zeros(len(keys), dtype=bool)
    paired[:-1] |= same_as_next
    paired[1:] |= same_as_next
    neighbour_organ = numpy.full(len(keys), -1)
    nxt = numpy.where(same_as_next)[0]
    neighbour_organ[nxt] = organ_ids[owner[nxt + 1]]
    neighbour_organ[nxt + 1] = organ_ids[owner[nxt]]
    own_organ = organ_ids[owner]
    boundary = own_organ != neighbour_organ
    result = {}
    for organ in numpy.unique(own_organ):
        result[int(organ)] = faces[boundary & (own_organ == organ)]
    return result


def pvd_frames(results_dir):
    """(time_s, vtu path) of a results folder's fields.pvd, in time order."""
    pvd = os.path.join(results_dir, "fields.pvd")
    if not os.path.isfile(pvd):
        return []
    frames = []
    for item in ElementTree.parse(pvd).getroot().iter("DataSet"):
        frames.append((float(item.get("timestep")), os.path.join(results_dir, item.get("file"))))
    return sorted(frames)


def pick(frames, count):
    if len(frames) <= count:
        return frames
    idx = sorted({round(i * (len(frames) - 1) / (count - 1)) for i in range(count)})
    return [frames[i] for i in idx]


def nearest_rows(table, time_s, tolerance_s):
    """Indices of the rows at the sample time nearest time_s (None beyond tolerance)."""
    times = table["time_s"]
    unique = numpy.unique(times)
    t = unique[numpy.argmin(numpy.abs(unique - time_s))]
    if abs(t - time_s) > tolerance_s:
        return None
    return numpy.where(times == t)[0]


def marker_positions(table, time_s, tolerance_s):
    if table is None or "marker" not in table:
        return None
    rows = nearest_rows(table, time_s, tolerance_s)
    if rows is None:
        return None
    return {str(int(table["marker"][i])): [float(table[c][i]) for c in ("x_mm", "y_mm", "z_mm")]
            for i in rows}


def sampling_interval(table):
    unique = numpy.unique(table["time_s"])
    return float(numpy.median(numpy.diff(unique))) if len(unique) > 1 else math.inf


def classify_measured(paths):
    """Measured files by what their columns say they hold."""
    kinds = {}
    for path in paths:
        table = read_csv(path)
        if table is None:
            continue
        if "marker" in table:
            kinds.setdefault("markers", (path, table))
        elif "depth_mm" in table and "x_mm" in table:
            kinds.setdefault("tip", (path, table))
        elif any(k.endswith("force_mN") for k in table):
            kinds.setdefault("force", (path, table))
    return kinds


def force_column(table):
    for key in ("contact_force_along_travel_mN", "contact_force_mN", "axial_force_mN", "shaft_friction_mN"):
        if key in table:
            return key
    return next((k for k in table if k.endswith("_mN")), None)


def experiment_scene(experiment, organs, notes):
    name = experiment["name"]
    results = experiment.get("results_dir", "")
    frames = pick(pvd_frames(results), MAX_FRAMES) if results else []
    scene = {"name": name, "times_s": [], "surfaces": [], "displacements": [], "markers": [],
             "needle": [], "tip_simulated": None, "tip_measured": None, "max_displacement_mm": 0.0}
    measured = classify_measured(experiment.get("measured", []))
    sim_markers = read_csv(os.path.join(results, "markers.csv")) if results else None
    if sim_markers is not None and "marker" not in sim_markers:
        sim_markers = None
    meas_markers = measured.get("markers", (None, None))[1]
    needle = read_csv(os.path.join(results, "needle.csv")) if results else None
    tip = read_csv(os.path.join(results, "tip.csv")) if results else None
    if tip is not None:
        scene["tip_simulated"] = f32(numpy.column_stack([tip["x_mm"], tip["y_mm"], tip["z_mm"]]))
    if "tip" in measured:
        t = measured["tip"][1]
        scene["tip_measured"] = f32(numpy.column_stack([t["x_mm"], t["y_mm"], t["z_mm"]]))

    if not frames:
        notes.append(f"{name}: no displacement fields (fields.pvd) in {results or 'the case'}")
        # Still a time axis for markers and needle: the simulated tracks' own times.
        times = numpy.unique(sim_markers["time_s"]) if sim_markers is not None else (
            numpy.unique(needle["time_s"]) if needle is not None else [])
        frames = [(float(t), None) for t in pick(list(times), MAX_FRAMES)]
    reference = None
    for time_s, path in frames:
        if path is not None:
            try:
                mesh = read_mesh(path)
            except Exception as e:
                notes.append(f"{os.path.relpath(path)}: unreadable ({e})")
                continue
            if reference is None:
                tets = numpy.vstack([c.data for c in mesh.cells if c.type == "tetra"])
                organ_ids = numpy.concatenate(
                    [numpy.asarray(a) for a in mesh.cell_data.get("organ", [numpy.zeros(len(tets))])]).astype(int)
                reference = mesh.points
                used = []
                for i, (organ, faces) in enumerate(sorted(organ_boundaries(tets, organ_ids).items())):
                    organ_name = organs.get(organ, f"organ {organ}")
                    if organ_name in HIDDEN_BY_DEFAULT or len(faces) == 0:
                        continue
                    vertices, local = numpy.unique(faces, return_inverse=True)
                    used.append(vertices)
                    scene["surfaces"].append({"name": organ_name, "colour": colour_of(organ_name, i),
                                              "positions": f32(reference[vertices]),
                                              "indices": u32(local.reshape(-1, 3)),
                                              "triangles": int(len(faces))})
            displacement = numpy.asarray(mesh.point_data.get("displacement_mm", numpy.zeros_like(reference)))
            scene["displacements"].append([f32(displacement[v]) for v in used])
            magnitude = numpy.linalg.norm(displacement[numpy.concatenate(used)], axis=1) if used else [0.0]
            scene["max_displacement_mm"] = max(scene["max_displacement_mm"], float(numpy.max(magnitude)))
        scene["times_s"].append(time_s)
        simulated = marker_positions(sim_markers, time_s, 1e-6 + 0.5 * sampling_interval(sim_markers)) \
            if sim_markers is not None else None
        observed = marker_positions(meas_markers, time_s, 0.5 * sampling_interval(meas_markers)) \
            if meas_markers is not None else None
        scene["markers"].append({"simulated": simulated, "measured": observed})
        if needle is not None:
            rows = nearest_rows(needle, time_s, 1e-6 + 0.5 * sampling_interval(needle))
            scene["needle"].append(f32(numpy.column_stack(
                [needle["x_mm"][rows], needle["y_mm"][rows], needle["z_mm"][rows]])) if rows is not None else None)
    return scene


def figure(path, caption, figures):
    plt.tight_layout()
    plt.savefig(path, dpi=90, metadata={"Software": None})
    plt.close()
    figures.append({"file": os.path.basename(path), "caption": caption})


def marker_curves(experiment, out_dir, figures):
    results = experiment.get("results_dir", "")
    sim = read_csv(os.path.join(results, "markers.csv"))
    measured = classify_measured(experiment.get("measured", []))
    meas = measured.get("markers", (None, None))[1]
    if sim is None or "marker" not in sim:
        return
    ids = sorted({int(m) for m in sim["marker"]})
    columns = min(4, len(ids))
    rows = math.ceil(len(ids) / columns)
    plt.figure(figsize=(2.6 * columns, 2.0 * rows + 0.4))
    for k, marker in enumerate(ids):
        ax = plt.subplot(rows, columns, k + 1)
        s = sim["marker"] == marker
        ax.plot(sim["time_s"][s], numpy.linalg.norm(numpy.column_stack(
            [sim["dx_mm"][s], sim["dy_mm"][s], sim["dz_mm"][s]]), axis=1), color="#1f77b4", label="simulated")
        if meas is not None:
            m = meas["marker"] == marker
            ax.plot(meas["time_s"][m], numpy.linalg.norm(numpy.column_stack(
                [meas["dx_mm"][m], meas["dy_mm"][m], meas["dz_mm"][m]]), axis=1), ".", ms=2.5,
                color="#d62728", label="measured")
        ax.set_title(f"marker {marker}", fontsize=9)
        ax.tick_params(labelsize=7)
        if k % columns == 0:
            ax.set_ylabel("|displacement| (mm)", fontsize=8)
        if k >= len(ids) - columns:
            ax.set_xlabel("time (s)", fontsize=8)
        if k == 0:
            ax.legend(fontsize=7)
    figure(os.path.join(out_dir, f"over_time_{experiment['name']}_markers.png"),
           f"{experiment['name']}: marker displacement magnitude over time, simulated (line) and "
           "measured (dots)", figures)


def force_curves(experiment, diagnosis, out_dir, figures):
    results = experiment.get("results_dir", "")
    sim = read_csv(os.path.join(results, "force.csv"))
    measured = classify_measured(experiment.get("measured", []))
    meas = measured.get("force", (None, None))[1]
    series = (diagnosis or {}).get("series", {})
    if sim is None and meas is None:
        return
    axial = meas is not None and "axial_force_mN" in meas
    if axial:
        # The insertion device measures the needle's axial force, not the guide's contact force
        # (force.csv): the simulated counterpart is the shaft friction in tip.csv, when written.
        tip = read_csv(os.path.join(results, "tip.csv"))
        sim = {"time_s": tip["time_s"], "shaft_friction_mN": tip["shaft_friction_mN"]} \
            if tip is not None and "shaft_friction_mN" in tip else None
    plt.figure(figsize=(6.4, 3.2))
    if sim is not None and force_column(sim):
        plt.plot(sim["time_s"], sim[force_column(sim)], color="#1f77b4", label=f"simulated ({force_column(sim)})")
    if meas is not None and force_column(meas):
        plt.plot(meas["time_s"], meas[force_column(meas)], ".", ms=3, color="#d62728", label="measured")
        if "force_time_s" in series and "force_residual_after_mN" in series:
            # The diagnosis stores measured - predicted; the corrected model's force is then
            # measured - residual at the same times.
            t = numpy.array(series["force_time_s"])
            f = numpy.interp(t, meas["time_s"], meas[force_column(meas)])
            plt.plot(t, f - numpy.array(series["force_residual_after_mN"]), color="#2ca02c",
                     label="corrected model (diagnosis)")
    plt.xlabel("time (s)")
    plt.ylabel("force (mN)")
    plt.legend(fontsize=8)
    figure(os.path.join(out_dir, f"over_time_{experiment['name']}_force.png"),
           f"{experiment['name']}: force over time, simulated, measured and (where diagnosed) the "
           "corrected model", figures)


def rmse_curves(experiment, diagnosis, out_dir, figures):
    series = (diagnosis or {}).get("series", {})
    if "rms_before_mm" in series and "time_s" in series:
        x, before, after, xlabel, what = series["time_s"], series["rms_before_mm"], series.get(
            "rms_after_mm"), "time (s)", "marker residual RMS"
    elif "tip_error_before_mm" in series and "depth_mm" in series:
        x, before, after, xlabel, what = series["depth_mm"], series["tip_error_before_mm"], series.get(
            "tip_error_after_mm"), "insertion depth (mm)", "tip error"
    else:
        return
    plt.figure(figsize=(6.4, 3.0))
    plt.plot(x, before, color="#ff7f0e", label="model before the diagnosis")
    if after is not None:
        plt.plot(x, after, color="#2ca02c", label="corrected model")
    plt.xlabel(xlabel)
    plt.ylabel(f"{what} (mm)")
    plt.legend(fontsize=8)
    figure(os.path.join(out_dir, f"over_time_{experiment['name']}_residual.png"),
           f"{experiment['name']}: {what} against the measurement, before and after the correction",
           figures)


def tip_track(experiment, out_dir, figures):
    results = experiment.get("results_dir", "")
    sim = read_csv(os.path.join(results, "tip.csv"))
    measured = classify_measured(experiment.get("measured", []))
    meas = measured.get("tip", (None, None))[1]
    if sim is None:
        return
    fig, axes = plt.subplots(1, 3, figsize=(9.6, 2.8))
    for ax, axis in zip(axes, ("x_mm", "y_mm", "z_mm")):
        ax.plot(sim["depth_mm"], sim[axis], color="#1f77b4", label="simulated")
        if meas is not None:
            ax.plot(meas["depth_mm"], meas[axis], ".", ms=2.5, color="#d62728", label="measured")
        ax.set_xlabel("insertion depth (mm)", fontsize=8)
        ax.set_ylabel(f"tip {axis[0]} (mm)", fontsize=8)
        ax.tick_params(labelsize=7)
    axes[0].legend(fontsize=7)
    figure(os.path.join(out_dir, f"over_time_{experiment['name']}_tip.png"),
           f"{experiment['name']}: needle-tip track (x, y, z against depth), simulated and measured",
           figures)


def main():
    if len(sys.argv) != 3:
        print(__doc__)
        return 2
    with open(sys.argv[1]) as f:
        plan = json.load(f)
    out_dir = sys.argv[2]
    os.makedirs(out_dir, exist_ok=True)
    os.chdir(plan["case_dir"])
    notes, figures = [], []
    organs = organ_table(plan.get("organs_csv"))
    try:
        surfaces = organ_surfaces(plan.get("surfaces_dir"), notes)
    except Exception as e:  # noqa: BLE001
        notes.append(f"organ surfaces left out ({type(e).__name__}: {e})")
        surfaces = []
    scene = {"coordinates": "world millimetres, RAS", "organs": surfaces, "experiments": []}
    for experiment in plan.get("experiments", []):
        # A file a stage wrote badly costs its part of the page, not the page: say so and go on.
        def attempt(what, action):
            try:
                return action()
            except Exception as e:  # noqa: BLE001 (any failure of one part)
                plt.close("all")
                notes.append(f"{experiment['name']}: {what} left out ({type(e).__name__}: {e})")
                return None
        part = attempt("3D data", lambda: experiment_scene(experiment, organs, notes))
        if part is not None:
            scene["experiments"].append(part)
        diagnosis = attempt("diagnosis curves", lambda: read_json(experiment.get("diagnosis_json")))
        attempt("marker curves", lambda: marker_curves(experiment, out_dir, figures))
        attempt("force curves", lambda: force_curves(experiment, diagnosis, out_dir, figures))
        attempt("tip track", lambda: tip_track(experiment, out_dir, figures))
        attempt("residual curves", lambda: rmse_curves(experiment, diagnosis, out_dir, figures))
    with open(os.path.join(out_dir, "scene.js"), "w") as f:
        f.write("// The 3D view's data for report.html, written by scripts/report/report_assets.py.\n")
        f.write("window.PROSTASIM_SCENE = ")
        json.dump(scene, f, separators=(",", ":"), sort_keys=True)
        f.write(";\n")
    with open(os.path.join(out_dir, "assets.json"), "w") as f:
        json.dump({"figures": figures, "notes": notes}, f, indent=1, sort_keys=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
