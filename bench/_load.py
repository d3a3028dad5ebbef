"""Load generator for bench/monitor_throughput.py: the five input topics for N joints.

Publishes one JointState per topic per cycle for all joints, joints at rest satisfying every
constraint, at ``--rate`` cycles per second paced by the wall clock in 10 ms bursts (as the
simulator node does), for ``--seconds``. ``--drop-topic`` leaves one topic out every other
second, to exercise the stamp-join buffers with missing inputs.
"""
import argparse
import time

import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from sea_diagnostics.nodes.conversions import TOPICS, joint_state_messages, ns_to_stamp


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--joints", type=int, default=7)
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--drop-topic", default="")
    args = ap.parse_args()
    rclpy.init()
    node = rclpy.create_node("bench_load")
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    pubs = {t: node.create_publisher(JointState, t, qos) for t in TOPICS}
    names = [f"j{k}" for k in range(args.joints)]
    # A joint at rest holding 10 N·m with the paper's parameters: every residual is zero.
    g_r, k_eq, k_t, r = 105.0, 4583.6623610, 0.07, 0.35
    i_m = 10.0 / (k_t * g_r)
    values = {"theta_l": [1.2] * args.joints, "theta_m": [g_r * (1.2 + 10.0 / k_eq)] * args.joints,
              "tau_sea": [10.0] * args.joints, "i_m": [i_m] * args.joints,
              "v_m": [r * i_m] * args.joints}
    while min(p.get_subscription_count() for p in pubs.values()) < 1:
        time.sleep(0.05)
    time.sleep(0.5)
    origin_ns = time.time_ns()
    start = time.monotonic()
    sent = 0
    period_ns = round(1e9 / args.rate)
    while True:
        elapsed = time.monotonic() - start
        if elapsed >= args.seconds:
            break
        due = int(elapsed * args.rate) + 1
        while sent < due:
            stamp = ns_to_stamp(origin_ns + sent * period_ns)
            drop = args.drop_topic if int(elapsed) % 2 else ""
            for topic, msg in joint_state_messages(names, stamp, values).items():
                if topic != drop:
                    pubs[topic].publish(msg)
            sent += 1
        time.sleep(0.01)
    print(sent, flush=True)
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == "__main__":
    main()
