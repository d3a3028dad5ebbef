"""What calibration buys on the paper's plant (issue 4): stiffness, smallest bias, false alarms.

1. ``sea-diagnostics record`` writes 60 s of healthy simulated data (config/paper_simulator.yaml,
   seed 1, K1 = 100 N·m/deg while the paper's model says K_eq = 80 N·m/deg), and
   ``sea-diagnostics calibrate`` fits the monitor to it (``--fix inductance``: 60 s of slow
   motion cannot identify L, and calibrate says so).
2. The smallest tau_sea bias that the torsional constraint detects, by bisection over the size
   of a bias from 5 s to 10 s in the paper's scenario, with the paper's monitor parameters and
   with the calibrated ones, for either sign.
3. False alarms of every constraint over ``--hours`` of fresh healthy simulation: runs of
   ``--run-s`` seconds, each with its own seed and a random trajectory (centre, amplitudes,
   frequencies and phases drawn around the paper's), latching off, counting each rise of a
   fault. Run: .venv/bin/python bench/calibration_payoff.py [--quick]
"""
import argparse
import dataclasses
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from sea_diagnostics.cli import main as cli  # noqa: E402
from sea_diagnostics.config import load_node_parameters  # noqa: E402
from sea_diagnostics.faults import FaultSpec  # noqa: E402
from sea_diagnostics.params import MonitorConfig  # noqa: E402
from sea_diagnostics.scenarios import Scenario, run_scenario  # noqa: E402
from sea_diagnostics.simulation import SimulationConfig  # noqa: E402

CONFIG = ROOT / "config"
TRUE = {"k_eq": ("k1", "N·m/rad"), "gear_ratio": ("gear_ratio", "")}


def smallest_bias(sim, monitor, sign, constraint="torsional_spring", start_s=5.0,
                  duration_s=10.0, high=40.0, tol=0.01):
    """Smallest |bias| [N·m] of sign ``sign`` on tau_sea that ``constraint`` detects."""
    def detected(size):
        fault = FaultSpec("tau_sea", "bias", start_s, sign * size)
        res = run_scenario(Scenario("bias", fault), sim, monitor, duration_s)
        return res.summary[constraint].detected
    lo = 0.0
    if not detected(high):
        return math.inf
    while high - lo > tol * high:
        mid = 0.5 * (lo + high)
        lo, high = (lo, mid) if detected(mid) else (mid, high)
    return high


def random_trajectory(base, rng):
    """The paper's trajectory with its centre, amplitudes, frequencies and phases redrawn."""
    return dataclasses.replace(
        base, center=float(rng.uniform(0.6, 1.0)),
        amplitudes=(float(rng.uniform(0.3, 0.6)), float(rng.uniform(0.05, 0.15))),
        frequencies_hz=(float(rng.uniform(0.15, 0.35)), float(rng.uniform(0.5, 0.8))),
        phases=tuple(float(p) for p in rng.uniform(0.0, 2.0 * math.pi, 2)))


def false_alarms(sim, monitor, hours, run_s, seed=2026):
    """Rises of a fault per constraint over ``hours`` of healthy runs; latching off."""
    monitor = dataclasses.replace(monitor, settings=dataclasses.replace(
        monitor.settings, latch_faults=False))
    rng = np.random.default_rng(seed)
    runs = max(1, int(math.ceil(hours * 3600.0 / run_s)))
    counts = {c: 0 for c in monitor.joints[0].constraints}
    peaks = {c: 0.0 for c in counts}
    for k in range(runs):
        joint = dataclasses.replace(sim.joints[0],
                                    trajectory=random_trajectory(sim.joints[0].trajectory, rng))
        cfg = dataclasses.replace(sim, joints=(joint,), seed=int(rng.integers(1 << 31)))
        res = run_scenario(Scenario("healthy", FaultSpec()), cfg, monitor, run_s,
                           chunk_size=60_000)
        for c, out in res.outputs.items():
            f = out.fault.astype(np.int8)
            counts[c] += int(np.count_nonzero(np.diff(f) == 1) + f[0])
            peaks[c] = max(peaks[c], res.summary[c].peak / res.summary[c].threshold)
    return runs * run_s / 3600.0, counts, peaks


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=1.0, help="healthy time for false alarms")
    ap.add_argument("--run-s", type=float, default=600.0, help="length of each healthy run [s]")
    ap.add_argument("--margin", type=float, default=None,
                    help="calibrate's --margin (default: calibrate's default)")
    ap.add_argument("--quick", action="store_true", help="2 runs of 30 s, for the tests")
    args = ap.parse_args()
    if args.quick:
        args.hours, args.run_s = 60.0 / 3600.0, 30.0
    t0 = time.perf_counter()
    sim = SimulationConfig.from_mapping(
        load_node_parameters(CONFIG / "paper_simulator.yaml", "sea_simulator"))
    paper = MonitorConfig.from_mapping(
        load_node_parameters(CONFIG / "paper_monitor.yaml", "sea_monitor"))
    with tempfile.TemporaryDirectory() as tmp:
        rec, out = Path(tmp) / "healthy.mcap", Path(tmp) / "joints.yaml"
        if cli(["record", str(rec), "--duration-s", "60", "--seed", "1"]) != 0:
            return 1
        margin = [] if args.margin is None else ["--margin", str(args.margin)]
        if cli(["calibrate", str(rec), "--out", str(out), "--fix", "inductance", *margin]) != 0:
            return 1
        calibrated = MonitorConfig.from_mapping(load_node_parameters(out, "sea_monitor"))
    plant = sim.joints[0].plant
    j0, j1 = paper.joints[0], calibrated.joints[0]
    print("\n## Calibration payoff (bench/calibration_payoff.py)\n")
    print("| quantity | true (plant) | paper's model | calibrated |")
    print("|---|---|---|---|")
    print(f"| torsional stiffness K_eq [N·m/rad] | {plant.k1:.2f} | {j0.k_eq:.2f} | "
          f"{j1.k_eq:.2f} ({(j1.k_eq / plant.k1 - 1) * 100:+.3f} %) |")
    print(f"| gear ratio G_r | {plant.gear_ratio:g} | {j0.gear_ratio:g} | "
          f"{j1.gear_ratio:.5f} |")
    for c in j1.constraints:
        print(f"| threshold {c} | - | {j0.thresholds[c]:g} | {j1.thresholds[c]:g} |")
    for sign, label in ((1.0, "+"), (-1.0, "-")):
        b0 = smallest_bias(sim, paper, sign)
        b1 = smallest_bias(sim, calibrated, sign)
        print(f"| smallest tau_sea bias ({label}) the torsional constraint detects [N·m] | - | "
              f"{b0:.3g} | {b1:.3g} ({b0 / b1:.1f}x smaller) |")
    hours, counts, peaks = false_alarms(sim, calibrated, args.hours, args.run_s)
    _, counts0, peaks0 = false_alarms(sim, paper, args.hours, args.run_s)
    for c in j1.constraints:
        print(f"| false alarms of {c} in {hours:g} h (peak e / threshold) | - | "
              f"{counts0[c]} ({peaks0[c]:.2f}) | {counts[c]} ({peaks[c]:.2f}) |")
    print(f"\n{time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
