"""
Checks of parameter values, and the mapping helpers every parameter group uses.

Every check returns the value converted, or raises :class:`ParameterError` with a message that
names the parameter, the value given and what is allowed, e.g.
``joint1.k_eq must be > 0 N·m/rad, got -3.0``.
"""
from __future__ import annotations

import math
from collections.abc import Mapping

__all__ = ["ParameterError", "ROS_NODE_PARAMETERS", "describe_range", "flatten",
           "refuse_unknown", "require_bool", "require_choice", "require_float", "require_int",
           "require_joint_names", "split_prefix"]


class ParameterError(ValueError):
    """A parameter value that is missing, of the wrong type or out of its allowed range."""


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def describe_range(unit: str, low: float | None, low_inclusive: bool, high: float | None,
                   high_inclusive: bool) -> str:
    """
    Describe the allowed range in words: ``> 0 Hz and < 500 Hz``; ``in Hz`` when unbounded.

    Examples
    --------
    >>> describe_range("N·m/rad", 0.0, False, None, True)
    '> 0 N·m/rad'
    >>> describe_range("", 0.0, False, 1.0, True)
    '> 0 and <= 1'

    """
    suffix = f" {unit}" if unit else ""
    parts = []
    if low is not None:
        parts.append(f"{'>=' if low_inclusive else '>'} {low:g}{suffix}")
    if high is not None:
        parts.append(f"{'<=' if high_inclusive else '<'} {high:g}{suffix}")
    return " and ".join(parts) if parts else (f"in{suffix}" if suffix else "")


def require_float(name: str, value, unit: str, *, low: float | None = None,
                  low_inclusive: bool = False, high: float | None = None,
                  high_inclusive: bool = True) -> float:
    """
    Return ``value`` as a finite float within the bounds, or raise :class:`ParameterError`.

    Parameters
    ----------
    name : str
        Full parameter name used in the message (``joint1.k_eq``).
    value : object
        The value given.
    unit : str
        Unit shown in the message (``N·m/rad``); empty for dimensionless values.
    low, high : float, optional
        Bounds; ``None`` means unbounded.
    low_inclusive, high_inclusive : bool
        Whether the bound itself is allowed.

    Examples
    --------
    >>> require_float("joint1.k_eq", -3.0, "N·m/rad", low=0.0)
    Traceback (most recent call last):
    ...
    sea_diagnostics.core.validation.ParameterError: joint1.k_eq must be > 0 N·m/rad, got -3.0

    """
    allowed = describe_range(unit, low, low_inclusive, high, high_inclusive)
    if not _is_number(value) or not math.isfinite(value):
        raise ParameterError(f"{name} must be a finite number {allowed}, got {value!r}")
    value = float(value)
    too_low = low is not None and (value < low or (value == low and not low_inclusive))
    too_high = high is not None and (value > high or (value == high and not high_inclusive))
    if too_low or too_high:
        raise ParameterError(f"{name} must be {allowed}, got {value!r}")
    return value


def require_bool(name: str, value) -> bool:
    """Return ``value`` if it is a bool, else raise :class:`ParameterError`."""
    if not isinstance(value, bool):
        raise ParameterError(f"{name} must be true or false, got {value!r}")
    return value


def require_int(name: str, value, *, low: int) -> int:
    """Return ``value`` if it is an int >= ``low``, else raise :class:`ParameterError`."""
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise ParameterError(f"{name} must be an integer >= {low}, got {value!r}")
    return value


def require_choice(name: str, value, allowed: tuple[str, ...]) -> str:
    """Return ``value`` if it is one of ``allowed``, else raise :class:`ParameterError`."""
    if value not in allowed:
        raise ParameterError(f"{name} must be one of {', '.join(allowed)}; got {value!r}")
    return value


def require_joint_names(value) -> tuple:
    """Return ``value`` as a tuple of distinct non-empty strings, or raise ParameterError."""
    if isinstance(value, str) or not isinstance(value, (list, tuple)) or not value \
            or not all(isinstance(n, str) and n for n in value):
        raise ParameterError(f"joints must be a non-empty list of joint names, got {value!r}")
    if len(set(value)) != len(value):
        raise ParameterError(f"joints must not repeat a name, got {list(value)!r}")
    return tuple(value)


ROS_NODE_PARAMETERS = ("use_sim_time", "start_type_description_service")
"""Parameters every rclpy node may carry; a parameter file may set them beside the node's own."""


def refuse_unknown(flat: Mapping, known, joints, what: str) -> None:
    """Raise ParameterError for a key of ``flat`` that is neither known nor under a joint."""
    for key in flat:
        head = key.split(".", 1)[0]
        if key in known or key in ROS_NODE_PARAMETERS or head in joints \
                or head == "qos_overrides":
            continue
        raise ParameterError(f"{key} is not a {what} parameter; allowed: "
                             f"{', '.join(sorted(known))} and <joint>.*")


def flatten(mapping: Mapping, prefix: str = "") -> dict:
    """
    Flatten nested mappings into one level with dotted keys; dotted keys pass unchanged.

    Examples
    --------
    >>> flatten({"j1": {"threshold": {"torsional_spring": 12.0}}})
    {'j1.threshold.torsional_spring': 12.0}

    """
    flat = {}
    for key, value in mapping.items():
        full = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flatten(value, full + "."))
        else:
            flat[full] = value
    return flat


def split_prefix(flat: Mapping, prefix: str) -> dict:
    """Return the entries of ``flat`` under ``prefix.``, with the prefix removed."""
    head = prefix + "."
    return {k[len(head):]: v for k, v in flat.items() if k.startswith(head)}
