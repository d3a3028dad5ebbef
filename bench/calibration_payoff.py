"""
What calibration buys on the paper's plant (issue 4): stiffness, smallest bias, false alarms.

1. ``sea-diagnostics record`` writes 60 s of healthy simulated data (config/paper_simulator.yaml,
   seed 1, K1 = 100 N·m/deg while the paper's model says K_eq = 80 N·m/deg), and
   ``sea-diagnostics calibrate`` fits the monitor to it (``--fix inductance``: 60 s of slow
   motion cannot identify L, and calibrate says so).
2. The smallest tau_sea bias that the torsional constraint detects, by bisection over the size
   of a bias from 5 s to 10 s in the paper's scenario, with the paper's monitor parameters and
   with the calibrated ones, for either sign.
3. False alarms of every constraint over ``--hours`` of fresh healthy simulation after
   warm-up: runs of ``--run-s`` seconds, simulated together, each with its own seed and a
   random trajectory (bench/_common.py), latching off, counting each rise of a fault.
Run: .venv/bin/python bench/calibration_payoff.py [--quick]
"""
import argparse
import math
import sys
import time

import numpy as np

from _common import calibrated_monitor, paper_configs, random_joint, run_batch
from sea_diagnostics.sim.faults import FaultSpec
from sea_diagnostics.analysis.scenarios import Scenario, run_scenario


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


def false_alarms(sim, monitor, hours, run_s, seed=2026):
    """
    Count the rises of a fault per constraint over ``hours`` of healthy runs.

    The runs last ``run_s`` each, latching off, after warm-up; each run has its own seed and
    a random trajectory.
    """
    rng = np.random.default_rng(seed)
    runs = max(1, int(math.ceil(hours * 3600.0 / (run_s - 3.0))))  # 3 s: over the warm-up
    joints = [random_joint(sim.joints[0], rng, FaultSpec(), loads=False, noise=False)
              for _ in range(runs)]
    _, counts, _, counted_s = run_batch(joints, np.random.SeedSequence(seed).spawn(runs),
                                        [monitor], run_s, [math.inf] * runs)
    names = monitor.joints[0].constraints
    return runs * counted_s / 3600.0, {c: int(counts[0, :, k].sum())
                                       for k, c in enumerate(names)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--hours", type=float, default=1.0, help="healthy time for false alarms")
    ap.add_argument("--run-s", type=float, default=60.0, help="length of each healthy run [s]")
    ap.add_argument("--margin", type=float, default=None,
                    help="calibrate's --margin (default: calibrate's default)")
    ap.add_argument("--quick", action="store_true",
                    help="1 run of 20 s, smallest biases to 10 %%, for the tests")
    args = ap.parse_args()
    tol = 0.01
    if args.quick:
        args.hours, args.run_s, tol = 17.0 / 3600.0, 20.0, 0.1
    t0 = time.perf_counter()
    sim, paper = paper_configs()
    calibrated = calibrated_monitor(args.margin)
    plant = sim.joints[0].plant
    j0, j1 = paper.joints[0], calibrated.joints[0]
    print("| quantity | true (plant) | paper's model | calibrated |")
    print("|---|---|---|---|")
    print(f"| torsional stiffness K_eq [N·m/rad] | {plant.k1:.2f} | {j0.k_eq:.2f} | "
          f"{j1.k_eq:.2f} ({(j1.k_eq / plant.k1 - 1) * 100:+.3f} %) |")
    print(f"| gear ratio G_r | {plant.gear_ratio:g} | {j0.gear_ratio:g} | "
          f"{j1.gear_ratio:.5f} |")
    for c in j1.constraints:
        print(f"| threshold {c} | - | {j0.thresholds[c]:g} | {j1.thresholds[c]:g} |")
    for sign, label in ((1.0, "+"), (-1.0, "-")):
        b0 = smallest_bias(sim, paper, sign, tol=tol)
        b1 = smallest_bias(sim, calibrated, sign, tol=tol)
        print(f"| smallest tau_sea bias ({label}) the torsional constraint detects [N·m] | - | "
              f"{b0:.3g} | {b1:.3g} ({b0 / b1:.1f}x smaller) |")
    hours, counts = false_alarms(sim, calibrated, args.hours, args.run_s)
    _, counts0 = false_alarms(sim, paper, args.hours, args.run_s)
    for c in j1.constraints:
        print(f"| false alarms of {c} in {hours:.2f} h after warm-up | - | {counts0[c]} | "
              f"{counts[c]} |")
    print(f"\n{hours:.2f} h of healthy runs of {args.run_s:g} s; "
          f"{time.perf_counter() - t0:.0f} s in all.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
