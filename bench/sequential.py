"""
The CUSUM evaluation against the paper's low-pass one, on the realistic profile.

Both configurations come from one ``calibrate`` of the same healthy recordings (the full
model: ``--friction --backlash --ripple-cycles-per-rev 24``, the winding resistance tracked,
0.001 false alarms per hour per constraint, margin 0.5): the low-pass one with thresholds
scaled with the excitation (the recommended settings, bench/realistic.py), the CUSUM one with
``--evaluation cusum`` (every constraint evaluated by a CUSUM on its whitened residual; its
threshold h from the same target rate and margin, its allowance growing with the excitation
by the scaled threshold's gain) and with ``--evaluation both`` (the two side by side, a fault
when either is over: each at the target rate, so the sum of the two). The frozen-reading
checks calibrate chooses are in all three. Three seeded streams that never meet, as in
bench/realistic.py:

* **calibration**: ``--cal-runs`` recordings of ``--cal-s`` seconds;
* **healthy evaluation**: ``--hours`` of other joints, 600 s each; every rise of a fault
  with latching off is a false alarm (the measured rate each configuration runs at);
* **fault evaluation**: ``--trials`` trials per bias size and sensor, added noise of 2, 5 and
  10 times the sensor's own, and stuck sensors,
  8 s each with the fault from a random time in 4-6 s; detected when a check that reads the
  sensor raises a fault at or after its start.

Writes the tables (``--out``) and a figure of time to detect against bias size per sensor
(``--figure``).

Run: .venv/bin/python bench/sequential.py [--hours 20] [--trials 20] [--seed N] [--quick]
"""
import argparse
import dataclasses
import math
import sys
import time

import numpy as np

from _common import CONFIG, checks, reads_of
from realistic import (FULL, RATE, TRACK_S, TRIAL_S, calibration_set, fault_trials,
                       healthy_hours)
from sea_diagnostics.analysis.calibrate import CalibrationOptions, calibrate
from sea_diagnostics.app.parallel import Runner
from sea_diagnostics.core.signals import SENSORS, UNITS
from sea_diagnostics.io.param_files import load_monitor_config, load_simulation_config

BIAS = {  # per sensor: from below the CUSUM's reach to where both detect at once
    "theta_m": (0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1),
    "theta_l": (1e-5, 2e-5, 5e-5, 1e-4, 2e-4, 5e-4, 1e-3),
    "tau_sea": (0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0),
    "i_m": (0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5),
    "v_m": (0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2),
}
NOISE = {  # added noise: 2, 5 and 10 times each sensor's own (config/realistic_simulator.yaml)
    "theta_m": (4e-4, 1e-3, 2e-3),
    "theta_l": (1e-4, 2.5e-4, 5e-4),
    "tau_sea": (0.4, 1.0, 2.0),
    "i_m": (0.04, 0.1, 0.2),
    "v_m": (0.1, 0.25, 0.5),
}


def configurations(paper, recordings):
    """Return ``[(label, MonitorConfig)]``: the low-pass and the CUSUM, one calibration each."""
    tracked = dataclasses.replace(paper, joints=tuple(
        dataclasses.replace(j, resistance_tracking_s=TRACK_S) for j in paper.joints))
    out = []
    for label, extra in (("low-pass (scaled thresholds)", dict(scaled=True)),
                         ("CUSUM", dict(scaled=True, evaluation="cusum")),
                         ("both", dict(scaled=True, evaluation="both"))):
        options = CalibrationOptions(fixed=("inductance",), false_alarms_per_hour=RATE,
                                     **FULL, **extra)
        joints = tuple(r.joint for r in calibrate(recordings, tracked, options))
        out.append((label, dataclasses.replace(tracked, joints=joints)))
    return out


def describe(cfg) -> str:
    """Return a configuration's decision limits, as a table cell."""
    j = cfg.joints[0]
    if j.cusum:
        return ", ".join(f"h {p.threshold:.3g} (sigma {p.sigma:.3g}, p {len(p.whitening)})"
                         for p in j.cusum.values())
    return ", ".join(f"{j.thresholds[c]:.3g} + {j.threshold_gains[c]:.3g} x"
                     for c in j.constraints)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--hours", type=float, default=20.0, help="healthy evaluation time")
    ap.add_argument("--trials", type=int, default=20, help="trials per fault case")
    ap.add_argument("--cal-runs", type=int, default=6, help="calibration recordings")
    ap.add_argument("--cal-s", type=float, default=150.0, help="length of each [s]")
    ap.add_argument("--seed", type=int, default=5202)
    ap.add_argument("--jobs", type=int, default=None,
                    help="processes for the batches (default: one per core)")
    ap.add_argument("--quick", action="store_true",
                    help="2 calibration runs of 30 s, 0.01 h healthy, 1 trial per case")
    ap.add_argument("--out", help="also write the tables to this markdown file")
    ap.add_argument("--figure", help="write the figure of delay against size (PNG)")
    args = ap.parse_args()
    if args.quick:
        args.hours, args.trials, args.cal_runs, args.cal_s = 0.01, 1, 2, 30.0
    text, curves = run(args)
    print(text)
    if args.out:
        with open(args.out, "w", encoding="utf-8") as f:
            f.write(text + "\n")
    if args.figure:
        figure(curves, args.figure, args.seed)
    return 0


