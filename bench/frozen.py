"""
Frozen readings in the Monte Carlo (issue 13): how soon a stuck sensor, how many false alarms.

Stuck sensors are found in milliseconds; the check's false alarms are counted while moving
and at rest.

Two profiles, each with the configuration ``calibrate`` gives it, with its frozen checks and
without them (the same configuration, ``frozen.max_repeats`` 0):

* **paper**: config/paper_simulator.yaml's joints (bench/_common.py's random trajectories,
  loads and noise), the monitor calibrated on 60 s of one healthy trajectory
  (:func:`_common.calibrated_monitor`);
* **realistic**: config/realistic_simulator.yaml's joints with the node's stamp timing
  (bench/realistic.py), the recommended configuration calibrated on ``--cal-runs``
  recordings of other joints.

Evaluated on streams that never meet the calibration's: ``--trials`` stuck trials per
sensor (8 s, the fault from 4-6 s, the joint moving), the time to detect by any check that
reads the sensor; ``--hours`` of healthy moving joints and as long of healthy joints at rest
(the trajectory's amplitudes 0, at a random position and load: an encoder reads one value
there), every rise of a fault with latching off counted.

Run: .venv/bin/python bench/frozen.py [--trials 20] [--hours 2] [--quick]
"""
import argparse
import dataclasses
import math
import sys
import time

import numpy as np

from _common import (calibrated_monitor, checks, paper_configs, random_joint, reads_of,
                     run_batch, without_frozen)
from realistic import CONFIG, calibration_set, configurations, realistic_joint
from sea_diagnostics.core.signals import SENSORS
from sea_diagnostics.io.param_files import load_simulation_config
from sea_diagnostics.sim.faults import FaultSpec

TRIAL_S = 8.0
HEALTHY_S = 120.0
FLICKER = {"theta_m": 0.0015339808, "theta_l": 9.5873799e-5, "tau_sea": 0.01, "i_m": 0.005,
           "v_m": 0.01}
"""The toggling bit of a flickering stuck reading: the sensors' quanta (both profiles'), and
for the torque, which is not quantised, a twentieth of its noise."""


def at_rest(joint):
    """Return ``joint`` holding still at its trajectory's centre."""
    return dataclasses.replace(joint, trajectory=dataclasses.replace(
        joint.trajectory, amplitudes=(0.0, 0.0)))


