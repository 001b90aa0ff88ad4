#!/usr/bin/python3
"""Figure of prostasim-plan: straight-line against planned needle paths in the guide frame (side
view: depth against the offset along the guide; top view: depth against the lateral offset), the
undeformed and deformed targets and the planned tips. Usage: plot_plan.py plot.json out.png"""
import json
import os
import sys

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np


def main():
    data = json.load(open(sys.argv[1]))
    out = sys.argv[2]
    axis, along, lateral = (np.array(data[k]) for k in ("axis", "along", "lateral"))
    fig, axes = plt.subplots(1, 2, figsize=(11, 5))
    for ax, side, name in ((axes[0], along, "along the guide"), (axes[1], lateral, "lateral")):
        for k, t in enumerate(data["targets"]):
            def proj(points):
                p = np.atleast_2d(np.array(points, dtype=float))
                return p @ side, p @ axis
            first = k == 0
            if len(t["straight_path"]) > 1:
                u, d = proj(t["straight_path"])
                ax.plot(u, d, "--", color="0.6", lw=1, label="straight-line plan" if first else None)
            if len(t["planned_path"]) > 1:
                u, d = proj(t["planned_path"])
                ax.plot(u, d, "-", color="tab:green" if t["status"] == "reached" else "tab:red", lw=1.2,
                        label="planned path" if first else None)
            u, d = proj(t["target"])
            ax.plot(u, d, "kx", ms=6, label="target (undeformed)" if first else None)
            if not t["planned_path"]:
                continue  # no insertion could be run for this target
            u, d = proj(t["deformed"])
            ax.plot(u, d, "o", mfc="none", mec="tab:blue", ms=7, label="target (deformed)" if first else None)
            u, d = proj(t["tip"])
            ax.plot(u, d, ".", color="tab:green", ms=6, label="planned tip" if first else None)
            u, d = proj(t["straight_tip"])
            ax.plot(u, d, ".", color="0.5", ms=5, label="straight-line tip" if first else None)
        ax.set_xlabel(f"offset {name} (mm)")
        ax.set_ylabel("along the insertion axis (mm)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="best")
    reached = sum(1 for t in data["targets"] if t["status"] == "reached")
    fig.suptitle(f"Insertion plans: {reached} of {len(data['targets'])} targets reached")
    fig.tight_layout()
    staged = out + ".tmp.png"
    fig.savefig(staged, dpi=120)
    os.replace(staged, out)


if __name__ == "__main__":
    main()
