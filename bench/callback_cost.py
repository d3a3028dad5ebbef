"""
The monitor node's cost per message and per frame against the number of joints, without DDS.

A real ``MonitorNode`` (the paper's parameters for every joint) in this process; its
subscription callback is called directly with the five topics' serialised messages of each
cycle (all joints in each, joints at rest, stamps 1 ms apart, as bench/_load.py publishes
them), so the figures are the node's own work per message (decoding, joining, the monitors,
the diagnostics' bookkeeping, ``~/residuals``), not rclpy's or the middleware's, which a
bare subscriber pays as well (bench/monitor_throughput.py). The first ``--settle`` seconds of
stamps are not timed (the clock acquires the rate on the Python objects); CPU time of the
rest, median of ``--repeats`` fresh nodes.

Run: .venv/bin/python bench/callback_cost.py [--joints 1,7,14,28] [--seconds 10] [--repeats 3]
"""
import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "bench"))

import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402

from _load import resting_values  # noqa: E402
from monitor_throughput import monitor_yaml  # noqa: E402
from sea_diagnostics.io.cdr import encode_joint_states  # noqa: E402
from sea_diagnostics.io.topics import SIGNAL_TOPICS  # noqa: E402
from sea_diagnostics.nodes.monitor_node import MonitorNode  # noqa: E402
from sea_diagnostics.nodes.spinning import freeze_startup_objects  # noqa: E402


START_NS = 1_000 * 10**9


def messages(joints: int, cycles: int) -> list:
    """Return ``(topic, bytes)`` of ``cycles`` cycles of the five topics, in publishing order."""
    names = [f"j{k}" for k in range(joints)]
    values = resting_values(joints)
    stamps = START_NS + np.arange(cycles, dtype=np.int64) * 10**6
    fields = {}
    for signal, (topic, field) in SIGNAL_TOPICS.items():
        if signal in values:
            fields.setdefault(topic, {})[field] = np.tile(values[signal], (cycles, 1))
    encoded = {t: encode_joint_states(stamps, names, f) for t, f in fields.items()}
    return [(t, encoded[t][i].tobytes()) for i in range(cycles) for t in encoded]


def one_run(joints: int, seconds: float, settle_s: float) -> float:
    """Return the CPU time [µs] per message after the first ``settle_s`` of stamps."""
    msgs = messages(joints, int(round((settle_s + seconds) * 1000)))
    split = int(round(settle_s * 1000)) * 5
    with tempfile.TemporaryDirectory() as tmp:
        cfg = Path(tmp) / "m.yaml"
        monitor_yaml(joints, cfg)
        ctx = Context()
        rclpy.init(args=["callback_cost", "--ros-args", "--params-file", str(cfg)], context=ctx)
        try:
            node = MonitorNode(context=ctx)
            freeze_startup_objects()  # as the node's executable does
            take = node._on_message
            for topic, data in msgs[:split]:
                take(topic, data)
            c0 = time.process_time()
            for topic, data in msgs[split:]:
                take(topic, data)
            cpu = time.process_time() - c0
            assert node.messages == len(msgs) and not any(
                sup.fault for sup in node.supervisors.values()), "not a healthy run"
            node.destroy_node()
        finally:
            rclpy.try_shutdown(context=ctx)
    return 1e6 * cpu / (len(msgs) - split)


def run(joints, seconds: float, repeats: int, settle_s: float) -> str:
    rows = ["| joints | µs per message | µs per frame (5 messages) | per joint-sample | "
            "share of a core at 1 kHz |", "|---|---|---|---|---|"]
    for n in joints:
        runs = [one_run(n, seconds, settle_s) for _ in range(repeats)]
        m = statistics.median(runs)
        rows.append(f"| {n} | {m:.1f} ({min(runs):.1f}-{max(runs):.1f}) | {5 * m:.0f} | "
                    f"{5 * m / n:.1f} | {100 * 5 * m * 1e-6 * 1000:.0f} % |")
    return "\n".join(rows) + (f"\n\n{seconds:g} s of 1 kHz stamps timed per run after "
                              f"{settle_s:g} s untimed, the callback called directly (no DDS, "
                              f"no executor); median (min-max) of {repeats} fresh nodes.")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--joints", default="1,7,14,28", help="numbers of joints, comma separated")
    ap.add_argument("--seconds", type=float, default=10.0, help="timed stamps per run [s]")
    ap.add_argument("--settle", type=float, default=2.0, help="untimed stamps first [s]")
    ap.add_argument("--repeats", type=int, default=3, help="fresh nodes per row")
    args = ap.parse_args()
    try:
        joints = tuple(int(x) for x in args.joints.split(","))
    except ValueError:
        ap.error(f"--joints must be integers separated by commas, got {args.joints!r}")
    if args.seconds <= 0 or args.repeats < 1 or min(joints) < 1:
        ap.error(f"--seconds must be > 0, --repeats and every --joints >= 1, got "
                 f"{args.seconds:g}, {args.repeats}, {args.joints}")
    print(run(joints, args.seconds, args.repeats, args.settle))
    return 0


if __name__ == "__main__":
    sys.exit(main())
