"""
A torque reading that freezes while the joint moves, through the nodes: how soon sensor_fault.

Each trial runs the simulator node and the monitor node as two processes (config/paper_*.yaml,
the monitor with ``frozen.max_repeats.tau_sea`` 9 within ``frozen.tolerance.tau_sea``
0.0246 N·m, as ``calibrate`` chooses them for this sensor), the simulator's torque stuck
from ``--start-s`` (the joint moving), and a third
process that listens: it takes the wall time at which the first frozen ``sea_torque``
message arrived (the first stamped at or after the fault's start), and the wall time at which
``sensor_fault`` rose. The latency is the difference, measured on one clock: the monitor's
decision, its publication and DDS, on this machine beside the simulator. The stamps tell
too: the frozen fault's detection stamp minus the fault's start (samples of the check).

Run: .venv/bin/python bench/frozen_nodes.py [--trials 10] [--start-s 5.0]
"""
import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable
J = "sea_joint"


def trial(start_s: float, seed: int, env: dict) -> tuple:
    """Return (latency [ms], detection stamp after the start [ms]) of one trial, or NaNs."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.context import Context
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Bool

    from sea_diagnostics.nodes.spinning import EventsExecutor

    origin_s = 1000.0  # the simulator's first stamp: the fault's start is origin + start_s
    sim = subprocess.Popen(
        [PY, "-m", "sea_diagnostics.nodes.simulator_node", "--ros-args", "--params-file",
         str(ROOT / "config" / "paper_simulator.yaml"), "-p", f"seed:={seed}",
         "-p", f"stamp_origin_s:={origin_s}", "-p", "wait_for_subscribers:=1",
         "-p", f"{J}.fault.sensor:=tau_sea", "-p", f"{J}.fault.kind:=stuck",
         "-p", f"{J}.fault.start_s:={start_s}"],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    mon = subprocess.Popen(
        [PY, "-m", "sea_diagnostics.nodes.monitor_node", "--ros-args", "--params-file",
         str(ROOT / "config" / "paper_monitor.yaml"), "-p", f"{J}.frozen.max_repeats.tau_sea:=9",
         "-p", f"{J}.frozen.tolerance.tau_sea:=0.0246"],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=int(env["ROS_DOMAIN_ID"]))
    node = rclpy.create_node("bench_frozen", context=ctx)
    frozen_at, rose_at, detected = [], [], []
    freeze_ns = round((origin_s + start_s) * 1e9)

    def on_torque(msg):
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if not frozen_at and stamp >= freeze_ns:
            frozen_at.append(time.monotonic_ns())

    flag = [None]

    def on_flag(msg):
        # (it is up before the data flows: stale inputs are a fault; a rise after the freeze)
        if msg.data and flag[0] is False and frozen_at and not rose_at:
            rose_at.append(time.monotonic_ns())
        flag[0] = msg.data

    def on_diag(msg):
        for st in msg.status:
            if st.name == f"sea_monitor: {J}/frozen_sensor" and not detected \
                    and st.level == DiagnosticStatus.ERROR:
                detected.append(st.message)

    node.create_subscription(JointState, "sea_torque", on_torque, QoSProfile(
        depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))
    node.create_subscription(Bool, "sensor_fault", on_flag, QoSProfile(
        depth=1, reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL))
    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 50)
    ex = EventsExecutor(context=ctx)
    ex.add_node(node)
    deadline = time.monotonic() + 60.0
    try:
        while not (rose_at and detected) and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
    finally:
        for p in (sim, mon):
            p.terminate()
            p.wait(timeout=10)
        node.destroy_node()
        ex.shutdown()
        rclpy.try_shutdown(context=ctx)
    if not (frozen_at and rose_at and detected):
        print(f"  no answer: frozen reading seen {bool(frozen_at)}, flag rose {bool(rose_at)}, "
              f"frozen status {detected[:1]}", flush=True)
        return float("nan"), float("nan")
    # "... frozen (more than 2 repeats) at 1002.003000 s"
    stamp_s = float(detected[0].rsplit(" at ", 1)[1].split(" s")[0])
    return (rose_at[0] - frozen_at[0]) * 1e-6, (stamp_s - origin_s - start_s) * 1e3


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--start-s", type=float, default=5.0,
                    help="the fault's start after the simulator's first sample [s]")
    args = ap.parse_args()
    env = dict(os.environ, ROS_DOMAIN_ID=str(40 + os.getpid() % 40),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    lat, det = [], []
    for k in range(args.trials):
        a, b = trial(args.start_s, k + 1, env)
        lat.append(a)
        det.append(b)
        print(f"trial {k + 1}: flag {a:.1f} ms after the frozen reading arrived; detection "
              f"stamp {b:.1f} ms after the fault's start", flush=True)
    lat, det = np.array(lat), np.array(det)
    ok = np.isfinite(lat)
    print()
    print("| trials | raised | wall time, frozen reading to sensor_fault: median / p95 / max "
          "[ms] | detection stamp after the fault's start: median / max [ms] |")
    print("|---|---|---|---|")
    if ok.any():
        print(f"| {args.trials} | {int(ok.sum())} | {np.median(lat[ok]):.1f} / "
              f"{np.percentile(lat[ok], 95):.1f} / {lat[ok].max():.1f} | "
              f"{np.median(det[ok]):.1f} / {det[ok].max():.1f} |")
    else:
        print(f"| {args.trials} | 0 | - | - |")
    return 0 if ok.all() else 1


if __name__ == "__main__":
    sys.exit(main())
