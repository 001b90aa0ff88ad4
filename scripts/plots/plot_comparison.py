#!/usr/bin/python3
"""Figures for prostasim-compare: reads a comparison JSON, writes PNGs into the output folder.

markers: marker_arrows.png (measured and simulated displacement arrows per marker, two views,
         with the error between their tips), marker_errors.png (per-marker absolute error bars).
tip:     tip_trajectory.png (simulated and measured tip, lateral coordinates against depth),
         tip_errors.png (error against depth, peak marked).
Each PNG is written to a temporary name and renamed, like every ProstaSim output.
"""
import json
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def save(fig, out_dir, name):
    target = os.path.join(out_dir, name)
    temp = os.path.join(out_dir, "." + name + ".tmp.png")
    fig.savefig(temp, dpi=120, bbox_inches="tight")
    plt.close(fig)
    os.replace(temp, target)


def plot_markers(report, out_dir):
    markers = report["markers"]
    ids = [m["marker"] for m in markers]
    sim = np.array([m["simulated_displacement_mm"] for m in markers])
    mea = np.array([m["measured_displacement_mm"] for m in markers])
    err = np.array([m["absolute_error_mm"] for m in markers])

    # Arrows start at each marker's undeformed position (world mm) where it is known, else on a row.
    if all("reference_position_mm" in m for m in markers):
        origin = np.array([m["reference_position_mm"] for m in markers])
    else:
        origin = np.zeros((len(ids), 3))
        origin[:, 0] = 10.0 * np.arange(len(ids))
    spread = max(np.ptp(origin, axis=0).max(), 10.0)
    longest = max(np.abs(np.concatenate([sim, mea])).max(), 1e-9)
    scale = 0.25 * spread / longest  # the longest arrow spans a quarter of the marker cloud

    fig, axes = plt.subplots(1, 2, figsize=(12, 5.5))
    for ax, (a, b, title) in zip(axes, [(0, 1, "axial view (x-y)"), (1, 2, "sagittal view (y-z)")]):
        for k, marker in enumerate(ids):
            o = origin[k, [a, b]]
            tip_measured = o + scale * mea[k, [a, b]]
            tip_simulated = o + scale * sim[k, [a, b]]
            ax.annotate("", xy=tip_measured, xytext=o,
                        arrowprops=dict(arrowstyle="->", color="tab:blue", lw=2))
            ax.annotate("", xy=tip_simulated, xytext=o,
                        arrowprops=dict(arrowstyle="->", color="tab:orange", lw=2))
            ax.plot(*zip(tip_measured, tip_simulated), color="tab:red", lw=1.5, ls=":")
            ax.plot(*o, "k.", ms=6)
            ax.annotate(str(marker), o, textcoords="offset points", xytext=(-10, -12))
        ax.set_title(title)
        ax.set_xlabel("xyz"[a] + " (mm, RAS)")
        ax.set_ylabel("xyz"[b] + " (mm, RAS)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    axes[0].plot([], [], color="tab:blue", label="measured")
    axes[0].plot([], [], color="tab:orange", label="simulated")
    axes[0].plot([], [], color="tab:red", ls=":", label="error")
    axes[0].legend(loc="best")
    fig.suptitle(f"Marker displacements at t = {report['time_s']:.2f} s (arrows x{scale:.1f}), "
                 f"RMSE {report['rmse_mm']:.3f} mm, max {report['max_error_mm']:.3f} mm "
                 f"(marker {report['max_error_marker']})")
    save(fig, out_dir, "marker_arrows.png")

    fig, ax = plt.subplots(figsize=(7, 4))
    ax.bar([str(i) for i in ids], err, color="tab:red")
    ax.axhline(report["rmse_mm"], color="k", ls="--", label=f"RMSE {report['rmse_mm']:.3f} mm")
    ax.set_xlabel("marker")
    ax.set_ylabel("absolute error (mm)")
    ax.set_title("Per-marker absolute displacement error")
    ax.legend()
    save(fig, out_dir, "marker_errors.png")


def plot_tip(report, out_dir):
    samples = report["samples"]
    depth = np.array([s["depth_mm"] for s in samples])
    sim = np.array([s["simulated_mm"] for s in samples])
    mea = np.array([s["measured_mm"] for s in samples])
    err = np.array([s["error_mm"] for s in samples])
    # Lateral coordinates: the two axes that vary least with depth (the insertion axis varies most).
    spread = np.ptp(mea, axis=0)
    lateral = np.argsort(spread)[:2]
    names = "xyz"
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, axis in zip(axes, lateral):
        ax.plot(depth, mea[:, axis], "o", color="tab:blue", label="measured")
        ax.plot(depth, sim[:, axis], "-", color="tab:orange", label="simulated")
        ax.set_xlabel("insertion depth (mm)")
        ax.set_ylabel(f"tip {names[axis]} (mm)")
        ax.legend()
    fig.suptitle(f"Needle tip, simulated against measured: RMSE {report['rmse_mm']:.3f} mm")
    save(fig, out_dir, "tip_trajectory.png")

    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(depth, err, "o-", color="tab:red")
    ax.axvline(report["peak_error_depth_mm"], color="k", ls=":",
               label=f"peak {report['peak_error_mm']:.3f} mm at {report['peak_error_depth_mm']:.1f} mm")
    ax.set_xlabel("insertion depth (mm)")
    ax.set_ylabel("tip error (mm)")
    ax.legend()
    save(fig, out_dir, "tip_errors.png")


def main():
    report_path, out_dir = sys.argv[1], sys.argv[2]
    with open(report_path) as f:
        report = json.load(f)
    os.makedirs(out_dir, exist_ok=True)
    if report["kind"] == "markers":
        plot_markers(report, out_dir)
    else:
        plot_tip(report, out_dir)


if __name__ == "__main__":
    main()