def run(args) -> tuple:
    t0 = time.perf_counter()
    sim = load_simulation_config(CONFIG / "realistic_simulator.yaml")
    paper = load_monitor_config(CONFIG / "paper_monitor.yaml")
    base, timing = sim.joints[0], sim.timing
    cal_seed, healthy_seed, fault_seed = np.random.SeedSequence(args.seed).generate_state(3)
    recordings = calibration_set(base, timing, args.cal_runs, args.cal_s, int(cal_seed))
    configs = configurations(paper, recordings)
    labels = [label for label, _ in configs]
    monitors = [cfg for _, cfg in configs]
    t_cal = time.perf_counter() - t0
    constraints = paper.joints[0].constraints
    columns = checks(constraints)
    reads = reads_of(paper)
    runner = Runner(jobs=args.jobs, progress=True)

    # batches of 5: every process has some with 10 h
    fa, peak, counted_h, members, duration = healthy_hours(
        base, timing, monitors, args.hours, int(healthy_seed), runner, 5)
    t_healthy = time.perf_counter() - t0 - t_cal

    cases = [(s, "bias", b) for s in SENSORS for b in BIAS[s]]
    cases += [(s, "noise", m) for s in SENSORS for m in NOISE[s]]
    cases += [(s, "stuck", 0.0) for s in SENSORS]
    first, index, starts = fault_trials(base, timing, monitors, cases, args.trials,
                                        int(fault_seed), runner, 100)

    lines = [f"Realistic profile, seed {args.seed}: calibration on {args.cal_runs} recordings "
             f"of {args.cal_s:g} s; evaluation on {counted_h:.1f} h of other healthy joints "
             f"({members} runs of {duration:g} s, after warm-up) and {len(index)} fault "
             f"trials ({args.trials} per case, {TRIAL_S:g} s); {time.perf_counter() - t0:.0f} s "
             f"(calibration {t_cal:.0f} s, healthy {t_healthy:.0f} s).", ""]
    bound = 3.0 / counted_h
    lines += ["| configuration | limits (spring, dynamics, electrical) | false alarms (spring, "
              "dynamics, electrical; frozen) | per hour, measured | peak / limit (healthy) |",
              "|---|---|---|---|---|"]
    for c, lab in enumerate(labels):
        per = ", ".join(str(int(x)) for x in fa[c][:len(constraints)])
        per += f"; frozen {int(fa[c][len(constraints):].sum())}"
        total = int(fa[c].sum())
        measured = f"{total / counted_h:.3g}" if total else f"0 (< {bound:.2g} at 95 %)"
        lines.append(f"| {lab} | {describe(monitors[c])} | {per} | {measured} | "
                     f"{', '.join(f'{x:.2f}' for x in peak[c][:len(constraints)])} |")
    lines += ["", "| sensor | fault | size | " + " | ".join(
        f"{lab}: detected, median / p95 [ms]" for lab in labels) + " | " + " | ".join(
        f"median, {lab} / {labels[0]}" for lab in labels[1:]) + " |",
              "|---|---|---|" + "---|" * (2 * len(labels) - 1)]
    curves = {lab: {s: [] for s in SENSORS} for lab in labels}
    every = {lab: {s: [] for s in SENSORS} for lab in labels}
    for ci, (sensor, kind, mag) in enumerate(cases):
        sel = index == ci
        watch = [k for k, c in enumerate(columns) if sensor in reads[c]]
        cells, medians = [], []
        for c, lab in enumerate(labels):
            got = first[c][sel][:, watch]
            t_det = np.where(np.isnan(got), np.inf, got).min(axis=1, initial=np.inf)
            hit = np.isfinite(t_det)
            delay_ms = (t_det[hit] - starts[sel][hit]) * 1e3
            med = float(np.median(delay_ms)) if hit.all() else math.nan
            medians.append(med)
            cell = (f"{np.median(delay_ms):.0f} / {np.percentile(delay_ms, 95):.0f}"
                    if hit.any() else "-")
            cells.append(f"{hit.sum()}/{sel.sum()}, {cell}")
            if kind == "bias":
                curves[lab][sensor].append((mag, med))
                every[lab][sensor].append((mag, bool(hit.all())))
        ratios = [f"{m / medians[0]:.2f}" if math.isfinite(m) and math.isfinite(medians[0])
                  and medians[0] > 0 else "-" for m in medians[1:]]
        size = f"{mag:g} {UNITS[sensor]}" if kind != "stuck" else "-"
        lines.append(f"| {sensor} | {kind} | {size} | " + " | ".join(cells + ratios) + " |")
    lines += ["", "| sensor | " + " | ".join(f"{lab}: smallest bias detected in every trial"
                                             for lab in labels) + " |",
              "|---|" + "---|" * len(labels)]
    for s in SENSORS:
        lines.append(f"| {s} | " + " | ".join(_smallest(every[lab][s], s) for lab in labels)
                     + " |")
    return "\n".join(lines), curves


def _smallest(rows, sensor) -> str:
    """Return the smallest size from which every larger one was detected in every trial."""
    best = "> grid"
    for mag, hit in reversed(rows):
        if not hit:
            break
        best = f"{mag:g} {UNITS[sensor]}"
    return best


def figure(curves, path, seed) -> None:
    """Median time to detect against bias size, one panel per sensor."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, len(SENSORS), figsize=(3.2 * len(SENSORS), 3.2))
    for ax, s in zip(axes, SENSORS):
        for lab, marker in zip(curves, "os^"):
            mags, med = zip(*curves[lab][s])
            ax.loglog(mags, med, marker=marker, label=lab)
        ax.set_title(s)
        ax.set_xlabel(f"bias [{UNITS[s]}]")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("median time to detect [ms]\n(missing: not every trial detected)")
    axes[0].legend(fontsize=7)
    fig.suptitle(f"Realistic profile, seed {seed}", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


if __name__ == "__main__":
    sys.exit(main())
