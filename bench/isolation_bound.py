"""
The information bound on telling a slow motor-angle drift from a load-angle one (issue 12).

A ``theta_m`` drift of rate ``d`` and a ``theta_l`` drift of rate ``d / G_r`` move the spring's
deflection alike; of the paper's three residuals only the motor equation's ``r3`` tells them
apart, by the mean ``K_e d`` that the motor angle's rate adds (docs/method.md, What stays
ambiguous). This bench measures, with the calibrated configuration of bench/isolation.py and
the same random joints, how far apart the two hypotheses put ``r3``'s mean, and how much a
healthy joint's ``r3`` mean over ``T`` seconds spreads (noise and model error, each run's own
level removed). From those, for a test that knows the onset, the healthy level and the spread
(none of which a monitor knows), over the post-onset time ``T`` that bench/isolation.py's trials
leave (2-4 s):

* the smallest error: a threshold half-way, wrong in ``Phi(-sep / (2 sigma))`` of the trials
  each way;
* the fraction named alone by a threshold that is wrong in at most 0.1 % of the trials
  (``Phi(sep / sigma - 3.09)``).

Nothing is tuned on these runs. Run: .venv/bin/python bench/isolation_bound.py [--runs 24]
"""
import argparse
import math
import sys

import numpy as np

from _common import calibrated_monitor, paper_configs, random_joint
from sea_diagnostics.core.monitor import JointMonitor
from sea_diagnostics.sim.faults import FaultSpec
from sea_diagnostics.sim.simulation import BatchSimulation

DURATION_S = 30.0
FAULT_S = 10.0
WARMUP_S = 3.0
Z_WRONG = 3.090232  # Phi(-3.09) = 0.1 %
HORIZONS_S = (2.0, 3.0, 4.0)
"""Post-onset times to judge from: bench/isolation.py's faults start at 4-6 s of 8 s."""


def _phi(x: float) -> float:
    return 0.5 * math.erfc(-x / math.sqrt(2.0))


def r3_runs(base, monitor, fault, runs, rng, seed):
    """Return each run's ``r3`` [V], shape (samples,), with ``fault`` from FAULT_S."""
    joints = [random_joint(base, rng, fault) for _ in range(runs)]
    sim = BatchSimulation(joints, np.random.SeedSequence(seed).spawn(runs))
    mons = [JointMonitor(monitor.joints[0], monitor.settings) for _ in joints]
    parts = [[] for _ in joints]
    for _ in range(int(round(DURATION_S))):
        for j, (m, piece) in enumerate(zip(mons, sim.advance(1000))):
            parts[j].append(m.process(piece.t, piece.measured)["electrical_motor"].r)
    return [np.concatenate(p) for p in parts]


def window_means(r, start_s, w):
    x = r[int(start_s * 1000):]
    k = len(x) // w
    return np.nanmean(x[:k * w].reshape(k, w), axis=1)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--runs", type=int, default=24, help="runs per case")
    ap.add_argument("--seed", type=int, default=777)
    args = ap.parse_args()
    sim, _ = paper_configs()
    base = sim.joints[0]
    g_r = base.plant.gear_ratio
    monitor = calibrated_monitor()
    rng = np.random.default_rng(args.seed)
    healthy = r3_runs(base, monitor, FaultSpec(), args.runs, rng, args.seed + 1)
    print(f"calibrated configuration, {args.runs} runs of {DURATION_S:g} s per case, "
          f"seed {args.seed}; r3's per-sample std "
          f"{1e3 * np.nanstd(np.concatenate([r[3000:] for r in healthy])):.1f} mV")
    print()
    print("| theta_m drift [rad/s] (theta_l: / G_r) | separation of r3's means [mV] | T [s] | "
          "healthy spread of the mean over T [mV] | smallest error, each way | alone at "
          "0.1 % wrong |")
    print("|---|---|---|---|---|---|")
    for rate in (0.05, 0.2):
        m = r3_runs(base, monitor, FaultSpec("theta_m", "drift", FAULT_S, rate), args.runs,
                    rng, args.seed + 2)
        lo = r3_runs(base, monitor, FaultSpec("theta_l", "drift", FAULT_S, rate / g_r),
                     args.runs, rng, args.seed + 3)
        sep = abs(np.mean([np.nanmean(r[int(FAULT_S * 1000):]) for r in m])
                  - np.mean([np.nanmean(r[int(FAULT_S * 1000):]) for r in lo]))
        for t_s in HORIZONS_S:
            w = int(t_s * 1000)
            spread = float(np.std(np.concatenate(
                [window_means(r, WARMUP_S, w) - np.nanmean(r[int(WARMUP_S * 1000):])
                 for r in healthy])))
            print(f"| {rate:g} ({rate / g_r:.2g}) | {1e3 * sep:.2f} | {t_s:g} | "
                  f"{1e3 * spread:.2f} | {100 * _phi(-sep / (2 * spread)):.1f} % | "
                  f"{100 * _phi(sep / spread - Z_WRONG):.0f} % |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
