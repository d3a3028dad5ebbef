"""
Bare rclpy subscriber for bench/monitor_throughput.py.

It has the monitor's five subscriptions, the same QoS and the same executor loop, and
callbacks that only count. Prints the count on Ctrl-C. ``--raw``: the subscriptions take the
serialised bytes, as the monitor's do, not a ``JointState`` each (what an rclpy user writes).
"""
import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from sea_diagnostics.io.topics import TOPICS
from sea_diagnostics.nodes.spinning import spin_until_shutdown


def main():
    rclpy.init()
    node = rclpy.create_node("bench_bare")
    count = [0]

    def on_msg(msg):
        count[0] += 1

    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
    raw = "--raw" in sys.argv[1:]
    for t in TOPICS:
        node.create_subscription(JointState, t, on_msg, qos, raw=raw)
    try:
        spin_until_shutdown(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass  # which of the two a SIGINT gives depends on who installed its handler first
    finally:
        print(count[0], flush=True)
    rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
