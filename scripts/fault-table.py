#!/usr/bin/python3
"""The README's IMU fault table: drift after an IMU fault, with and without the spike screen.

Simulates building and tunnel (seed 1), writes a copy of each dataset with its imu.csv
tampered (the other files linked), runs `lio`, `full` and `rio` on it with the default
options and with the screen off (accel_spike_mps2: 0, gyro_spike_rads: 0), and prints a
markdown table of the drift: the change of the position error (estimate - ground truth at the
scan ends) from 7.9 s to 12 s; for the fault that lasts to the end, the error at the end; for
the still-period glitch, the ATE. Usage:

    scripts/fault-table.py [--bin build-main/tools/trail_odom] [--out /tmp/fault-table] [--jobs 2]
"""
import argparse
import concurrent.futures
import json
import os
import subprocess
import sys

import numpy as np

MODES = ["lio", "full", "rio"]
# (label, scene, duration [s], kind, t0, t1, value, measure)
CASES = [
    ("none (clean run), building", "building", 20, "none", 0, 0, 0, "drift"),
    ("none (clean run), tunnel", "tunnel", 20, "none", 0, 0, 0, "drift"),
    ("no IMU for 1 s from 8 s, building", "building", 20, "gap", 8.0, 9.0, 0, "drift"),
    ("no IMU for 3 s from 8 s, building", "building", 20, "gap", 8.0, 11.0, 0, "drift"),
    ("no IMU for 3 s from 8 s, tunnel", "tunnel", 20, "gap", 8.0, 11.0, 0, "drift"),
    ("1 accelerometer reading of 3000 m/s^2 per axis at 8 s, building", "building", 20, "acc", 8.0, 1, 3000.0, "drift"),
    ("5 readings of 300 m/s^2 per axis, building", "building", 20, "acc", 8.0, 5, 300.0, "drift"),
    ("20 readings of 100 m/s^2 per axis, building", "building", 20, "acc", 8.0, 20, 100.0, "drift"),
    ("1 gyro reading of 100 rad/s per axis, building", "building", 20, "gyro", 8.0, 1, 100.0, "drift"),
    ("5 gyro readings of 30 rad/s per axis, building", "building", 20, "gyro", 8.0, 5, 30.0, "drift"),
    ("accelerometer x10, 8-9 s, building", "building", 20, "scale", 8.0, 9.0, 10.0, "drift"),
    ("accelerometer x10, 8-9 s, tunnel", "tunnel", 20, "scale", 8.0, 9.0, 10.0, "drift"),
    ("gyro x10, 8-9 s, building", "building", 20, "gscale", 8.0, 9.0, 10.0, "drift"),
    ("gyro x10, 8-9 s, tunnel", "tunnel", 20, "gscale", 8.0, 9.0, 10.0, "drift"),
    ("accelerometer x10 from 8 s to the end (54 s), tunnel, at the end", "tunnel", 62, "scale", 8.0, 1e9, 10.0, "end"),
    ("1 accelerometer reading of 3000 m/s^2 in the still period (0.5 s), building, ATE", "building", 20, "acc", 0.5,
     1, 3000.0, "ate"),
]


def tamper(src, dst, kind, t0, arg, value):
    lines = open(src).read().splitlines()
    out, hit = [lines[0]], 0
    for line in lines[1:]:
        v = line.split(",")
        t = float(v[0])
        if kind == "gap" and t0 <= t < arg:
            continue
        if kind == "scale" and t0 <= t < arg:
            v = v[:4] + ["%.9g" % (value * float(x)) for x in v[4:7]]
        elif kind == "gscale" and t0 <= t < arg:
            v = v[:1] + ["%.9g" % (value * float(x)) for x in v[1:4]] + v[4:]
        elif kind in ("acc", "gyro") and t >= t0 and hit < arg:
            hit += 1
            cols = range(4, 7) if kind == "acc" else range(1, 4)
            for c in cols:
                v[c] = "%.9g" % value
        out.append(",".join(v))
    open(dst, "w").write("\n".join(out) + "\n")


