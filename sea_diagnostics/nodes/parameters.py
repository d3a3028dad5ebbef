"""Declaring a node's parameters from a flat table, and reading them back as a mapping."""
from __future__ import annotations

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node


def declare_flat(node: Node, table: dict, read_only=frozenset()) -> None:
    """Declare every ``name: (default, description[, allowed])`` of ``table`` on ``node``.

    Types are dynamic so that ``105`` and ``105.0`` are both accepted from a parameter file;
    the core's validation checks every value (a required one declared with ``None`` and not
    given is reported missing) and names what is allowed, which the descriptor also states.
    """
    for name, (default, description, *allowed) in table.items():
        node.declare_parameter(name, default, ParameterDescriptor(
            description=description, additional_constraints=allowed[0] if allowed else "",
            dynamic_typing=True, read_only=name in read_only))


def values(node: Node, names, changes=()) -> dict:
    """Current values of ``names``, with ``changes`` (rclpy Parameters) applied on top."""
    out = {n: node.get_parameter(n).value for n in names}
    out.update({p.name: p.value for p in changes})
    return {k: v for k, v in out.items() if v is not None}  # None: not set, so missing
