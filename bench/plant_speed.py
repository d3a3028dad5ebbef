"""
How much faster than real time the simulated joint runs (issue: at least 20x at 1 kHz).

Simulates one joint of config/paper_simulator.yaml (plant, sensors, a fault) for
``--seconds`` of simulated time, ``--repeats`` times, and prints the median, min and max of
simulated time over wall-clock time. Run: .venv/bin/python bench/plant_speed.py
"""
import argparse
import dataclasses
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from sea_diagnostics.io.param_files import load_node_parameters  # noqa: E402
from sea_diagnostics.sim.faults import FaultSpec  # noqa: E402
from sea_diagnostics.sim.simulation import Simulation, SimulationConfig  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0, help="simulated time per run [s]")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    cfg = SimulationConfig.from_mapping(
        load_node_parameters(ROOT / "config" / "paper_simulator.yaml", "sea_simulator"))
    joint = dataclasses.replace(cfg.joints[0], fault=FaultSpec("tau_sea", "bias", 5.0, 15.0))
    cfg = dataclasses.replace(cfg, joints=(joint,))
    chunk = int(cfg.rate_hz // 100)  # 10 ms chunks, as the simulator node steps
    factors = []
    for _ in range(args.repeats):
        sim = Simulation(cfg)
        n = int(args.seconds * cfg.rate_hz)
        t0 = time.perf_counter()
        for _ in range(n // chunk):
            sim.advance(chunk)
        wall = time.perf_counter() - t0
        factors.append(args.seconds / wall)
    print("| quantity | median | min | max |\n|---|---|---|---|\n"
          f"| real-time factor: 1 joint, sensors and a fault, {cfg.rate_hz:g} Hz samples, "
          f"{cfg.internal_rate_hz:g} Hz internal | {statistics.median(factors):.1f}x | "
          f"{min(factors):.1f}x | {max(factors):.1f}x |\n\n"
          f"{args.seconds:g} s simulated per run, {args.repeats} runs, in 10 ms chunks.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
