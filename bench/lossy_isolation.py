"""
Isolation through the online layer when a stalled reader loses messages topic by topic.

The paper's joint simulated for 5 s with a fault from 3 s, given to a ``JointSupervisor``
message by message (five topics a cycle); ``--stalls`` times after the onset the reader
stalls and loses a stretch of 1/3 to all of ``--longest-ms`` of every topic, each topic's
stretch starting up to two samples apart (as a best-effort queue overflowing drops each
topic's oldest), so the frames about it are incomplete. Per seed, the suspects at the end:
the faulty sensor alone, ambiguous with it, without it (none, or others).

Run: .venv/bin/python bench/lossy_isolation.py [--seeds 100:120] [--longest-ms 25,60,150]
"""
import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from sea_diagnostics.core.params import MonitorConfig  # noqa: E402
from sea_diagnostics.io.param_files import load_node_parameters  # noqa: E402
from sea_diagnostics.io.topics import SIGNAL_TOPICS  # noqa: E402
from sea_diagnostics.online.supervisor import JointSupervisor  # noqa: E402
from sea_diagnostics.sim.faults import FaultSpec  # noqa: E402
from sea_diagnostics.sim.simulation import Simulation, SimulationConfig  # noqa: E402

CONFIG = ROOT / "config"
FAULTS = (("tau_sea", "bias", 15.0), ("theta_l", "bias", 0.01), ("theta_m", "bias", 0.5))
T0 = 1000.0


def recording(sensor: str, kind: str, size: float):
    sc = SimulationConfig.from_mapping(load_node_parameters(CONFIG / "paper_simulator.yaml",
                                                            "sea_simulator"))
    sj = dataclasses.replace(sc.joints[0], fault=FaultSpec(sensor, kind, 3.0, size))
    return Simulation(dataclasses.replace(sc, joints=(sj,))).advance(5000)[sj.name]


def suspects(data, monitor, seed: int, stalls: int, longest: int) -> tuple:
    """Return the suspects after a run with ``stalls`` stalls of up to ``longest`` samples."""
    topics = {}
    for s, (topic, _) in SIGNAL_TOPICS.items():
        if s in data.measured:
            topics.setdefault(topic, []).append(s)
    rng = np.random.default_rng(seed)
    lost = {t: np.zeros(data.t.size, dtype=bool) for t in topics}
    for _ in range(stalls):
        a, n = int(rng.integers(3000, 4500)), int(rng.integers(longest // 3, longest))
        for t in lost:
            skew = int(rng.integers(0, 3))
            lost[t][a + skew:a + skew + n] = True
    sup = JointSupervisor(monitor.joints[0], monitor.settings)
    for k in range(data.t.size):
        for topic in rng.permutation(list(topics)):
            if not lost[topic][k]:
                t = T0 + data.t[k]
                sup.add(t, {s: float(data.measured[s][k]) for s in topics[topic]}, t, topic)
    sup.monitor.isolator.flush()
    return sup.monitor.suspects


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--seeds", default="100:120", help="first:last (exclusive) seed")
    ap.add_argument("--longest-ms", default="25,60,150", help="stall lengths, comma separated")
    ap.add_argument("--stalls", type=int, default=3, help="stalls per run after the onset")
    args = ap.parse_args()
    try:
        first, last = (int(x) for x in args.seeds.split(":"))
        longest = [int(x) for x in args.longest_ms.split(",")]
    except ValueError:
        ap.error(f"--seeds must be first:last and --longest-ms integers separated by commas, "
                 f"got {args.seeds!r}, {args.longest_ms!r}")
    if last <= first or min(longest) < 3 or args.stalls < 0:
        ap.error(f"--seeds must give at least one seed, --longest-ms each >= 3 and --stalls "
                 f">= 0, got {args.seeds!r}, {args.longest_ms!r}, {args.stalls}")
    monitor = MonitorConfig.from_mapping(load_node_parameters(CONFIG / "paper_monitor.yaml",
                                                              "sea_monitor"))
    rows = ["| fault | stalls of up to | alone | ambiguous, with it | without it |",
            "|---|---|---|---|---|"]
    for sensor, kind, size in FAULTS:
        data = recording(sensor, kind, size)
        for ms in longest:
            got = [suspects(data, monitor, seed, args.stalls, ms) for seed in range(first, last)]
            alone = sum(g == (sensor,) for g in got)
            wider = sum(sensor in g and len(g) > 1 for g in got)
            rows.append(f"| {sensor} {kind} {size:g} | {ms} ms | {alone} | {wider} | "
                        f"{len(got) - alone - wider} |")
    print("\n".join(rows) + f"\n\nThe paper's configuration; {args.stalls} stalls after the "
          f"onset per run, seeds {first} to {last - 1}.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
