#!/usr/bin/python3
"""Figure of prostasim-diagnose for the needle insertion: the tip error per depth before and after
the correction, against the noise level. Usage: plot_insertion_diagnosis.py report.json out_dir"""
import json
import os
import sys

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt


def main():
    report = json.load(open(sys.argv[1]))
    out = sys.argv[2]
    series = report["series"]
    rmse = report["rmse"]
    added = ", ".join(report["diagnosis"]["added_effects"]) or "nothing added"
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(series["depth_mm"], series["tip_error_before_mm"], "o-", ms=3,
            label=f"before (model as given), RMSE {rmse['tip_before_mm']:.3f} mm")
    ax.plot(series["depth_mm"], series["tip_error_after_mm"], "s-", ms=3,
            label=f"after ({added}), RMSE {rmse['tip_after_mm']:.3f} mm")
    ax.axhline(rmse["tip_noise_rmse_mm"], color="k", ls="--", lw=1,
               label=f"noise alone {rmse['tip_noise_rmse_mm']:.3f} mm")
    ax.set_xlabel("insertion depth (mm)")
    ax.set_ylabel("|measured - simulated tip| (mm)")
    ax.set_title("Needle tip: simulation against ultrasound")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "diagnosis_tip.png"), dpi=120)


if __name__ == "__main__":
    main()
