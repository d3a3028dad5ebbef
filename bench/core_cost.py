"""
Cost of the numeric core: microseconds per 7-joint frame streaming, samples per second batch.

Seven simulated joints (config/paper_simulator.yaml, seeds from one sequence, 20 s) are
monitored with the paper's parameters:

* streaming: ``JointMonitor.step`` for each joint, frame by frame, as the node calls it;
* batch: ``JointMonitor.process`` over each joint's whole record, as ``analyze`` calls it.

Each is timed ``--repeats`` times on fresh monitors; the median is reported.
Run: .venv/bin/python bench/core_cost.py [--quick]
"""
import argparse
import statistics
import sys
import time

import numpy as np

from _common import paper_configs
from sea_diagnostics.core.monitor import JointMonitor
from sea_diagnostics.sim.simulation import BatchSimulation

JOINTS = 7


def run(seconds=20.0, repeats=5) -> str:
    sim, monitor = paper_configs()
    joint, settings = monitor.joints[0], monitor.settings
    chunks = BatchSimulation([sim.joints[0]] * JOINTS,
                             np.random.SeedSequence(7).spawn(JOINTS)).advance(
        int(round(seconds * 1000)))
    n = chunks[0].t.size
    frames = [[{k: float(v[i]) for k, v in c.measured.items()} for c in chunks]
              for i in range(n)]
    t = chunks[0].t.tolist()
    stream, batch = [], []
    for _ in range(repeats):
        monitors = [JointMonitor(joint, settings) for _ in range(JOINTS)]
        t0 = time.perf_counter()
        for i, frame in enumerate(frames):
            for jm, values in zip(monitors, frame):
                jm.step(t[i], values)
        stream.append((time.perf_counter() - t0) / n * 1e6)
        monitors = [JointMonitor(joint, settings) for _ in range(JOINTS)]
        t0 = time.perf_counter()
        for jm, c in zip(monitors, chunks):
            jm.process(c.t, c.measured)
        batch.append(JOINTS * n / (time.perf_counter() - t0))
    return "\n".join([
        "| quantity | median | min | max |", "|---|---|---|---|",
        f"| streaming: one 7-joint frame through `JointMonitor.step` [µs] | "
        f"{statistics.median(stream):.0f} | {min(stream):.0f} | {max(stream):.0f} |",
        f"| batch: `JointMonitor.process` [joint-samples per s] | "
        f"{statistics.median(batch):,.0f} | {min(batch):,.0f} | {max(batch):,.0f} |",
    ]) + f"\n\n{JOINTS} joints x {seconds:g} s at 1 kHz, 3 constraints each, {repeats} runs."


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 s, 2 runs")
    args = ap.parse_args()
    print(run(2.0, 2) if args.quick else run())
    return 0


if __name__ == "__main__":
    sys.exit(main())
