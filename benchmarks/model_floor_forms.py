#!/usr/bin/python3
"""How the model floor's form was chosen (docs/benchmarks/diagnosis.md, "Independent truth with
the model floor"): noise-free twin data of the coarse phantom, the model itself (same/) and
refined meshes of several seeds (fine_SEED/), plus a hidden prostate x1.6 and boundary penalty 1
on the model (same_p16/, same_bp/) and on the seed-2 mesh (fine_2_p16/, fine_2_bp/). Prints
(1) how well a ratio or an offset correction carries a hidden effect from the coarse model to
the fine mesh, (2) how often a left-out seed's null fails the chi-square test under each form
of the floor's variance (four refined meshes, leave-one-out calibrated).
Make the folders in the case folder with, for each SEED (2 3 101 102 103 104 105):
  prostasim-twin CASE --noise-free --seed 1 --truth fine-mesh --truth-mesh-seed SEED \
      --truth-mesh-dir mesh_SEED --out-dir fine_SEED
  prostasim-twin CASE --noise-free --seed 1 --out-dir same       (and --effects ... for the others)
then: benchmarks/model_floor_forms.py FOLDER"""
import csv, itertools, sys
import numpy as np

SIGMA_MM, SIGMA_MN = 0.08, 20.0


def load(d):
    rows = list(csv.DictReader(open(f"{d}/markers.csv")))
    m = np.array([[float(r[k]) for k in ("dx_mm", "dy_mm", "dz_mm")] for r in rows]).ravel()
    g = np.repeat([int(r["marker"]) for r in rows], 3)
    f = np.array([float(r["contact_force_mN"]) for r in csv.DictReader(open(f"{d}/force.csv"))])
    return m, f, g


def rms(v, s):
    return float(np.sqrt(np.mean((v / s) ** 2)))


def variance(R, model, groups, mode, fraction=0.1):
    R = np.array(R); mean = R.mean(0); d = mean - model
    var = R.var(0, ddof=1) * (1 + 1 / len(R))
    out = np.zeros_like(d)
    for g in np.unique(groups):
        i = groups == g
        out[i] = var[i].mean() if mode == "group mean" else var[i].sum() / max((d[i] ** 2).sum(), 1e-30) * d[i] ** 2
    if mode == "per row":
        out = var
    return out + (fraction * d) ** 2, mean


def calibrated(R, model, groups, mode):
    v, mean = variance(R, model, groups, mode); c = 1.0
    for j in range(len(R)):
        others = [R[k] for k in range(len(R)) if k != j]
        vj, mj = variance(others, model, groups, mode)
        c = max(c, ((R[j] - mj) ** 2).sum() / vj.sum())
    return v * c, mean


def main(folder):
    sm, sf, g = load(f"{folder}/same")
    tm, tf, _ = load(f"{folder}/fine_2")
    print("(1) a hidden effect carried to the fine mesh (seed 2) by the floor of that same mesh:")
    for effect in ("p16", "bp"):
        cm, cf, _ = load(f"{folder}/same_{effect}"); fm, ff, _ = load(f"{folder}/fine_2_{effect}")
        ratio = np.where(sf > 10 * SIGMA_MN, tf / np.where(sf > 10 * SIGMA_MN, sf, 1), 1.0)
        offset = np.where(sf > 10 * SIGMA_MN, 0.0, tf - sf)
        print(f"  {effect}: force signature {rms(cf - sf, SIGMA_MN):.1f} sigma on the model, {rms(ff - tf, SIGMA_MN):.1f} on "
              f"the fine mesh; fine(effect) - corrected model(effect): ratio {rms(ff - (cf * ratio + offset), SIGMA_MN):.1f}, "
              f"offset {rms(ff - (cf + tf - sf), SIGMA_MN):.1f} sigma RMS; markers (offset) {rms(fm - (cm + tm - sm), SIGMA_MM):.2f}")
    seeds = [s for s in (2, 3, 101, 102, 103, 104, 105)]
    F = {s: load(f"{folder}/fine_{s}") for s in seeds}
    print("  final force by seed (mN):", {s: round(float(F[s][1][-1])) for s in seeds}, "model", round(float(sf[-1])))
    print("(2) a left-out seed's null against four others' floor (chi-square per row, noise included):")
    zero = np.zeros(len(sf), int)
    for mode in ("proportional to d", "per row", "group mean"):
        res = []
        for truth in seeds:
            for comb in itertools.combinations([s for s in seeds if s != truth], 4):
                vm, mm = calibrated([F[s][0] for s in comb], sm, g, mode)
                vf, mf = calibrated([F[s][1] for s in comb], sf, zero, mode)
                rm, rf = F[truth][0] - mm, F[truth][1] - mf
                res.append((np.sum((rm ** 2 + SIGMA_MM ** 2) / (SIGMA_MM ** 2 + vm)) +
                            np.sum((rf ** 2 + SIGMA_MN ** 2) / (SIGMA_MN ** 2 + vf))) / (len(rm) + len(rf)))
        res = np.array(res)
        print(f"  {mode:<18}: median {np.median(res):.2f}, 90 % {np.quantile(res, 0.9):.2f}; above the 1 % critical "
              f"value (1.10 per row) in {100 * np.mean(res > 1.10):.0f} % of {len(res)} draws")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else ".")
