#!/usr/bin/env python3
"""How well the modal model floor knows a new mesh draw along the candidates' directions, by the
number of refined meshes; and what the candidate-direction calibration (--model-floor-along-candidates)
leaves of each hidden effect. docs/benchmarks/diagnosis.md, "What drives the seed scatter".

    benchmarks/model_floor_draws.py --rows ROWS_CSV --model MODEL_DIR --refined DIR... --held-out DIR...
        --candidate NAME=DIR... [--effects TRIALS --signatures SIG_DIR --truth-null DIR] [--meshes 4 8 12 16]

ROWS_CSV: model_floor.csv of a diagnosis of the case (its rows, channels, noise sigma, ratio);
every DIR is a noise-free prostasim-twin output (force.csv, markers.csv): MODEL_DIR the model's
null, --refined the floor's refined meshes' nulls (`--truth fine-mesh --truth-mesh-seed 101..`:
the same numbers the floor caches), --held-out mesh draws not in the floor (fine truths of other
seeds), --candidate the model with one candidate at a finite value (its direction, corrected by
the ratio rows), --signatures SIG_DIR/f_NAME the fine-mesh truth with each TRIALS effect and
--truth-null that truth without it. The floor is built as model_floor_modes.cpp builds it (the
refined meshes' deviations, a scale per channel, 0.1 d; the remainder by leave-one-out, the
largest), for the first M refined meshes. Printed per M: held-out draws' chi-square (noise-free)
and their 1-dof scores along each candidate (chi-square(1) if the floor were right: median 0.45,
90 % 2.7); with --effects, per effect lambda = s^T C^-1 s and the best candidate's score of its
signature, without and with the candidate-direction modes.
"""
import argparse, csv
import numpy as np

from twin_rows import load_twin_rows

ap = argparse.ArgumentParser()
ap.add_argument("--rows", required=True)
ap.add_argument("--model", required=True)
ap.add_argument("--refined", nargs="+", required=True)
ap.add_argument("--held-out", nargs="+", required=True)
ap.add_argument("--candidate", nargs="+", required=True)
ap.add_argument("--effects")
ap.add_argument("--signatures")
ap.add_argument("--truth-null")
ap.add_argument("--meshes", nargs="+", type=int, default=[4, 8, 12, 16])
ap.add_argument("--unknown-fraction", type=float, default=0.1)
a = ap.parse_args()

rows = list(csv.DictReader(open(a.rows)))
index = {r["observation"]: i for i, r in enumerate(rows)}
channel = np.array([r["channel"] for r in rows])
sig = np.array([float(r["noise_sigma"]) for r in rows])
F, K = channel == "force", channel == "markers"


def load(d):
    return load_twin_rows(d, index)


model = load(a.model)
refined_all = [load(d) for d in a.refined]
held = [load(d) for d in a.held_out]
rbar_all = np.mean(refined_all, 0)
ratio = np.where(F & (np.abs(model) >= 10 * sig), rbar_all / np.where(model == 0, 1, model), 1.0)
cands = {}
for c in a.candidate:
    name, d = c.split("=", 1)
    cands[name] = ratio * (load(d) - model)


def modes(O):
    O = np.array(O); m = O.mean(0); n = len(O)
    cols = [(O - m).T * np.sqrt((1 + 1 / n) / (n - 1))]
    for sel in (F, K):
        on = np.where(sel, m, 0.0)
        s = np.array([on @ d / (on @ on) for d in O - m])
        cols.append((on * np.sqrt((1 + 1 / n) * np.sum(s ** 2) / (n - 1)))[:, None])
    cols.append(((m - model) * a.unknown_fraction)[:, None])
    return np.hstack(cols)


def gain(U, D):
    w = 1 / np.sqrt(D); Ut = U * w[:, None]
    return np.linalg.solve(Ut.T @ Ut + np.eye(U.shape[1]), Ut.T * w)


def remainder(others, e):
    U = modes(others); r2 = {"F": 0.0, "K": 0.0}
    for _ in range(200):
        D = sig ** 2 * (1 + np.where(F, r2["F"], r2["K"]))
        res = e - U @ (gain(U, D) @ e)
        new = {"F": np.mean((res / sig)[F] ** 2), "K": np.mean((res / sig)[K] ** 2)}
        if max(abs(new[c] - r2[c]) for c in r2) < 1e-10: break
        r2 = new
    return r2


def cinv(U, D):
    Di = 1 / D; S = np.eye(U.shape[1]) + U.T @ (U * Di[:, None])
    return np.diag(Di) - (U * Di[:, None]) @ np.linalg.solve(S, (U * Di[:, None]).T)


def floor(ref):
    r2s = [remainder([ref[k] for k in range(len(ref)) if k != j], ref[j] - np.mean([ref[k] for k in range(len(ref)) if k != j], 0))
           for j in range(len(ref))]
    r2 = {c: max(x[c] for x in r2s) for c in ("F", "K")}
    return modes(ref), sig ** 2 * (1 + np.where(F, r2["F"], r2["K"])), r2


def along(ref, U, D):
    """The candidate-direction modes of calibrate_floor_along (two passes, mean left-out score)."""
    alpha2 = {n: 0.0 for n in cands}
    cols = lambda: np.hstack([np.sqrt(alpha2[n]) * s[:, None] for n, s in cands.items()])
    for _ in range(2):
        extra = cols(); full = cinv(np.hstack([U, extra]), D); nxt = dict(alpha2)
        for n, s in cands.items():
            t = []
            for j in range(len(ref)):
                O = [ref[k] for k in range(len(ref)) if k != j]
                C = cinv(np.hstack([modes(O), extra]), D); e = ref[j] - np.mean(O, 0)
                t.append((s @ C @ e) ** 2 / (s @ C @ s))
            if np.mean(t) > 1: nxt[n] += (np.mean(t) - 1) / (s @ full @ s)
        alpha2 = nxt
    return np.hstack([U, cols()])


effects = []
if a.effects:
    truth_null = load(a.truth_null)
    for line in open(a.effects):
        name, eff, _seed, _ins = line.rstrip("\n").split("|")
        if eff: effects.append((name, load(f"{a.signatures}/f_{name}") - truth_null))

for M in a.meshes:
    if M > len(refined_all): continue
    ref = refined_all[:M]; U, D, r2 = floor(ref); rbar = np.mean(ref, 0)
    for label, Ci in [("modal", cinv(U, D))] + ([("modal + along candidates", cinv(along(ref, U, D), D))] if effects else []):
        chi = [(v - rbar) @ Ci @ (v - rbar) for v in held]
        sc = {n: [(s @ Ci @ (v - rbar)) ** 2 / (s @ Ci @ s) for v in held] for n, s in cands.items()}
        print(f"M = {M} ({label}): remainder force {np.sqrt(r2['F']):.2f}, markers {np.sqrt(r2['K']):.2f} sigma; "
              f"{len(held)} held-out draws: chi-square median {np.median(chi):.0f} on {len(rows)} rows; scores along candidates "
              "(median / largest): " + ", ".join(f"{n} {np.median(v):.1f} / {np.max(v):.1f}" for n, v in sc.items()))
        if effects:
            out = []
            for name, s in effects:
                best = max(cands, key=lambda n: (cands[n] @ Ci @ s) ** 2 / (cands[n] @ Ci @ cands[n]))
                out.append(f"{name} {s @ Ci @ s:.0f}/{(cands[best] @ Ci @ s) ** 2 / (cands[best] @ Ci @ cands[best]):.0f} ({best})")
            print("   lambda / best candidate's score (which): " + ", ".join(out))
