"""
Load generator for bench/monitor_throughput.py: the five input topics for N joints.

Prints the number of cycles published, with the monotonic times publishing began and ended.
Publishes one JointState per topic per cycle for all joints, joints at rest satisfying every
constraint, at ``--rate`` cycles per second paced by the wall clock in bursts of ``--burst-s``
(10 ms by default, as the simulator node does; woken at each burst's boundary), for
``--seconds``. ``--drop-topic`` leaves one topic out every other
second, to exercise the stamp-join buffers with missing inputs. ``--fault-every-s P`` adds
a +100 N·m bias to joint 0's ``tau_sea`` for the first ``--fault-len-s`` of every period P
(from 4 s on, after the warm-up); the publication times of those samples are printed as JSON
after the count, for the latency measurement, and then each fault's first stamp and joint.
``--fault-seed S`` biases a joint drawn at random (seeded) for each fault instead of joint 0.
"""
import argparse
import json
import math
import time

import numpy as np

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from sea_diagnostics.io.cdr import encode_joint_states
from sea_diagnostics.io.topics import SIGNAL_TOPICS, TOPICS


def resting_values(joints: int) -> dict:
    """Signal -> one value per joint: joints at rest holding 10 N·m, every residual zero."""
    g_r, k_eq, k_t, r = 105.0, 4583.6623610, 0.07, 0.35  # the paper's parameters
    i_m = 10.0 / (k_t * g_r)
    return {"theta_l": [1.2] * joints, "theta_m": [g_r * (1.2 + 10.0 / k_eq)] * joints,
            "tau_sea": [10.0] * joints, "i_m": [i_m] * joints, "v_m": [r * i_m] * joints}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--joints", type=int, default=7)
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--drop-topic", default="")
    ap.add_argument("--burst-s", type=float, default=0.01, help="pacing period [s]")
    ap.add_argument("--fault-every-s", type=float, default=0.0)
    ap.add_argument("--fault-len-s", type=float, default=0.03)
    ap.add_argument("--fault-seed", type=int, default=-1, help="random faulty joints")
    args = ap.parse_args()
    rclpy.init()
    node = rclpy.create_node("bench_load")
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    pubs = {t: node.create_publisher(JointState, t, qos) for t in TOPICS}
    names = [f"j{k}" for k in range(args.joints)]
    values = resting_values(args.joints)
    while min(p.get_subscription_count() for p in pubs.values()) < 1:
        time.sleep(0.05)
    time.sleep(0.5)
    origin_ns = time.time_ns()
    start = time.monotonic()
    sent = 0
    period_ns = round(1e9 / args.rate)
    faulty = {}  # stamp ns -> publication time ns, of the faulty samples
    episodes = []  # [first stamp ns, joint] of each fault
    rng = np.random.default_rng(args.fault_seed) if args.fault_seed >= 0 else None
    joint, was_fault = 0, False
    fields = {}  # topic -> [(field, signal)]
    for signal, (topic, field) in SIGNAL_TOPICS.items():
        if signal in values:
            fields.setdefault(topic, []).append((field, signal))
    while True:
        elapsed = time.monotonic() - start
        if elapsed >= args.seconds:
            break
        due = int(elapsed * args.rate) + 1
        cycles = range(sent, due)
        drop = args.drop_topic if int(elapsed) % 2 else ""
        rows = {s: np.tile(v, (len(cycles), 1)) for s, v in values.items()}
        is_fault = []
        for i, c in enumerate(cycles):
            t_s = c / args.rate
            fault = args.fault_every_s > 0 and t_s >= 4.0 and \
                (t_s - 1.0) % args.fault_every_s < args.fault_len_s
            if fault and not was_fault:
                joint = int(rng.integers(args.joints)) if rng is not None else 0
                episodes.append([origin_ns + c * period_ns, joint])
            was_fault = fault
            if fault:
                rows["tau_sea"][i, joint] += 100.0
            is_fault.append(fault)
        # The burst's messages encoded at once and published as bytes: the generator must
        # outrun its subscriber (a JointState object per message tops out near 15,000 msg/s).
        stamps = origin_ns + np.arange(sent, due, dtype=np.int64) * period_ns
        encoded = {t: encode_joint_states(stamps, names, {f: rows[s] for f, s in fs})
                   for t, fs in fields.items() if t != drop}
        for i, stamp_ns in enumerate(stamps.tolist()):
            if is_fault[i]:
                faulty[stamp_ns] = time.time_ns()
            for topic, data in encoded.items():
                pubs[topic].publish(data[i].tobytes())
        sent = due
        # Woken at the next burst boundary (not a burst after this one's end), so that with
        # 1 ms bursts a sample goes out within the sleep's overshoot of its stamp, as a
        # driver's would.
        now = time.monotonic() - start
        time.sleep(max(0.0, (math.floor(now / args.burst_s) + 1) * args.burst_s - now))
    # the count, then when publishing began and ended (CLOCK_MONOTONIC, one clock for all
    # processes: the subject's CPU is measured over a window of it)
    print(sent, start, time.monotonic(), flush=True)
    if args.fault_every_s > 0:
        print(json.dumps(faulty), flush=True)
        print(json.dumps(episodes), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