def profile(name, base, monitor, timing, make, args, seed):
    """Return the markdown rows of one profile: stuck detection, false alarms."""
    monitors = [monitor, without_frozen(monitor)]
    columns = checks(monitor.joints[0].constraints)
    reads = reads_of(monitor)
    n_frozen = len(SENSORS)
    rng = np.random.default_rng(seed)
    root = np.random.SeedSequence(seed)
    runs = max(1, int(math.ceil(args.hours * 3600.0 / (HEALTHY_S - 3.0))))
    rows = []
    for what, shape in (("moving", lambda j: j), ("at rest", at_rest)):
        joints = [shape(make(base, rng, FaultSpec(), HEALTHY_S)) for _ in range(runs)]
        _, fa, _, counted = run_batch(joints, root.spawn(runs), monitors, HEALTHY_S,
                                      [math.inf] * runs, 5000, timing)
        hours = runs * counted / 3600.0
        frozen = int(fa[0, :, -n_frozen:].sum())
        per = ", ".join(f"{s} {int(fa[0, :, -n_frozen + k].sum())}"
                        for k, s in enumerate(SENSORS))
        rows.append(f"| {name} | healthy, {what} | {hours:.2f} h | frozen: {frozen} ({per}); "
                    f"constraints: {int(fa[0, :, :-n_frozen].sum())} with the check, "
                    f"{int(fa[1, :, :-n_frozen].sum())} without |")
    joints, starts, cases = [], [], []
    faults = [(s, kind) for kind in ("stuck", "flicker") for s in SENSORS]
    for s, kind in faults:
        for _ in range(args.trials):
            start = float(rng.uniform(4.0, 6.0))
            size = FLICKER[s] if kind == "flicker" else 0.0
            joints.append(make(base, rng, FaultSpec(s, kind, start, size), TRIAL_S))
            starts.append(start)
            cases.append(f"{s} {kind}")
    first, _, _, _ = run_batch(joints, root.spawn(len(joints)), monitors, TRIAL_S, starts,
                               1000, timing)
    starts, cases = np.array(starts), np.array(cases)
    stuck = []
    for s, kind in faults:
        sel = cases == f"{s} {kind}"
        watch = [k for k, c in enumerate(columns) if s in reads[c]]
        cells = []
        for c in range(2):
            got = first[c][sel][:, watch]
            t_det = np.where(np.isnan(got), np.inf, got).min(axis=1)
            hit = np.isfinite(t_det)
            ms = (t_det[hit] - starts[sel][hit]) * 1e3
            cells.append(f"{hit.sum()}/{sel.sum()}, {np.median(ms):.0f} / "
                         f"{np.percentile(ms, 95):.0f}" if hit.any() else f"0/{sel.sum()}, -")
        j = monitor.joints[0]
        motion = f", motion {j.frozen_motion[s]:.3g}" if j.frozen_motion[s] else ""
        tol = f", within {j.frozen_tolerance[s]:.3g}" if j.frozen_tolerance[s] else ""
        check = f"{j.frozen_max_repeats[s]}{tol}{motion}" if j.frozen_max_repeats[s] \
            else "not checked"
        what = kind if kind == "stuck" else f"flicker {FLICKER[s]:.3g}"
        stuck.append(f"| {name} | {s} {what} | {check} | {cells[0]} | {cells[1]} |")
    return rows, stuck


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--trials", type=int, default=20, help="stuck trials per sensor")
    ap.add_argument("--hours", type=float, default=2.0,
                    help="healthy time, moving and again at rest, per profile")
    ap.add_argument("--cal-runs", type=int, default=6, help="realistic calibration recordings")
    ap.add_argument("--cal-s", type=float, default=150.0, help="length of each [s]")
    ap.add_argument("--seed", type=int, default=3014)
    ap.add_argument("--quick", action="store_true", help="2 trials, 0.05 h, 2 x 30 s")
    ap.add_argument("--out", help="also write the tables to this markdown file")
    args = ap.parse_args()
    if args.quick:
        args.trials, args.hours, args.cal_runs, args.cal_s = 2, 0.05, 2, 30.0
    t0 = time.perf_counter()
    sim, paper = paper_configs()
    real = load_simulation_config(CONFIG / "realistic_simulator.yaml")
    cal_seed, paper_seed, real_seed = np.random.SeedSequence(args.seed).generate_state(3)
    recordings = calibration_set(real.joints[0], real.timing, args.cal_runs, args.cal_s,
                                 int(cal_seed))
    recommended = dict(configurations(paper, recordings))["full model, scaled (recommended)"]
    healthy, stuck = [], []
    for name, base, monitor, timing, make, seed in (
            ("paper", sim.joints[0], calibrated_monitor(), None,
             lambda b, r, f, d: random_joint(b, r, f), paper_seed),
            ("realistic", real.joints[0], recommended, real.timing, realistic_joint,
             real_seed)):
        rows, st = profile(name, base, monitor, timing, make, args, int(seed))
        healthy += rows
        stuck += st
    lines = [f"Frozen readings, seed {args.seed}: {args.trials} stuck and {args.trials} "
             f"flickering trials per sensor "
             f"({TRIAL_S:g} s, from 4-6 s), {args.hours:g} h healthy moving and {args.hours:g} h "
             f"at rest per profile (runs of {HEALTHY_S:g} s); realistic calibration on "
             f"{args.cal_runs} x {args.cal_s:g} s; {time.perf_counter() - t0:.0f} s.", "",
             "| profile | sensor stuck | frozen check | with the frozen check: detected, "
             "median / p95 [ms] | without it |", "|---|---|---|---|---|", *stuck, "",
             "| profile | healthy runs | time | false alarms (latching off) |",
             "|---|---|---|---|", *healthy]
    text = "\n".join(lines)
    print(text)
    if args.out:
        with open(args.out, "w", encoding="utf-8") as f:
            f.write(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
