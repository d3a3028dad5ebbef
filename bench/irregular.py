"""
Irregularly sampled logs against regular ones (issue 15, part 2): calibration and answers.

The paper's plant is simulated at 10 kHz and every run is logged twice: every tenth sample
(a 1 kHz driver) and at the times of an irregular logger (``sim.timing.irregular_stamps``:
about 550 Hz, intervals 0.7-16 ms, a 200 ms pause every 20 s on average), each reading at
its own stamp; ``calibrate`` and ``analyze`` resample the irregular one onto 1 kHz.

- Calibration set: one healthy run of 120 s (seed ``--seed``), calibrated from each log
  (``--fix inductance``). Reported: each parameter with its 95 % interval, whether the two
  agree within their intervals combined, and the thresholds.
- Evaluation set (seeds from ``--seed`` + 100, random trajectories, loads and noise, never
  seen by the calibration): ``--runs`` healthy runs of 120 s, each log analysed with its own
  calibration (runs with a false alarm, per constraint, and the largest peak / threshold);
  and ``--trials`` runs per size of a ``tau_sea`` bias from 6-8 s in a 12 s run (detected
  within 2 s in every trial, and the detection delays of the two logs compared).

Both with the paper's ``filter.mode`` ``abs_then_filter`` (``LPF{|r|}``) and with
``filter_then_abs`` (``|LPF{r}|``): the interpolation's errors are zero-mean and fast, which
the second filters out and the first rectifies.

Run: .venv/bin/python bench/irregular.py [--runs 8] [--trials 4] [--seed 6301]
"""
import argparse
import dataclasses
import math
import sys
import time

import numpy as np

from _common import paper_configs, random_joint
import sea_diagnostics as sd
from sea_diagnostics.analysis.analyze import analyze
from sea_diagnostics.analysis.calibrate import CalibrationOptions, calibrate, \
    calibrated_parameters
from sea_diagnostics.core.params import MonitorConfig
from sea_diagnostics.io.param_files import load_node_parameters
from sea_diagnostics.io.recording import JointRecord, Recording
from sea_diagnostics.sim.faults import FaultSpec
from sea_diagnostics.sim.simulation import BatchSimulation
from sea_diagnostics.sim.timing import irregular_picks

FINE = 10
SIZES = (0.5, 1.0, 2.0, 3.0)  # tau_sea bias [N·m]
LOGS = ("regular", "irregular")
MODES = ("abs_then_filter", "filter_then_abs")  # the paper's, and the signed filter's


def logged(joints, seed: int, duration_s: float) -> list:
    """Return [(regular, irregular) Recording] of each joint, simulated at 10 kHz."""
    root = np.random.SeedSequence(seed)
    sim = BatchSimulation(joints, root.spawn(len(joints)), 1000.0 * FINE, 1000.0 * FINE)
    chunks = sim.advance(int(round(duration_s * 1000.0 * FINE)))
    rng = np.random.default_rng(seed)
    out = []
    for c in chunks:
        picks = irregular_picks(c.t.size, 1000.0 * FINE, rng)
        out.append(tuple(Recording({"sea_joint": JointRecord(
            1000.0 + c.t[i], {k: v[i] for k, v in c.measured.items()})})
            for i in (slice(None, None, FINE), picks)))
    return out


