"""
Detection on the realistic profile, calibrated on some joints and evaluated on others.

Every joint is config/realistic_simulator.yaml (heating winding, backlash, torque ripple, a
payload picked up mid-run, torque-sensor hysteresis and drift, current-offset drift) with a
random trajectory, load, payload and its time, sensor noise (bench/_common.py), a random
initial winding temperature (0-40 K above calibration) and the node's stamp timing (jitter
+-0.3 period, bursts of 3 lost cycles at 0.1 %). Three seeded streams that never meet:

* **calibration**: ``--cal-runs`` recordings of ``--cal-s`` seconds, given to ``calibrate``
  (the library call, each recording's last half held out for the thresholds, 0.001 false
  alarms per hour per constraint);
* **healthy evaluation**: ``--hours`` of other joints, ``HEALTHY_S`` each (long enough for the
  winding to heat), every rise of a fault with latching off counts as a false alarm;
* **fault evaluation**: ``--trials`` trials per bias size and sensor, and stuck sensors,
  ``TRIAL_S`` each with the fault from a random time in 4-6 s; detected when a constraint
  that reads the sensor raises a fault at or after its start.

Configurations, every calibrated one with the winding resistance tracked (300 s):

* **paper**: config/paper_monitor.yaml as it is;
* **paper's model, scaled**: its three relations calibrated, thresholds scaled with the
  excitation (the best of issue 10's first measurement);
* **full model, fixed** and **full model, scaled** (the recommended settings): calibrated
  with ``--friction --backlash --ripple-cycles-per-rev 24`` (the plant's ripple harmonic is
  the motor's, known from its data sheet), the paper's evaluation (``abs_then_filter``);
* **full model, scaled, filter_then_abs, margin 1**: the same model with the residual
  low-passed before its magnitude is taken, which leaves noise out and a bias in, and a wider
  margin (thresholds at least 2x the held-out peak), for the smallest faults.

The recommended settings and the last configuration were chosen on a development run (10 h
of other joints, seed 99) before this benchmark ran; nothing is tuned on its evaluation
streams.

Run: .venv/bin/python bench/realistic.py [--hours 100] [--trials 20] [--quick]
"""
import argparse
import dataclasses
import math
import sys
import time

import numpy as np

from _common import CONFIG, checks, random_joint, reads_of, run_batch
from sea_diagnostics.analysis.calibrate import CalibrationOptions, calibrate
from sea_diagnostics.app.parallel import Runner
from sea_diagnostics.core.monitor import JointMonitor
from sea_diagnostics.core.signals import SENSORS, UNITS
from sea_diagnostics.io.param_files import load_monitor_config, load_simulation_config
from sea_diagnostics.io.recording import JointRecord, Recording
from sea_diagnostics.sim.faults import FaultSpec
from sea_diagnostics.sim.simulation import BatchSimulation

BIAS = {  # per sensor, from below the calibrated reach to above the paper's
    "theta_m": (0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0),
    "theta_l": (5e-5, 1e-4, 2e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2),
    "tau_sea": (0.2, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 40.0),
    "i_m": (0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0, 5.0),
    "v_m": (0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0, 2.0),
}
TRIAL_S, HEALTHY_S = 8.0, 600.0
RATE = 1e-3  # false alarms per hour per constraint asked of calibrate
TRACK_S = 300.0  # memory of the resistance tracking: the winding's thermal time constant
# The full model. The spring linear (with its play): the documented figures were measured
# before calibrate chose a characteristic (issue 15 evaluates that on this profile).
FULL = dict(friction=True, backlash=True, ripple_cycles_per_rev=24.0, spring_degree=1)


def realistic_joint(base, rng, fault, duration_s):
    """Return a random realistic joint: random_joint, a warm start and a random payload."""
    joint = random_joint(base, rng, fault)
    plant = dataclasses.replace(
        joint.plant, initial_temperature_rise_k=float(rng.uniform(0.0, 40.0)),
        payload_start_s=float(rng.uniform(0.2, 0.8) * duration_s),
        payload_inertia=float(rng.uniform(0.0, 0.4)),
        payload_gravity_torque=float(rng.uniform(0.0, 5.0)))
    return dataclasses.replace(joint, plant=plant)


def calibration_set(base, timing, runs, seconds, seed):
    """Simulate the calibration recordings: a list of (name, Recording)."""
    from _common import _retimed
    from sea_diagnostics.sim.timing import StampTiming
    rng = np.random.default_rng(seed)
    root = np.random.SeedSequence(seed)
    joints = [realistic_joint(base, rng, FaultSpec(), seconds) for _ in range(runs)]
    seeds = root.spawn(runs)
    chunks = BatchSimulation(joints, seeds).advance(int(seconds * 1000))
    out = []
    for k, (chunk, s) in enumerate(zip(chunks, seeds)):
        piece = _retimed(chunk, StampTiming(timing, 1000.0, s.spawn(1)[0]), 0)
        out.append((f"calibration-{k}", Recording({base.name: JointRecord(
            piece.t, piece.measured)})))
    return out


