"""A noise-free prostasim-twin output (markers.csv, force.csv) as a vector in the row order of a
diagnosis' model_floor.csv (its `observation` labels): shared by the model-floor benchmark scripts."""
import csv

import numpy as np


def load_twin_rows(directory, index):
    """index: observation label -> row. Every row must be found in the twin's files."""
    v = np.full(len(index), np.nan)
    for r in csv.DictReader(open(f"{directory}/markers.csv")):
        for c in ("dx_mm", "dy_mm", "dz_mm"):
            key = f"marker {r['marker']} {c} at {r['time_s']} s"
            if key in index: v[index[key]] = float(r[c])
    for r in csv.DictReader(open(f"{directory}/force.csv")):
        key = f"contact_force_mN at {r['time_s']} s"
        if key in index: v[index[key]] = float(r["contact_force_mN"])
    assert not np.isnan(v).any(), f"{directory}: rows of model_floor.csv missing from its markers.csv or force.csv"
    return v
