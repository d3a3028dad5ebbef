"""Running a node until shutdown, with the executor measured to keep up best."""
from __future__ import annotations

import gc
import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.task import Future

from ..core.validation import ParameterError

__all__ = ["SPIN_S", "freeze_startup_objects", "run", "spin_until_shutdown"]

SPIN_S = 60.0
"""How long one call of the executor's ``spin_until_future_complete`` waits [s]."""


def freeze_startup_objects() -> None:
    """
    Move every object alive now out of the garbage collector's reach (:func:`gc.freeze`).

    A node holds a large graph of objects from its start (modules, rclpy, numpy, the
    configuration) that never becomes garbage; a full collection walked all of it, a pause of
    40 ms in the message callback, once every few thousand messages (bench/abuse.py). Frozen,
    the collections walk only what the callbacks allocate: 0.3 ms at worst.
    """
    gc.collect()
    gc.freeze()


def spin_until_shutdown(node) -> None:
    """
    Spin ``node`` with an EventsExecutor until the context shuts down (Ctrl-C).

    ``EventsExecutor`` lost no samples where ``SingleThreadedExecutor`` lost up to 14 % (see
    the README's benchmarks), but in rclpy 7.1 its ``spin()`` busy-waits at 100 % CPU even when
    idle. ``spin_until_future_complete`` with a timeout sleeps when idle and runs every
    callback due within it, so this loops over it with a future that never completes: one
    Python iteration per ``SPIN_S``, not one per callback as with ``spin_once``, whose loop and
    ``rclpy.ok`` check were a fifth of a bare subscriber's cost per message. A shutdown ends
    the wait at once (``ExternalShutdownException``). The wait is long because each call
    keeps about one Python memory block for good (rclpy 7.1): at 0.1 s, a monitor's memory
    grew 1-3 MB an hour (bench/soak.py).
    """
    executor = EventsExecutor(context=node.context)
    executor.add_node(node)
    never = Future()
    try:
        while rclpy.ok(context=node.context):
            executor.spin_until_future_complete(never, timeout_sec=SPIN_S)
    finally:
        executor.shutdown()


def run(node_class, args=None) -> int:
    """
    Serve as the ``main`` of a node executable: build ``node_class``, spin it, shut down.

    Returns 2, after printing ``<node>: error: <message>``, when the node refuses its
    parameters at start-up; 0 otherwise.
    """
    rclpy.init(args=args)
    node = None
    try:
        node = node_class()
        freeze_startup_objects()
        spin_until_shutdown(node)
    except ParameterError as exc:
        print(f"{node_class.NODE_NAME}: error: {exc}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