def configurations(paper, recordings):
    """Return the labelled monitor configurations, all calibrated from ``recordings``."""
    tracked = dataclasses.replace(paper, joints=tuple(
        dataclasses.replace(j, resistance_tracking_s=TRACK_S) for j in paper.joints))
    signed = dataclasses.replace(tracked, settings=dataclasses.replace(
        tracked.settings, filter_mode="filter_then_abs"))
    out = [("paper", paper)]
    for label, prior, extra in (
            ("paper's model, scaled", tracked, dict(scaled=True)),
            ("full model, fixed", tracked, dict(FULL, scaled=False)),
            ("full model, scaled (recommended)", tracked, dict(FULL, scaled=True)),
            ("full model, scaled, filter_then_abs, margin 1", signed,
             dict(FULL, scaled=True, margin=1.0))):
        options = CalibrationOptions(fixed=("inductance",), false_alarms_per_hour=RATE,
                                     **extra)
        joints = tuple(r.joint for r in calibrate(recordings, prior, options))
        out.append((label, dataclasses.replace(prior, joints=joints)))
    return out


def healthy_hours(base, timing, monitors, hours, seed, runner, batch) -> tuple:
    """
    Run ``hours`` of healthy realistic joints through ``monitors`` (latching off).

    Runs of :data:`HEALTHY_S` (or shorter, for less time), enough that the time counted after
    warm-up is at least ``hours``, in batches of ``batch`` joints (memory stays bounded) on
    ``runner``'s processes; the joints and seeds are drawn here in order, so the results do
    not depend on the processes.

    Returns
    -------
    fa, peak : ndarray, shape (configs, checks)
        False alarms, and the largest filtered residual over its limit.
    counted_h : float
        Time counted after warm-up [h].
    members : int
    duration : float
        Length of each run [s].

    """
    rng = np.random.default_rng(seed)
    root = np.random.SeedSequence(seed)
    duration = min(HEALTHY_S, hours * 3600.0)
    warmup = max(ch.warmup_s for cfg in monitors
                 for ch in JointMonitor(cfg.joints[0], cfg.settings).channels.values())
    members = max(1, int(math.ceil(hours * 3600.0 / max(duration - warmup, 1.0))))
    sizes = [min(batch, members - start) for start in range(0, members, batch)]
    batches = [[realistic_joint(base, rng, FaultSpec(), duration) for _ in range(size)]
               for size in sizes]
    seeds = [root.spawn(size) for size in sizes]
    done = runner.map(run_batch, batches, seeds, [monitors] * len(sizes), [duration] * len(sizes),
                      [[math.inf] * size for size in sizes], [5000] * len(sizes),
                      [timing] * len(sizes), label="healthy batches")
    fa = sum(early.sum(axis=1) for _, early, _, _ in done)
    peak = np.max([pk.max(axis=1) for _, _, pk, _ in done], axis=0)
    counted_h = sum(size * counted_s / 3600.0 for size, (*_, counted_s) in zip(sizes, done))
    return fa, peak, counted_h, members, duration


def fault_trials(base, timing, monitors, cases, trials, seed, runner, batch) -> tuple:
    """
    Run ``trials`` realistic joints per case ``(sensor, kind, magnitude)`` through ``monitors``.

    Each trial is :data:`TRIAL_S` long with the fault from a random time in 4-6 s; the joints
    and seeds are drawn here in order, and run in tasks of ``batch`` joints on ``runner``.

    Returns
    -------
    first : ndarray, shape (configs, trials in all, checks)
        First fault stamp at or after the fault's start [s] (:func:`_common.run_batch`).
    index : ndarray of int
        The case of each trial.
    starts : ndarray
        The fault's start of each trial [s].

    """
    rng = np.random.default_rng(seed)
    root = np.random.SeedSequence(seed)
    joints, starts, index = [], [], []
    for ci, (sensor, kind, mag) in enumerate(cases):
        for _ in range(trials):
            t_f = float(rng.uniform(4.0, 6.0))
            joints.append(realistic_joint(base, rng, FaultSpec(sensor, kind, t_f, mag),
                                          TRIAL_S))
            starts.append(t_f)
            index.append(ci)
    seeds = root.spawn(len(joints))
    parts = [slice(k, min(len(joints), k + batch)) for k in range(0, len(joints), batch)]
    done = runner.map(run_batch, [joints[p] for p in parts], [seeds[p] for p in parts],
                      [monitors] * len(parts), [TRIAL_S] * len(parts),
                      [starts[p] for p in parts], [1000] * len(parts),
                      [timing] * len(parts), label="fault trials")
    first = np.concatenate([f for f, _, _, _ in done], axis=1)
    return first, np.array(index), np.array(starts)


