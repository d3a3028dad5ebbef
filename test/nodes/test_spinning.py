"""The nodes' spin loop: it runs the callbacks due, sleeps when idle, and ends at a shutdown."""
import threading
import time

import rclpy
from rclpy.context import Context

from sea_diagnostics.nodes.spinning import SPIN_S, spin_until_shutdown


def test_the_spin_loop_runs_timers_and_a_shutdown_ends_its_long_wait():
    ctx = Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("spin_probe", context=ctx)
    ticks = []
    node.create_timer(0.005, lambda: ticks.append(time.monotonic()))
    ended = []

    def spin():
        try:
            spin_until_shutdown(node)
        except rclpy.executors.ExternalShutdownException:
            pass
        ended.append(time.monotonic())

    thread = threading.Thread(target=spin, daemon=True)
    thread.start()
    try:
        deadline = time.monotonic() + 10.0
        while len(ticks) < 50 and time.monotonic() < deadline:
            thread.join(0.01)  # (the callbacks run in the spinning thread)
        assert len(ticks) >= 50  # every timer due ran, within one long wait
        shutdown_at = time.monotonic()
        rclpy.try_shutdown(context=ctx)
        thread.join(timeout=SPIN_S / 4)
        # The wait of SPIN_S (60 s) ended at the shutdown, not at its timeout.
        assert ended and ended[0] - shutdown_at < SPIN_S / 4
    finally:
        rclpy.try_shutdown(context=ctx)
        node.destroy_node()
