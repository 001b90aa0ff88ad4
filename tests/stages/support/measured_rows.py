"""The measured rows of an indentation data folder (the twin's markers.csv and force.csv) in the
diagnosis' order: every marker sample's dx, dy, dz, then the guide force (mm, then mN)."""
import csv


def rows(folder):
    v = []
    for r in csv.DictReader(open(f"{folder}/markers.csv")):
        v += [float(r[k]) for k in ("dx_mm", "dy_mm", "dz_mm")]
    return v + [float(r["contact_force_mN"]) for r in csv.DictReader(open(f"{folder}/force.csv"))]
