#!/usr/bin/python3
"""Seeded random targets inside the prostate of a mesh: uniform by volume over the tetrahedra of
canonical organ 2 (prostate, data/organs.csv) in mesh.vtu's "organ" cell data.
Usage: prostate_targets.py mesh.vtu targets.csv SEED COUNT   (CSV: target,x_mm,y_mm,z_mm)"""
import sys

import meshio
import numpy as np


def main():
    mesh_path, out, seed, count = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
    mesh = meshio.read(mesh_path)
    cells = mesh.cells_dict["tetra"]
    if "organ" not in mesh.cell_data_dict:
        sys.exit(f"{mesh_path}: no 'organ' cell data ({list(mesh.cell_data_dict)})")
    organ = np.asarray(mesh.cell_data_dict["organ"]["tetra"])
    ids = np.flatnonzero(organ == 2)
    if len(ids) == 0:
        sys.exit(f"{mesh_path}: no prostate tetrahedra")
    p = mesh.points[cells[ids]]
    vol = np.abs(np.einsum("ij,ij->i", np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), p[:, 3] - p[:, 0])) / 6
    rng = np.random.default_rng(seed)
    with open(out, "w") as f:
        f.write("target,x_mm,y_mm,z_mm\n")
        for k in range(count):
            t = rng.choice(len(ids), p=vol / vol.sum())
            x = rng.dirichlet(np.ones(4)) @ p[t]
            f.write(f"t{k + 1:02d},{x[0]:.4f},{x[1]:.4f},{x[2]:.4f}\n")
    print(f"{count} targets in {len(ids)} prostate tetrahedra ({vol.sum() / 1000:.1f} mL), seed {seed}")


if __name__ == "__main__":
    main()