def error_at(traj, gt, t):
    i = np.argmin(np.abs(traj[:, 0] - t))
    j = np.argmin(np.abs(gt[:, 0] - traj[i, 0]))
    return traj[i, 1:4] - gt[j, 1:4]


def measure(run_dir, gt, how):
    if how == "ate":
        return json.load(open(os.path.join(run_dir, "summary.json")))["ate_rmse_m"]
    traj = np.loadtxt(os.path.join(run_dir, "trajectory.tum"))
    if how == "end":
        return float(np.linalg.norm(error_at(traj, gt, traj[-1, 0])))
    return float(np.linalg.norm(error_at(traj, gt, 12.0) - error_at(traj, gt, 7.9)))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bin", default="build-main/tools/trail_odom")
    ap.add_argument("--out", default="/tmp/fault-table")
    ap.add_argument("--jobs", type=int, default=2)
    a = ap.parse_args()
    binary = os.path.abspath(a.bin)
    if not os.access(binary, os.X_OK):
        sys.exit("fault-table: no trail_odom at %s (build first, or pass --bin)" % binary)
    os.makedirs(a.out, exist_ok=True)
    off = os.path.join(a.out, "unscreened.yaml")
    open(off, "w").write("estimator: {accel_spike_mps2: 0, gyro_spike_rads: 0}\n")

    def sim(scene, dur):
        d = os.path.join(a.out, "%s_%d" % (scene, dur))
        if not os.path.isdir(d):
            subprocess.run([binary, "simulate", "--scene", scene, "--seed", "1", "--duration", str(dur), "--out", d],
                           check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        return d

    bases = {(c[1], c[2]) for c in CASES}
    with concurrent.futures.ThreadPoolExecutor(a.jobs) as ex:
        base_dir = dict(zip(bases, ex.map(lambda b: sim(*b), bases)))
    jobs = []
    for k, (label, scene, dur, kind, t0, arg, value, how) in enumerate(CASES):
        base = base_dir[(scene, dur)]
        d = os.path.join(a.out, "case%02d" % k)
        os.makedirs(d, exist_ok=True)
        for f in os.listdir(base):
            if f != "imu.csv" and not os.path.exists(os.path.join(d, f)):
                os.symlink(os.path.join(base, f), os.path.join(d, f))
        tamper(os.path.join(base, "imu.csv"), os.path.join(d, "imu.csv"), kind, t0, arg, value)
        for m in MODES:
            for screened in (True, False):
                if kind in ("none", "gap") and not screened:
                    continue
                jobs.append((k, m, screened, d))

    def run(job):
        k, m, screened, d = job
        o = os.path.join(d, "%s_%s" % (m, "on" if screened else "off"))
        cmd = [binary, "run", d, "--mode", m, "--out", o] + ([] if screened else ["--config", off])
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        summary = json.load(open(os.path.join(o, "summary.json")))
        gt = np.loadtxt(os.path.join(d, "groundtruth.tum"))
        return job, measure(o, gt, CASES[k][7]), summary.get("velocity_resets", 0)

    results = {}
    with concurrent.futures.ThreadPoolExecutor(a.jobs) as ex:
        for n, (job, value, resets) in enumerate(ex.map(run, jobs), 1):
            results[job[:3]] = (value, resets)
            print("fault-table: %d / %d runs" % (n, len(jobs)), file=sys.stderr, end="\r")
    print(file=sys.stderr)

    def cell(k, m):
        def resets(n):
            return ", %d reset%s" % (n, "s" if n > 1 else "") if n else ""

        on, resets_on = results[(k, m, True)]
        text = "%.3g%s" % (on, resets(resets_on))
        if (k, m, False) in results:
            off_v, resets_off = results[(k, m, False)]
            text += " (%.3g%s)" % (off_v, resets(resets_off))
        return text

    print("| fault (IMU at 200 Hz) | `lio` | `full` | `rio` |")
    print("|---|---|---|---|")
    for k, c in enumerate(CASES):
        print("| %s | %s |" % (c[0], " | ".join(cell(k, m) for m in MODES)))


if __name__ == "__main__":
    main()
