"""Running a node until shutdown, with the executor measured to keep up best."""
from __future__ import annotations

import rclpy
from rclpy.experimental import EventsExecutor


def spin_until_shutdown(node) -> None:
    """Spin ``node`` with an EventsExecutor until the context shuts down (Ctrl-C).

    ``EventsExecutor`` lost no samples where ``SingleThreadedExecutor`` lost up to 14 % (see
    the README's benchmarks), but in rclpy 7.1 its ``spin()`` busy-waits at 100 % CPU even when
    idle, while ``spin_once`` with a timeout sleeps; so this loops over ``spin_once``.
    """
    executor = EventsExecutor(context=node.context)
    executor.add_node(node)
    try:
        while rclpy.ok(context=node.context):
            executor.spin_once(timeout_sec=0.1)
    finally:
        executor.shutdown()
