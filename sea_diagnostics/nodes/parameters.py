"""
Declaring a node's parameters from their definitions, and reading them back as a mapping.

Each :class:`~sea_diagnostics.core.spec.Param` becomes a ``ParameterDescriptor``: its
description with the unit, what is allowed in words (``additional_constraints``), its bounds
as a ``floating_point_range`` or ``integer_range`` (so that ``ros2 param describe`` shows
them), and ``read_only``. rclpy enforces a range before the node's own validation runs, so a
value outside it is refused with rclpy's wording; what a range cannot say (an excluded bound,
a bound that depends on another parameter, a choice) the core's validation refuses with its
own.
"""
from __future__ import annotations

import math

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node

from ..core.spec import Param

__all__ = ["declare", "descriptor", "values"]

_INT64_MAX = 2 ** 63 - 1


def descriptor(param: Param, read_only: bool | None = None) -> ParameterDescriptor:
    """
    Build the ROS descriptor of ``param``; ``read_only`` overrides the definition's.

    Types are dynamic so that ``105`` and ``105.0`` are both accepted from a parameter file.
    """
    unit = f" [{param.unit}]" if param.unit else ""
    d = ParameterDescriptor(description=param.description + unit,
                            additional_constraints=param.allowed(), dynamic_typing=True,
                            read_only=param.read_only if read_only is None else read_only)
    if param.kind == "float" and (param.low is not None or param.high is not None):
        d.floating_point_range = [FloatingPointRange(
            from_value=-math.inf if param.low is None else float(param.low),
            to_value=math.inf if param.high is None else float(param.high), step=0.0)]
    elif param.kind == "int":
        d.integer_range = [IntegerRange(from_value=int(param.low or 0), to_value=_INT64_MAX,
                                        step=1)]
    return d


def declare(node: Node, table: dict, locked=frozenset()) -> None:
    """
    Declare every ``name: Param`` of ``table`` on ``node``, with its default.

    A required parameter, and one whose default is an empty list, is declared without a value
    (the core reports a required one missing if the parameter file does not give it). A value
    from the parameter file outside the descriptor's range is declared without the range, so
    that the core's validation, which runs next, refuses it with a message naming the
    parameter and what is allowed. The names in ``locked`` are declared read-only whatever
    their definition says (the runtime-change
    policy's).
    """
    for name, param in table.items():
        # An empty list has no type rclpy can infer: such a default is left unset.
        default = None if param.required or param.default == () else _ros_value(param.default)
        read_only = True if name in locked else None
        try:
            node.declare_parameter(name, default, descriptor(param, read_only))
        except InvalidParameterValueException:
            plain = descriptor(param, read_only)
            plain.floating_point_range, plain.integer_range = [], []
            node.declare_parameter(name, default, plain)


def _ros_value(value):
    return list(value) if isinstance(value, tuple) else value


def values(node: Node, names, changes=()) -> dict:
    """Return the current values of ``names``, with ``changes`` (rclpy Parameters) on top."""
    out = {n: node.get_parameter(n).value for n in names}
    out.update({p.name: p.value for p in changes})
    return {k: v for k, v in out.items() if v is not None}  # None: not set, so missing
