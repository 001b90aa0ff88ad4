#!/usr/bin/env python3
"""What the screen sees of a hidden one-parameter effect on fine-mesh data: the truth's noise-free
signature projected on the model's sensitivity (the screen's direction), against the noise alone and
against the modal floor's covariance with and without some of its modes.
docs/benchmarks/diagnosis.md, "Why the boundary penalty is not named at full size".

    benchmarks/model_floor_signature_projection.py --rows MODEL_FLOOR_CSV --model-null DIR --truth-null DIR
        --tangent DIR STEP --typical DIR VALUE --pairs VALUE=MODEL_DIR,TRUTH_DIR... [--name along_boundary_penalty]

MODEL_FLOOR_CSV: model_floor.csv of a diagnosis of the case with the modal floor (its rows, noise,
remainder, ratio and every mode, the candidate-direction ones too); every DIR a noise-free
prostasim-twin output (force.csv, markers.csv): the model's and the truth's null, the model with the
effect at its finite-difference STEP (the screen's tangent) and at its typical VALUE (the detection
limit's secant), and per VALUE the model and the truth with the effect. A model change is corrected
as the floor corrects it (force rows by the ratio, markers unchanged). Printed per metric:
z = s^T C^-1 x / sqrt(s^T C^-1 s) along the tangent s (the 1-dof score is z^2) of the detection
limit's promise (VALUE times the per-unit figure: the tangent, capped by the typical secant along
it), the model's own signature, the truth's, the truth mesh's own draw (truth null - refined mean)
and truth + draw (what a noise-free trial scores); with the whitened sizes and the cosine of the
truth's and the model's signatures, and z split by channel (force rows only, marker rows only).
"""
import argparse, csv
import numpy as np

from twin_rows import load_twin_rows

ap = argparse.ArgumentParser()
ap.add_argument("--rows", required=True)
ap.add_argument("--model-null", required=True)
ap.add_argument("--truth-null", required=True)
ap.add_argument("--tangent", nargs=2, required=True)
ap.add_argument("--typical", nargs=2, required=True)
ap.add_argument("--pairs", nargs="+", required=True)
ap.add_argument("--name", default="along_boundary_penalty", help="the candidate's own mode (left out in one metric)")
a = ap.parse_args()

rows = list(csv.DictReader(open(a.rows)))
index = {r["observation"]: i for i, r in enumerate(rows)}
force = np.array([r["channel"] == "force" for r in rows])
noise = np.array([float(r["noise_sigma"]) for r in rows])
variance = noise**2 + np.array([float(r["floor_sigma"]) for r in rows]) ** 2
refined_mean = np.array([float(r["refined_mean"]) for r in rows])
ratio = np.array([float(r["scale"]) for r in rows])
mode_names = [k for k in rows[0] if k.startswith("mode_")]
modes = np.array([[float(r[k]) for k in mode_names] for r in rows])


def load(d):
    """A twin output in the floor's row order (model_floor.csv's observation labels)."""
    return load_twin_rows(d, index)


class Metric:
    """x^T C^-1 y for C = diag(variance) + U U^T (Woodbury), U the kept modes."""

    def __init__(self, keep):
        self.u = modes[:, [k for k, n in enumerate(mode_names) if keep(n[5:])]]
        self.iv = 1.0 / variance
        self.inner = np.linalg.inv(self.u.T @ (self.iv[:, None] * self.u) + np.eye(self.u.shape[1]))

    def dot(self, x, y):
        ux, uy = self.u.T @ (self.iv * x), self.u.T @ (self.iv * y)
        return x @ (self.iv * y) - ux @ self.inner @ uy


metrics = {
    "noise + remainder": Metric(lambda n: False),
    "mesh draws only": Metric(lambda n: n.startswith("mesh_draw")),
    "all but the candidate modes": Metric(lambda n: not n.startswith("along_")),
    f"all but {a.name}": Metric(lambda n: n != a.name),
    "the floor (all modes)": Metric(lambda n: True),
}
model_null, truth_null = load(a.model_null), load(a.truth_null)
corrected = lambda d: np.where(force, ratio, 1.0) * (load(d) - model_null)
s = corrected(a.tangent[0]) / float(a.tangent[1])
typical = corrected(a.typical[0]) / float(a.typical[1])
draw = truth_null - refined_mean
pairs = [(float(v), corrected(m), load(t) - truth_null) for v, m, t in (p.replace("=", ",").split(",") for p in a.pairs)]
rms = lambda x, on: np.sqrt(np.mean((x[on] / noise[on]) ** 2))
print(f"tangent per unit: force {rms(s, force):.1f} sigma RMS, markers {rms(s, ~force):.3f}; "
      f"truth draw: force {rms(draw, force):.1f}, markers {rms(draw, ~force):.3f}")
for v, m, t in pairs:
    print(f"value {v:g}: truth signature force {rms(t, force):.1f} sigma RMS (final {t[force][-1]:.0f} mN), markers "
          f"{rms(t, ~force):.3f}; model (corrected) force {rms(m, force):.1f} (final {m[force][-1]:.0f} mN), markers {rms(m, ~force):.3f}")
for name, c in metrics.items():
    ns = np.sqrt(c.dot(s, s))
    z = lambda x: c.dot(s, x) / ns
    per_unit = min(c.dot(s, s), c.dot(s, typical) ** 2 / c.dot(s, s))
    print(f"\n{name}: truth draw z {z(draw):+.2f} (force rows {z(np.where(force, draw, 0)):+.2f}, "
          f"marker rows {z(np.where(force, 0, draw)):+.2f})")
    print("  value | promised z | model z | truth z (force, markers) | truth/model | truth+draw z, score | "
          "|truth|_C |model|_C cos")
    for v, m, t in pairs:
        zt, zm = z(t), z(m)
        nt, nm = np.sqrt(c.dot(t, t)), np.sqrt(c.dot(m, m))
        print(f"  {v:5g} | {v * np.sqrt(per_unit):10.2f} | {zm:7.2f} | {zt:6.2f} ({z(np.where(force, t, 0)):+.2f}, "
              f"{z(np.where(force, 0, t)):+.2f}) | {zt / zm:11.2f} | {zt + z(draw):6.2f}, {(zt + z(draw)) ** 2:7.1f} | "
              f"{nt:8.1f} {nm:8.1f} {c.dot(t, m) / (nt * nm):+.3f}")
