"""
Detection statistics by seeded Monte Carlo: rates, times to detect, false alarms per hour.

Every trial is one simulated joint (config/paper_simulator.yaml) with its own seed, a random
trajectory (bench/_common.py), a random load (gravity torque 25-45 N·m, load inertia
0.4-0.9 kg·m²) and random sensor noise (each standard deviation x 0.8-1.25). All trials run
at once through ``BatchSimulation``, and each is monitored with the paper's parameters and
with calibrated ones (``calibrate`` on 60 s of healthy data), on the same readings.

* Faults: every sensor x every fault kind over a range of sizes, ``--trials`` trials each,
  8 s long with the fault from a random time in 4-6 s. Detected: a constraint that reads the
  faulty sensor raises a fault at or after the start. Time to detect: from the start.
* False alarms: ``--hours`` of healthy trials (95 s each; the time after warm-up counts),
  every rise of a fault of any constraint with latching off.
* Smallest detectable bias of each sensor: the smallest bias of the size grid that every
  trial detects, with that configuration's false alarms alongside.

Run: .venv/bin/python bench/detection.py [--quick] [--trials 20] [--hours 10]
"""
import argparse
import math
import sys
import time

import numpy as np

from _common import (calibrated_monitor, checks, paper_configs, random_joint, reads_of,
                     run_batch)
from sea_diagnostics.sim.faults import FaultSpec
from sea_diagnostics.core.signals import SENSORS, UNITS

BIAS = {  # a grid per sensor, from below the calibrated reach to above the paper's
    "theta_m": (0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5),
    "theta_l": (2e-5, 5e-5, 1e-4, 2e-4, 5e-4, 1e-3, 2e-3, 5e-3),
    "tau_sea": (0.1, 0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0),
    "i_m": (0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0),
    "v_m": (0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0),
}
GAIN = (0.999, 0.99, 0.9)
NOISE_X = (1.0, 3.0, 10.0)  # times the sensor's nominal noise
TRIAL_S, HEALTHY_S = 8.0, 95.0


def cases(base_noise):
    """(sensor, kind, magnitude, label) of every fault case."""
    out = []
    for s in SENSORS:
        out += [(s, "bias", b, f"{b:g} {UNITS[s]}") for b in BIAS[s]]
        out += [(s, "drift", b, f"{b:g} {UNITS[s]}/s") for b in BIAS[s][2::2][:3]]
        out += [(s, "gain", g, f"x {g:g}") for g in GAIN]
        out += [(s, "noise", x * base_noise[s], f"{x:g} x nominal") for x in NOISE_X]
        out += [(s, "stuck", 0.0, "-"), (s, "dropout", 0.0, "-")]
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--trials", type=int, default=20, help="trials per fault case")
    ap.add_argument("--hours", type=float, default=10.0, help="healthy time for false alarms")
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--quick", action="store_true", help="1 trial per case, 0.01 h healthy")
    ap.add_argument("--out", help="also write the tables to this markdown file")
    args = ap.parse_args()
    if args.quick:
        print(run(1, 0.01, args.seed, args.out, healthy_s=20.0))
    else:
        print(run(args.trials, args.hours, args.seed, args.out))
    return 0


