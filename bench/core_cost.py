"""
Cost of the numeric core: microseconds per frame streaming, samples per second batch.

Simulated joints (config/paper_simulator.yaml, seeds from one sequence, 20 s) are monitored
with the paper's parameters, for each number of joints asked (``--joints``, default 1, 7, 14,
28):

* streaming, frame by frame: all joints in one ``MonitorBank.step`` (the node's path for the
  joints of a group), ``JointMonitor.step`` for each joint with the compiled step
  (core/kernel.py; numba), and ``JointMonitor.step`` with the Python objects taking every
  sample (``SEA_DIAGNOSTICS_JIT=0`` gives the same); the frames of the first 2 s are not
  timed (the clocks acquiring, the filters warming up);
* batch: ``JointMonitor.process`` over each joint's whole record, as ``analyze`` calls it.

Each is timed ``--repeats`` times on fresh monitors, the two streaming paths alternated; the
median is reported.
Run: .venv/bin/python bench/core_cost.py [--quick] [--seconds 20] [--repeats 5] [--joints 1,7]
"""
import argparse
import dataclasses
import statistics
import sys
import time

import numpy as np

from _common import calibrated_monitor, paper_configs
from sea_diagnostics.core import kernel
from sea_diagnostics.core.bank import MonitorBank
from sea_diagnostics.core.monitor import JointMonitor
from sea_diagnostics.sim.simulation import BatchSimulation

SKIP_S = 2.0


def _stream(joint, settings, frames, t, mode: str) -> float:
    """Microseconds per frame, ``mode`` one of "columns", "bank", "compiled", "objects"."""
    monitors = [JointMonitor(joint, settings) for _ in frames[0]]
    if mode == "objects":
        for jm in monitors:
            jm._packed = None
    else:
        kernel.prepare(monitors[0])
    if mode == "columns":  # the readings by signal, one value per joint, as a group joins them
        bank = MonitorBank(monitors)
        slots = list(range(len(monitors)))
        columns = [{s: [v[s] for v in frame] for s in frame[0]} for frame in frames]

        def one(i):
            bank.step_frame(t[i], columns[i], slots, True)
    elif mode == "bank":
        bank = MonitorBank(monitors)

        def one(i):
            bank.step(t[i], frames[i])
    else:
        def one(i):
            for jm, values in zip(monitors, frames[i]):
                jm.step(t[i], values)
    skip = int(SKIP_S * 1000)
    for i in range(skip):
        one(i)
    t0 = time.perf_counter()
    for i in range(skip, len(frames)):
        one(i)
    return (time.perf_counter() - t0) / (len(frames) - skip) * 1e6


def simulated_frames(sim, n_joints: int, seconds: float) -> tuple:
    """
    Return ``n_joints`` simulated joints at 1 kHz: their records, frames and stamps.

    Frames: per sample, per joint its readings (signal -> value). Seeds from one sequence.
    """
    chunks = BatchSimulation([sim.joints[0]] * n_joints,
                             np.random.SeedSequence(7).spawn(n_joints)).advance(
        int(round(seconds * 1000)))
    frames = [[{k: float(v[i]) for k, v in c.measured.items()} for c in chunks]
              for i in range(chunks[0].t.size)]
    return chunks, frames, chunks[0].t.tolist()


def frame_cost(n_joints: int, seconds: float = 10.0) -> float:
    """Return µs per frame of one ``MonitorBank.step_frame`` for the paper's joints."""
    sim, monitor = paper_configs()
    _, frames, t = simulated_frames(sim, n_joints, seconds)
    return _stream(monitor.joints[0], monitor.settings, frames, t, "columns")


FROZEN = dict(frozen_max_repeats_theta_m=5, frozen_max_repeats_theta_l=5,
              frozen_max_repeats_tau_sea=2, frozen_max_repeats_i_m=9,
              frozen_max_repeats_v_m=8, frozen_motion_theta_m=0.034,
              frozen_motion_theta_l=5.5e-4)
