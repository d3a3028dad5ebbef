"""Helpers for tests with real rclpy: an own Context per test, spin loops bounded by deadline."""
import time
from contextlib import contextmanager

import rclpy
from rclpy.context import Context
from rclpy.experimental import EventsExecutor


@contextmanager
def ros_context(*args):
    """Yield an initialised Context with ``--ros-args`` ``args``, shut down afterwards."""
    ctx = Context()
    rclpy.init(args=["test", "--ros-args", *args] if args else None, context=ctx)
    # The executor the nodes' main() uses: with SingleThreadedExecutor both nodes in one
    # process lose best-effort samples under load (measured: up to 14 % here).
    executor = EventsExecutor(context=ctx)
    try:
        yield ctx, executor
    finally:
        executor.shutdown()
        rclpy.try_shutdown(context=ctx)


def spin_until(executor, condition, timeout_s=10.0):
    """Spin until ``condition()`` is true or the deadline passes; return ``condition()``."""
    deadline = time.monotonic() + timeout_s
    while not condition() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    return condition()
