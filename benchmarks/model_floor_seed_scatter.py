#!/usr/bin/env python3
"""The seed scatter of the fine meshes per variant of benchmarks/model_floor_seed_scatter.sh.

    benchmarks/model_floor_seed_scatter.py OUT [--force-sigma-mN 20] [--marker-sigma-mm 0.08]

Per variant (OUT/NAME/same and OUT/NAME/fine_2..5, noise-free twin data): the final guide force of
each fine mesh at the end of the push and their sd over the mean; the seed scatter (each fine mesh
minus the four's mean, RMS over the rows in noise sigma, averaged over the meshes) of the force
record and the markers; the force in the first 0.5 s of the push (the contact's first points);
the coarse model minus the fine mean (RMS, noise sigma).
"""
import argparse, csv, os
import numpy as np

ap = argparse.ArgumentParser()
ap.add_argument("out")
ap.add_argument("--force-sigma-mN", type=float, default=20.0)
ap.add_argument("--marker-sigma-mm", type=float, default=0.08)
a = ap.parse_args()


def read(d):
    f = list(csv.DictReader(open(f"{d}/force.csv")))
    m = list(csv.DictReader(open(f"{d}/markers.csv")))
    t = np.array([float(r["time_s"]) for r in f])
    force = np.array([float(r["contact_force_mN"]) for r in f])
    markers = np.array([[float(r[c]) for c in ("dx_mm", "dy_mm", "dz_mm")] for r in m]).ravel()
    return t, force, markers


def rms(x):
    return float(np.sqrt(np.mean(x ** 2)))


print("| variant | final force of seeds 2/3/4/5 (N) | sd / mean | seed scatter: force; markers (sigma RMS) | force at 0.5 s (mN) | coarse - fine mean: force; markers (sigma RMS) |")
print("|---|---|---|---|---|---|")
for name in sorted(os.listdir(a.out)):
    d = os.path.join(a.out, name)
    if not os.path.exists(f"{d}/fine_5/force.csv"):
        continue
    runs = [read(f"{d}/fine_{s}") for s in (2, 3, 4, 5)]
    t, _, _ = runs[0]
    F = np.array([r[1] for r in runs]); K = np.array([r[2] for r in runs])
    _, f0, k0 = read(f"{d}/same")
    end = int(np.argmin(np.abs(t - 10.0)))  # the end of the 5 mm push at 0.5 mm/s
    half = int(np.argmin(np.abs(t - 0.5)))
    fin = F[:, end]
    sf = np.mean([rms((f - F.mean(0)) / a.force_sigma_mN) for f in F])
    sk = np.mean([rms((k - K.mean(0)) / a.marker_sigma_mm) for k in K])
    print(f"| {name} | {' / '.join(f'{x / 1000:.2f}' for x in fin)} | {fin.std(ddof=1) / fin.mean() * 100:.1f} % | {sf:.1f}; {sk:.2f} | "
          f"{' / '.join(f'{x:.0f}' for x in F[:, half])} | {rms((f0 - F.mean(0)) / a.force_sigma_mN):.0f}; {rms((k0 - K.mean(0)) / a.marker_sigma_mm):.2f} |")