def run(trials, hours, seed, out_path=None, healthy_s=HEALTHY_S) -> str:
    t0 = time.perf_counter()
    sim, paper = paper_configs()
    # Both calibrated from the same 60 s of one healthy trajectory; nothing is tuned on the
    # healthy hours or the fault trials below, which evaluate them.
    monitors = [paper, calibrated_monitor(), calibrated_monitor(friction=True)]
    labels = ["paper", "calibrated", "calibrated with friction"]
    base = sim.joints[0]
    base_noise = {s: base.sensors[s].noise_std for s in SENSORS}
    rng = np.random.default_rng(seed)
    root = np.random.SeedSequence(seed)
    constraints = paper.joints[0].constraints
    columns = checks(constraints)
    reads = reads_of(paper)

    # healthy hours
    members = max(1, int(math.ceil(hours * 3600.0 / (healthy_s - 3.0))))
    joints = [random_joint(base, rng, FaultSpec()) for _ in range(members)]
    _, fa, _, counted_s = run_batch(joints, root.spawn(members), monitors, healthy_s,
                                    [math.inf] * members)
    healthy_h = members * counted_s / 3600.0
    t_healthy = time.perf_counter() - t0

    # fault cases
    all_cases = cases(base_noise)
    joints, starts, index = [], [], []
    for ci, (sensor, kind, mag, _) in enumerate(all_cases):
        for _ in range(trials):
            start = float(rng.uniform(4.0, 6.0))
            joints.append(random_joint(base, rng, FaultSpec(sensor, kind, start, mag)))
            starts.append(start)
            index.append(ci)
    first, _, _, _ = run_batch(joints, root.spawn(len(joints)), monitors, TRIAL_S, starts)
    index, starts = np.array(index), np.array(starts)

    lines = [f"Monte Carlo: {len(joints)} fault trials ({trials} per case, {TRIAL_S:g} s, "
             f"fault from 4-6 s) and {healthy_h:.2f} h of healthy operation ({members} runs), "
             f"seed {seed}; {time.perf_counter() - t0:.0f} s "
             f"(healthy part {t_healthy:.0f} s).", ""]
    lines += ["| configuration | thresholds | false alarms in the healthy hours (per "
              "constraint) | false alarms per hour |", "|---|---|---|---|"]
    for c, lab in enumerate(labels):
        th = ", ".join(f"{monitors[c].joints[0].thresholds[n]:.4g}" for n in constraints)
        per = ", ".join(f"{name} {int(fa[c, :, k].sum())}" for k, name in enumerate(constraints))
        per += f", frozen {int(fa[c, :, len(constraints):].sum())}"
        lines.append(f"| {lab} | {th} | {per} | {fa[c].sum() / healthy_h:.3g} |")
    lines += ["", "| sensor | fault | size | " + " | ".join(
        f"{lab}: detected | {lab}: time to detect median / p95 [ms]" for lab in labels) + " |",
              "|---|---|---|" + "---|---|" * len(labels)]
    smallest = {lab: {} for lab in labels}
    for ci, (sensor, kind, mag, label) in enumerate(all_cases):
        sel = index == ci
        watch = [k for k, c in enumerate(columns) if sensor in reads[c]]
        cells = []
        for c, lab in enumerate(labels):
            got = first[c][sel][:, watch]
            t_det = np.where(np.isnan(got), np.inf, got).min(axis=1, initial=np.inf)
            t_det[np.isinf(t_det)] = np.nan
            hit = np.isfinite(t_det)
            delay_ms = (t_det[hit] - starts[sel][hit]) * 1e3
            cells.append(f"{hit.sum()}/{sel.sum()}")
            cells.append(f"{np.median(delay_ms):.0f} / {np.percentile(delay_ms, 95):.0f}"
                         if hit.any() else "-")
            if kind == "bias" and hit.all() and sensor not in smallest[lab]:
                smallest[lab][sensor] = label
        lines.append(f"| {sensor} | {kind} | {label} | " + " | ".join(cells) + " |")
    lines += ["", "| sensor | " + " | ".join(f"smallest bias detected in every trial: {lab}"
                                             for lab in labels) + " |",
              "|---|" + "---|" * len(labels)]
    for s in SENSORS:
        cells = (smallest[lab].get(s, "> grid") for lab in labels)
        lines.append(f"| {s} | " + " | ".join(cells) + " |")
    text = "\n".join(lines)
    if out_path:
        with open(out_path, "w", encoding="utf-8") as f:
            f.write(text + "\n")
    return text


if __name__ == "__main__":
    sys.exit(main())