def describe(cfg) -> str:
    """Return a configuration's thresholds, as a table cell."""
    j = cfg.joints[0]
    gain = {c: f" + {g:.3g} x" if g else "" for c, g in j.threshold_gains.items()}
    return ", ".join(f"{j.thresholds[c]:.3g}{gain[c]}" for c in j.constraints)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--hours", type=float, default=100.0, help="healthy evaluation time")
    ap.add_argument("--trials", type=int, default=20, help="trials per fault case")
    ap.add_argument("--cal-runs", type=int, default=6, help="calibration recordings")
    ap.add_argument("--cal-s", type=float, default=150.0, help="length of each [s]")
    ap.add_argument("--seed", type=int, default=2027)
    ap.add_argument("--jobs", type=int, default=None,
                    help="processes for the batches (default: one per core)")
    ap.add_argument("--quick", action="store_true",
                    help="2 calibration runs of 30 s, 0.01 h healthy, 1 trial per case")
    ap.add_argument("--out", help="also write the tables to this markdown file")
    args = ap.parse_args()
    if args.quick:
        args.hours, args.trials, args.cal_runs, args.cal_s = 0.01, 1, 2, 30.0
    text = run(args)
    print(text)
    if args.out:
        with open(args.out, "w", encoding="utf-8") as f:
            f.write(text + "\n")
    return 0


def run(args) -> str:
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
    fa, peak, counted_h, members, duration = healthy_hours(
        base, timing, monitors, args.hours, int(healthy_seed), runner, 100)
    t_healthy = time.perf_counter() - t0 - t_cal

    # fault trials
    cases = [(s, "bias", b, f"{b:g} {UNITS[s]}") for s in SENSORS for b in BIAS[s]]
    cases += [(s, "stuck", 0.0, "-") for s in SENSORS]
    n_trials = len(cases) * args.trials
    first, index, starts = fault_trials(base, timing, monitors, [c[:3] for c in cases],
                                        args.trials, int(fault_seed), runner,
                                        (n_trials + 1) // 2)

    lines = [f"Realistic profile, seed {args.seed}: calibration on {args.cal_runs} recordings "
             f"of {args.cal_s:g} s; evaluation on {counted_h:.1f} h of other healthy joints "
             f"({members} runs of {duration:g} s, after warm-up) and {n_trials} fault "
             f"trials ({args.trials} per case, {TRIAL_S:g} s); {time.perf_counter() - t0:.0f} s "
             f"(calibration {t_cal:.0f} s, healthy {t_healthy:.0f} s).", ""]
    bound = 3.0 / counted_h  # 95 % upper bound of a rate when 0 events were seen
    lines += ["| configuration | thresholds (spring N·m, dynamics N·m, electrical V; "
              "+ gain x excitation) | false alarms (spring, dynamics, electrical; frozen) | "
              "per hour, measured | per hour, promised | peak e / threshold (healthy) |",
              "|---|---|---|---|---|---|"]
    for c, lab in enumerate(labels):
        per = ", ".join(str(int(x)) for x in fa[c][:len(constraints)])
        per += f"; frozen {int(fa[c][len(constraints):].sum())}"
        total = int(fa[c].sum())
        measured = (f"{total / counted_h:.3g}" if total else f"0 (< {bound:.2g} at 95 %)")
        promised = "-" if lab == "paper" else f"{RATE * len(constraints):g}"
        lines.append(f"| {lab} | {describe(monitors[c])} | {per} | {measured} | {promised} | "
                     f"{', '.join(f'{x:.2f}' for x in peak[c][:len(constraints)])} |")
    lines += ["", "| sensor | fault | size | " + " | ".join(
        f"{lab}: detected, median / p95 [ms]" for lab in labels) + " |",
              "|---|---|---|" + "---|" * len(labels)]
    full = {lab: {} for lab in labels}  # sensor -> [(size, detected in every trial)]
    for ci, (sensor, kind, mag, label) in enumerate(cases):
        sel = index == ci
        watch = [k for k, c in enumerate(columns) if sensor in reads[c]]
        cells = []
        for c, lab in enumerate(labels):
            got = first[c][sel][:, watch]
            t_det = np.where(np.isnan(got), np.inf, got).min(axis=1, initial=np.inf)
            hit = np.isfinite(t_det)
            delay_ms = (t_det[hit] - starts[sel][hit]) * 1e3
            timing_cell = (f"{np.median(delay_ms):.0f} / {np.percentile(delay_ms, 95):.0f}"
                           if hit.any() else "-")
            cells.append(f"{hit.sum()}/{sel.sum()}, {timing_cell}")
            if kind == "bias":
                full[lab].setdefault(sensor, []).append((label, bool(hit.all())))
        lines.append(f"| {sensor} | {kind} | {label} | " + " | ".join(cells) + " |")
    smallest = {lab: {s: _smallest(rows) for s, rows in full[lab].items()} for lab in labels}
    lines += ["", "| sensor | " + " | ".join(f"smallest bias detected in every trial: {lab}"
                                             for lab in labels) + " |",
              "|---|" + "---|" * len(labels)]
    for s in SENSORS:
        lines.append(f"| {s} | " + " | ".join(smallest[lab].get(s, "> grid")
                                              for lab in labels) + " |")
    return "\n".join(lines)


def _smallest(rows) -> str:
    """Return the smallest size from which every larger one was detected in every trial."""
    best = "> grid"
    for label, every in reversed(rows):
        if not every:
            break
        best = label
    return best


if __name__ == "__main__":
    sys.exit(main())