def compare(mode: str, cal, healthy, trials, starts, chosen, sizes) -> list:
    """Return the three tables for the monitor's ``filter.mode`` ``mode``."""
    sim, base_monitor = paper_configs()
    base_monitor = dataclasses.replace(base_monitor, settings=dataclasses.replace(
        base_monitor.settings, filter_mode=mode))
    flat = dict(load_node_parameters(sd.config_dir() / "paper_monitor.yaml", "sea_monitor"),
                **{"filter.mode": mode})
    options = CalibrationOptions(fixed=("inductance",))
    results, monitors = {}, {}
    for name, rec in zip(LOGS, cal):
        (results[name],) = calibrate([(name, rec)], base_monitor, options)
        monitors[name] = MonitorConfig.from_mapping(calibrated_parameters(flat,
                                                                          [results[name]]))
    lines = [f"`filter.mode` {mode}:", "",
             "| parameter | regular log | irregular log | within the intervals combined |",
             "|---|---|---|---|"]
    est = {n: {p: e for f in r.fits.values() for p, e in f.estimates.items() if not e.fixed}
           for n, r in results.items()}
    for p, reg in est["regular"].items():
        irr = est["irregular"][p]
        ok = abs(irr.value - reg.value) <= math.hypot(irr.ci95, reg.ci95)
        lines.append(f"| {p} | {reg.value:.6g} ± {reg.ci95:.2g} | {irr.value:.6g} ± "
                     f"{irr.ci95:.2g} ({irr.ci95 / reg.ci95:.2f}x) | {'yes' if ok else 'NO'} |")
    constraints = list(monitors["regular"].joints[0].thresholds)
    lines += ["", "| constraint | threshold, regular | threshold, irregular | runs with a false "
                  "alarm, regular / irregular | largest peak / threshold, regular / irregular |",
              "|---|---|---|---|---|"]
    alarms = {n: {c: [] for c in constraints} for n in LOGS}
    peak = {n: {c: 0.0 for c in constraints} for n in LOGS}
    for pair in healthy:
        for name, rec in zip(LOGS, pair):
            reports, _ = analyze(rec, monitors[name])
            for r in reports:
                if r.fault:
                    alarms[name][r.constraint].append(r.detection_s - 1000.0)
                peak[name][r.constraint] = max(peak[name][r.constraint], r.peak_ratio)
    for c in constraints:
        th = [monitors[n].joints[0].thresholds[c] for n in LOGS]
        at = [f"{len(alarms[n][c])}"
              + (f" (at {', '.join(f'{x:.2f}' for x in alarms[n][c])} s)" if alarms[n][c] else "")
              for n in LOGS]
        lines.append(f"| {c} | {th[0]:.4g} | {th[1]:.4g} | {at[0]} / {at[1]} of {len(healthy)} "
                     f"| {peak['regular'][c]:.2f} / {peak['irregular'][c]:.2f} |")
    delay = {n: {c: [] for c in ("torsional_spring", "joint_dynamics")} for n in LOGS}
    for pair, start in zip(trials, starts):
        for name, rec in zip(LOGS, pair):
            reports, _ = analyze(rec, monitors[name])
            for r in reports:
                if r.constraint in delay[name]:
                    d = r.detection_s - 1000.0 - start
                    delay[name][r.constraint].append(d if 0.0 <= d <= 2.0 else math.nan)
    lines += ["", "| constraint | `tau_sea` bias [N·m] | detected, regular / irregular | "
                  "median delay, regular / irregular [ms] | largest difference [ms] |",
              "|---|---|---|---|---|"]
    sizes_of = np.array(chosen)
    for c in ("torsional_spring", "joint_dynamics"):
        reg, irr = (np.array(delay[n][c]) for n in LOGS)
        for s in sizes:
            m = sizes_of == s
            both = m & np.isfinite(reg) & np.isfinite(irr)
            diff = f"{np.abs(irr[both] - reg[both]).max() * 1e3:.0f}" if both.any() else "-"
            med = [f"{np.nanmedian(x[m]) * 1e3:.0f}" if np.isfinite(x[m]).any() else "-"
                   for x in (reg, irr)]
            lines.append(f"| {c} | {s:g} | {np.isfinite(reg[m]).sum()} / "
                         f"{np.isfinite(irr[m]).sum()} of {m.sum()} | {med[0]} / {med[1]} | "
                         f"{diff} |")
    return lines + [""]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--runs", type=int, default=8, help="healthy evaluation runs of 120 s")
    ap.add_argument("--trials", type=int, default=4, help="fault trials per bias size")
    ap.add_argument("--seed", type=int, default=6301, help="the calibration run's seed")
    ap.add_argument("--quick", action="store_true",
                    help="30 s runs, one healthy, one trial of 2 N·m (checks the harness)")
    args = ap.parse_args()
    run_s = 30.0 if args.quick else 120.0
    sizes = (2.0,) if args.quick else SIZES
    if args.quick:
        args.runs, args.trials = 1, 1
    t0 = time.perf_counter()
    sim, _ = paper_configs()
    base = sim.joints[0]
    (cal,) = logged([base], args.seed, run_s)
    rng = np.random.default_rng(args.seed + 100)
    healthy = logged([random_joint(base, rng, FaultSpec()) for _ in range(args.runs)],
                     args.seed + 100, run_s)
    joints, starts, chosen = [], [], []
    for size in sizes:
        for _ in range(args.trials):
            start = float(rng.uniform(6.0, 8.0))
            joints.append(random_joint(base, rng, FaultSpec("tau_sea", "bias", start, size)))
            starts.append(start)
            chosen.append(size)
    trials = logged(joints, args.seed + 200, 12.0)
    lines = []
    for mode in MODES:
        lines += compare(mode, cal, healthy, trials, starts, chosen, sizes)
    lines += [f"Calibration set: one {run_s:g} s run (seed {args.seed}); evaluation set: "
              f"{args.runs} healthy runs of {run_s:g} s and {args.trials} trials per size "
              f"(seeds from {args.seed + 100}); {time.perf_counter() - t0:.0f} s."]
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
