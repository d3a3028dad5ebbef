"""
Fault flag latency while the isolators work: the monitor node's callback paced at 1 kHz.

A real ``MonitorNode`` (the paper's parameters for every joint) in this process, its
subscription callback given the five topics' serialised messages of each cycle at the cycle's
arrival time (1 ms apart, in real time; the wait between cycles sleeps, as the executor's
does, so the node's isolation thread runs then). Every ``--fault-every-s`` from 4 s a +100 N·m
bias on one joint's ``tau_sea`` for 30 ms (a joint drawn at random, seeded), and
``~/reset_faults`` 0.3 s after each onset, as bench/monitor_throughput.py's latency runs do:
the isolators start over their buffers and judge blocks all the time. Reported per fault: the
delay from the arrival of the cycle that raised ``sensor_fault`` to the end of its callback;
and over the faulty part of the run, how far the callback ran behind the arrivals. Without
DDS, so the figures are the node's own (the machine's other load still counts).

Run: .venv/bin/python bench/isolation_latency.py [--joints 14] [--seconds 14] [--seed 5]
"""
import argparse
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
from std_srvs.srv import Trigger  # noqa: E402

from _load import resting_values  # noqa: E402
from monitor_throughput import monitor_yaml  # noqa: E402
from sea_diagnostics.io.cdr import encode_joint_states  # noqa: E402
from sea_diagnostics.io.topics import SIGNAL_TOPICS  # noqa: E402
from sea_diagnostics.nodes.monitor_node import GIL_SWITCH_S, MonitorNode  # noqa: E402
from sea_diagnostics.nodes.spinning import freeze_startup_objects  # noqa: E402

START_S = 4.0  # faults from here on (past every warm-up)
FAULT_LEN = 30  # cycles
RESET_AFTER = 300  # cycles


def cycles(joints: int, n: int, every: int, seed: int):
    """Return each cycle's ``(topic, bytes)`` messages and the cycles faults begin at."""
    names = [f"j{k}" for k in range(joints)]
    rows = {s: np.tile(v, (n, 1)) for s, v in resting_values(joints).items()}
    rng = np.random.default_rng(seed)
    onsets = list(range(int(START_S * 1000), n - RESET_AFTER, every))
    for c in onsets:
        rows["tau_sea"][c:c + FAULT_LEN, int(rng.integers(joints))] += 100.0
    stamps = 1000 * 10**9 + np.arange(n, dtype=np.int64) * 10**6
    fields = {}
    for s, (topic, field) in SIGNAL_TOPICS.items():
        if s in rows:
            fields.setdefault(topic, {})[field] = rows[s]
    enc = {t: encode_joint_states(stamps, names, f) for t, f in fields.items()}
    return [[(t, enc[t][i].tobytes()) for t in enc] for i in range(n)], onsets


def run(joints: int, seconds: float, every_s: float, seed: int) -> dict:
    n = int(round(seconds * 1000))
    msgs, onsets = cycles(joints, n, int(round(every_s * 1000)), seed)
    resets = {c + RESET_AFTER for c in onsets}
    sys.setswitchinterval(GIL_SWITCH_S)  # as the monitor's main() sets it
    with tempfile.TemporaryDirectory() as tmp:
        cfg = Path(tmp) / "m.yaml"
        monitor_yaml(joints, cfg)
        ctx = Context()
        rclpy.init(args=["isolation_latency", "--ros-args", "--params-file", str(cfg)],
                   context=ctx)
        try:
            node = MonitorNode(context=ctx)
            freeze_startup_objects()
            take, latency, behind, raised = node._on_message, [], [], False
            start = time.perf_counter() + 0.01
            cpu0 = time.process_time()
            for i, cycle in enumerate(msgs):
                arrive = start + i * 1e-3
                wait = arrive - time.perf_counter()
                if wait > 0:
                    time.sleep(wait)
                for topic, data in cycle:
                    take(topic, data)
                done = time.perf_counter()
                flag = bool(node._fault_flag)
                if i >= START_S * 1000:
                    behind.append(done - arrive)
                    if flag and not raised:
                        latency.append(done - arrive)
                raised = flag
                if i in resets:
                    node._on_reset(Trigger.Request(), Trigger.Response())
            cpu = time.process_time() - cpu0
            node._worker.wait_idle()
            node.destroy_node()
        finally:
            rclpy.try_shutdown(context=ctx)
    return {"faults": len(onsets), "raised": len(latency),
            "latency_ms": 1e3 * np.array(latency), "behind_ms": 1e3 * np.array(behind),
            "cpu": cpu / seconds}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--joints", type=int, default=14, help="joints in each message")
    ap.add_argument("--seconds", type=float, default=14.0, help="length of the run [s]")
    ap.add_argument("--fault-every-s", type=float, default=0.5, help="fault period [s]")
    ap.add_argument("--seed", type=int, default=5, help="which joint each fault takes")
    ap.add_argument("--repeats", type=int, default=1, help="runs (seeds seed, seed + 1, ...)")
    args = ap.parse_args()
    if args.joints < 1 or args.seconds <= START_S + 0.5 or args.fault_every_s <= 0.0 \
            or args.repeats < 1:
        ap.error(f"--joints and --repeats must be >= 1, --seconds > {START_S + 0.5:g} and "
                 f"--fault-every-s > 0, got {args.joints}, {args.repeats}, {args.seconds:g}, "
                 f"{args.fault_every_s:g}")
    rows = ["| run (seed) | faults raised | arrival -> flag: median / p99 / max [ms] | "
            "behind the arrivals: median / p99 / max [ms] | CPU, share of a core |",
            "|---|---|---|---|---|"]
    for k in range(args.repeats):
        r = run(args.joints, args.seconds, args.fault_every_s, args.seed + k)
        lat, late = r["latency_ms"], r["behind_ms"]
        rows.append(f"| {args.seed + k} | {r['raised']} of {r['faults']} | "
                    + (f"{np.median(lat):.2f} / {np.percentile(lat, 99):.2f} / {lat.max():.2f}"
                       if lat.size else "-")
                    + f" | {np.median(late):.2f} / {np.percentile(late, 99):.2f} / "
                    f"{late.max():.2f} | {100 * r['cpu']:.0f} % |")
    print("\n".join(rows) + f"\n\n{args.joints} joints, a fault every {args.fault_every_s:g} s "
          f"from {START_S:g} s, {args.seconds:g} s per run, the callback paced at 1 kHz in "
          f"this process (no DDS).")
    return 0


if __name__ == "__main__":
    sys.exit(main())
