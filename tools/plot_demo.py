#!/usr/bin/python3
"""Plots of a `trail_odom demo` output directory (needs python3-matplotlib).

  top_view.png      ground truth and each mode, seen from above
  gamma.png         the `full` trajectory coloured by gamma_applied
  rte_over_time.png per-segment relative translation error per mode
Usage: plot_demo.py DIR
"""
import csv
import json
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def read_tum(path):
    rows = []
    with open(path) as f:
        for line in f:
            if line.startswith("#") or not line.strip():
                continue
            v = [float(x) for x in line.split()]
            rows.append(v)
    return rows


def read_diag(path):
    with open(path) as f:
        return list(csv.DictReader(f))


def main(d):
    summary = json.load(open(os.path.join(d, "summary.json")))
    modes = [r["mode"] for r in summary["runs"]]
    gt = read_tum(os.path.join(d, "groundtruth.tum"))

    fig, ax = plt.subplots(figsize=(7, 6))
    ax.plot([r[1] for r in gt], [r[2] for r in gt], "k-", lw=2, label="ground truth")
    for m in modes:
        est = read_tum(os.path.join(d, m, "trajectory.tum"))
        ax.plot([r[1] for r in est], [r[2] for r in est], lw=1, label=m)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("scene %s: top view" % summary["scene"])
    ax.legend()
    fig.savefig(os.path.join(d, "top_view.png"), dpi=120)
    plt.close(fig)

    gm = "full" if "full" in modes else modes[-1]
    diag = read_diag(os.path.join(d, gm, "diagnostics.csv"))
    diag = [r for r in diag if r["status"] != "startup" and r["mode"] != "none"]
    if diag:
        fig, ax = plt.subplots(figsize=(7, 6))
        sc = ax.scatter([float(r["px"]) for r in diag], [float(r["py"]) for r in diag],
                        c=[float(r["gamma_applied"]) for r in diag], cmap="viridis", s=8)
        fig.colorbar(sc, ax=ax, label="gamma applied")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title("%s trajectory coloured by gamma" % gm)
        fig.savefig(os.path.join(d, "gamma.png"), dpi=120)
        plt.close(fig)

    # RTE over time: 1 m segments on the estimate, as in the metric.
    fig, ax = plt.subplots(figsize=(8, 4))
    gt_t = [r[0] for r in gt]
    for m in modes:
        est = read_tum(os.path.join(d, m, "trajectory.tum"))
        ts, errs = [], []
        i, acc = 0, 0.0
        def ref_at(t):
            lo, hi = 0, len(gt_t) - 1
            while lo < hi:
                mid = (lo + hi) // 2
                if gt_t[mid] < t:
                    lo = mid + 1
                else:
                    hi = mid
            return gt[lo]
        for j in range(1, len(est)):
            acc += math.dist(est[j][1:4], est[j - 1][1:4])
            if acc >= 1.0:
                qi, qj = ref_at(est[i][0]), ref_at(est[j][0])
                de = [est[j][k] - est[i][k] for k in (1, 2, 3)]
                dq = [qj[k] - qi[k] for k in (1, 2, 3)]
                errs.append(abs(math.hypot(*de) - math.hypot(*dq)))
                ts.append(est[i][0])
                i, acc = j, 0.0
        ax.plot(ts, errs, label=m)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("segment length error [m/m]")
    ax.set_title("relative error over time (1 m segments)")
    ax.legend()
    fig.savefig(os.path.join(d, "rte_over_time.png"), dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    main(sys.argv[1])
