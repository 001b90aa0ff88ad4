#!/usr/bin/python3
"""Figures of prostasim-diagnose: per-marker errors before/after, error over time (markers and
guide force), and the screening of each round. Usage: plot_diagnosis.py report.json out_dir"""
import json
import os
import sys

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np


def main():
    report = json.load(open(sys.argv[1]))
    out = sys.argv[2]
    noise = report["rmse"]["noise_rms_mm"]

    markers = report["markers"]
    ids = [m["marker"] for m in markers]
    x = np.arange(len(ids))
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.bar(x - 0.2, [m["rms_error_before_mm"] for m in markers], 0.4, label="before (model as given)")
    ax.bar(x + 0.2, [m["rms_error_after_mm"] for m in markers], 0.4, label="after (corrected model)")
    ax.axhline(noise, color="k", ls="--", lw=1, label=f"noise RMS {noise:.3f} mm")
    ax.set_xticks(x)
    ax.set_xticklabels([str(i) for i in ids])
    ax.set_xlabel("marker")
    ax.set_ylabel("RMS displacement error over time (mm)")
    added = ", ".join(report["diagnosis"]["added_effects"]) or "nothing added"
    ax.set_title(f"Per-marker error: {added}")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "diagnosis_markers.png"), dpi=120)
    plt.close(fig)

    s = report["series"]
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    a1.plot(s["time_s"], s["rms_before_mm"], label="before")
    a1.plot(s["time_s"], s["rms_after_mm"], label="after")
    a1.axhline(noise, color="k", ls="--", lw=1, label="noise RMS")
    a1.set_ylabel("marker RMSE (mm)")
    a1.legend(fontsize=8)
    a1.set_title("Error over time (push, then hold)")
    if s["force_time_s"]:
        a2.plot(s["force_time_s"], s["force_residual_before_mN"], label="before")
        a2.plot(s["force_time_s"], s["force_residual_after_mN"], label="after")
        sigma = report["rmse"]["force_noise_mN"]
        a2.axhspan(-sigma, sigma, color="0.85", label="noise +-1 sigma")
        a2.legend(fontsize=8)
    a2.set_ylabel("force: measured - simulated (mN)")
    a2.set_xlabel("time (s)")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "diagnosis_over_time.png"), dpi=120)
    plt.close(fig)

    rounds = [r for r in report["diagnosis"]["rounds"] if r["screening"]]
    fig, axes = plt.subplots(1, max(1, len(rounds)), figsize=(4.5 * max(1, len(rounds)), 4), squeeze=False)
    for k, r in enumerate(rounds):
        ax = axes[0][k]
        names = [c["effect"] for c in r["screening"] if "unavailable" not in c]
        share = [100 * c["explained_fraction"] for c in r["screening"] if "unavailable" not in c]
        colors = ["tab:red" if n == r["winner"] else "tab:gray" for n in names]
        ax.barh(names[::-1], share[::-1], color=colors[::-1])
        ax.set_xlabel("share of residual explained (%)")
        ax.set_title(f"round {k + 1}: {r['winner'] or 'nothing added'}", fontsize=9)
        ax.tick_params(axis="y", labelsize=7)
    if not rounds:
        axes[0][0].text(0.5, 0.5, "residual at the noise level: no screening", ha="center")
    fig.tight_layout()
    fig.savefig(os.path.join(out, "diagnosis_screening.png"), dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main()