"""Frozen checks of every sensor, as calibrate chooses them on 60 s of the paper's joint."""


def run(joints=(1, 7, 14, 28), seconds=20.0, repeats=5, frozen=False,
        evaluation=None) -> str:
    sim, monitor = paper_configs()
    if evaluation:  # the calibrated monitor, so that a CUSUM sees residuals it was fitted to
        monitor = calibrated_monitor(evaluation=evaluation)
    joint, settings = monitor.joints[0], monitor.settings
    if frozen:
        joint = dataclasses.replace(joint, **FROZEN)
    rows = ["| joints | streaming, one `MonitorBank.step_frame` (readings by signal): µs per "
            "frame | per joint-sample | "
            "streaming, one `MonitorBank.step`: µs per frame | per joint-sample | "
            "streaming, `JointMonitor.step` compiled: µs per frame | per joint-sample | "
            "streaming, Python objects: µs per frame | per joint-sample | "
            "batch: joint-samples per s |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for n_joints in joints:
        chunks, frames, t = simulated_frames(sim, n_joints, seconds)
        n = len(t)
        by_column, banked, fast, slow, batch = [], [], [], [], []
        for _ in range(repeats):
            if kernel.available():
                by_column.append(_stream(joint, settings, frames, t, "columns"))
                banked.append(_stream(joint, settings, frames, t, "bank"))
                fast.append(_stream(joint, settings, frames, t, "compiled"))
            slow.append(_stream(joint, settings, frames, t, "objects"))
            monitors = [JointMonitor(joint, settings) for _ in range(n_joints)]
            t0 = time.perf_counter()
            for jm, c in zip(monitors, chunks):
                jm.process(c.t, c.measured)
            batch.append(n_joints * n / (time.perf_counter() - t0))
        cells = []
        for runs in (by_column, banked, fast, slow):
            m = statistics.median(runs) if runs else float("nan")
            cells.append(f"{m:.1f} ({min(runs, default=m):.1f}-{max(runs, default=m):.1f}) | "
                         f"{m / n_joints:.2f}")
        rows.append(f"| {n_joints} | {' | '.join(cells)} | {statistics.median(batch):,.0f} |")
    which = f"calibrated, evaluation {evaluation}" if evaluation else "the paper configuration"
    return "\n".join(rows) + (f"\n\n{seconds:g} s at 1 kHz per run (the first {SKIP_S:g} s "
                              f"not timed), 3 constraints each, isolation on, frozen checks "
                              f"{'on (every sensor)' if frozen else 'off'}, "
                              f"{which}, "
                              f"median (min-max) of {repeats} runs.")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="6 s, 2 runs")
    ap.add_argument("--seconds", type=float, help="simulated time per run [s] (default 20)")
    ap.add_argument("--repeats", type=int, help="runs per row (default 5)")
    ap.add_argument("--joints", default="1,7,14,28", help="numbers of joints, comma separated")
    ap.add_argument("--frozen", action="store_true",
                    help="with every sensor's frozen-reading check (as calibrate sets them)")
    ap.add_argument("--evaluation", choices=("lowpass", "cusum", "both"),
                    help="the calibrated monitor (bench/_common.py), every constraint "
                         "evaluated so, instead of the paper's configuration")
    args = ap.parse_args()
    joints = tuple(int(x) for x in args.joints.split(","))
    seconds = args.seconds or (6.0 if args.quick else 20.0)
    repeats = args.repeats or (2 if args.quick else 5)
    if seconds <= SKIP_S or repeats < 1:
        ap.error(f"--seconds must be > {SKIP_S:g} (the untimed start) and --repeats >= 1, "
                 f"got {seconds:g} and {repeats}")
    print(run(joints, seconds, repeats, args.frozen, args.evaluation))
    return 0


if __name__ == "__main__":
    sys.exit(main())
