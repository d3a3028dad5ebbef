"""
The monitor under abusive input: what a huge message costs, and whether floods grow its memory.

A real ``MonitorNode`` (7 joints, the paper's parameters) in this process; its subscription
callback is called directly with real ``JointState`` messages, serialised by rclpy as the
middleware hands them over, so the figures are the callback's own cost (decoding included),
without the middleware:

* **a message with many names**: 10 to 100,000 names that are not monitored, then the same
  with the 7 monitored joints at its end; median callback time over repeats;
* **malformed messages**: the fuzz test's generator (:mod:`sea_diagnostics.nodes.fuzz`,
  seed 2026) on the five topics in turn; median, 99th percentile and worst callback time;
* **floods**: RSS before and after messages naming random unknown joints (three fresh names
  each), and after frames that never complete (only ``joint_states``, increasing stamps, for
  all 7 joints); memory must not grow with their number.

Run: .venv/bin/python bench/abuse.py [--quick] [--out FILE]
"""
import argparse
import copy
import gc
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from sea_diagnostics.io.topics import TOPICS  # noqa: E402
from sea_diagnostics.nodes.conversions import ns_to_stamp  # noqa: E402
from sea_diagnostics.nodes.fuzz import malformed_joint_state  # noqa: E402
from sea_diagnostics.nodes.monitor_node import MonitorNode  # noqa: E402
from sea_diagnostics.nodes.spinning import freeze_startup_objects  # noqa: E402

JOINTS = [f"j{k}" for k in range(7)]


def rss_mb() -> float:
    """Resident memory of this process [MB], from /proc."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def params_file(tmp: Path) -> Path:
    doc = yaml.safe_load((ROOT / "config" / "paper_monitor.yaml").read_text())
    p = doc["sea_monitor"]["ros__parameters"]
    section = p.pop("sea_joint")
    p["joints"] = JOINTS
    for j in JOINTS:
        p[j] = copy.deepcopy(section)
    path = tmp / "monitor.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def message(names, stamp_ns) -> bytes:
    msg = JointState()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.name = list(names)
    msg.position = [0.1] * len(names)
    msg.velocity = [0.0] * len(names)
    msg.effort = [10.0] * len(names)
    return serialize_message(msg)


def median_us(node, topic, messages):
    """Return the median time [µs] the node's callback takes for each of ``messages``."""
    times = []
    for data in messages:
        t0 = time.perf_counter()
        node._on_message(topic, data)
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e6


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats and smaller floods")
    ap.add_argument("--out", help="also write the tables to this markdown file")
    args = ap.parse_args()
    repeats, flood, fuzz = (3, 20_000, 3_000) if args.quick else (20, 200_000, 30_000)
    with tempfile.TemporaryDirectory() as tmp:
        ctx = Context()
        rclpy.init(args=["abuse", "--ros-args", "--params-file", str(params_file(Path(tmp)))],
                   context=ctx)
        try:
            node = MonitorNode(context=ctx)
            freeze_startup_objects()  # as the node's executable does
            text = run(node, repeats, flood, fuzz)
            node.destroy_node()
        finally:
            rclpy.try_shutdown(context=ctx)
    print(text)
    if args.out:
        Path(args.out).write_text(text + "\n", encoding="utf-8")
    return 0


def run(node, repeats, flood, fuzz) -> str:
    lines = ["| names in one message | callback, unknown names only [µs] | the same with the 7 "
             "joints at its end [µs] |", "|---|---|---|"]
    stamp = [1_000 * 10**9]

    def tick():
        stamp[0] += 10**6
        return stamp[0]
    for n in (10, 1_000, 10_000, 100_000):
        names = [f"ghost_{k}" for k in range(n)]
        alone = [message(names, tick()) for _ in range(repeats)]
        mixed = [message(names + JOINTS, tick()) for _ in range(repeats)]
        lines.append(f"| {n:,} | {median_us(node, 'joint_states', alone):,.0f} | "
                     f"{median_us(node, 'joint_states', mixed):,.0f} |")

    gc.collect()  # the huge messages above are garbage now: not this section's cost
    rng = np.random.default_rng(2026)
    times = []
    for k in range(1, fuzz + 1):
        msg = serialize_message(malformed_joint_state(rng, JOINTS[k % len(JOINTS)], k))
        t0 = time.perf_counter()
        node._on_message(TOPICS[k % len(TOPICS)], msg)
        times.append(time.perf_counter() - t0)
    us = np.asarray(times) * 1e6
    lines += ["", "| malformed messages | callback median / 99th percentile / worst [µs] |",
              "|---|---|", f"| {fuzz:,} | {np.median(us):,.0f} / {np.percentile(us, 99):,.0f} / "
                           f"{us.max():,.0f} |"]

    rows = [("start", rss_mb())]
    for k in range(flood):
        node._on_message("sea_torque", message([f"u{k}a", f"u{k}b", f"u{k}c"], tick()))
    rows.append((f"after {flood:,} messages of fresh unknown joints", rss_mb()))
    for k in range(flood):
        node._on_message("joint_states", message(JOINTS, tick()))
    rows.append((f"after {flood:,} frames that never complete (7 joints each)", rss_mb()))
    for k in range(flood):
        node._on_message("motor_current", message([f"v{k}"] + JOINTS, tick()))
    rows.append((f"after {flood:,} more of both mixed", rss_mb()))
    pending = max(sup.joiner.pending for sup in node.supervisors.values())
    lines += ["", "| after | RSS [MB] |", "|---|---|"]
    lines += [f"| {what} | {mb:.1f} |" for what, mb in rows]
    lines += ["", f"Frames waiting per joint at the end: {pending} (at most qos_depth, "
                  f"{node.config.settings.qos_depth}); unknown-joint messages counted: "
                  f"{node.unknown_joints:,}."]
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
