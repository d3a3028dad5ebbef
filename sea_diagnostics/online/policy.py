"""
What a running monitor accepts as a parameter change, and what each change does to detection.

A monitor exists so that a safety controller can stop the robot when a sensor lies; a process
that can raise its thresholds or switch its constraints off can blind it. So a change is judged
by what it does to whether a fault is raised (:func:`direction`):

- ``neutral``: it cannot change a fault (the diagnostics' period, the residual topic's
  decimation, the WARN fraction);
- ``tighter``: it can only make detection stricter (a lower threshold or threshold gain, a
  lower CUSUM drift or sigma (each sample's evidence weighs more), a
  constraint enabled, a shorter stale timeout or minimum violation time, a longer reset hold,
  latching or the stale fail-safe switched on);
- ``looser``: the reverse of a tighter change;
- ``undetermined``: neither can be said (a model parameter, a filter, the tracking, a
  constraint swapped for another, the evaluation, a CUSUM's threshold, mean or whitening):
  it may loosen detection.

The runtime-change policy (``runtime_change_policy``, read-only, :data:`POLICIES`) then decides
(:func:`review`): ``locked`` (the default) refuses every change that is not neutral,
``tighten_only`` accepts neutral and tighter ones, ``open`` (commissioning) accepts all. Pure
logic on flat parameter names and values, as rclpy hands them over.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..core.params import RUNTIME_CHANGE_POLICIES

__all__ = ["Change", "DIRECTIONS", "LOOSENING", "NEUTRAL_KEYS", "POLICIES", "POLICY_PARAM",
           "direction", "describe", "review"]

POLICY_PARAM = "runtime_change_policy"
"""Name of the read-only parameter that chooses the policy."""

POLICIES = RUNTIME_CHANGE_POLICIES
"""The runtime-change policies, strictest first; ``locked`` is the default."""

DIRECTIONS = ("neutral", "tighter", "looser", "undetermined")
"""What a change does to detection."""

LOOSENING = ("looser", "undetermined")
"""Directions that may make detection less strict."""

NEUTRAL_KEYS = frozenset({"diagnostic_period_s", "residual_decimation", "warn_fraction"})
"""Node-wide keys whose value cannot decide whether a fault is raised."""

# (not cusum.threshold: a lower h raises a fault sooner, but its cap 2 h, lower too, lets a
# fault that went clear sooner)
_LOWER_IS_TIGHTER = ("threshold.", "threshold_gain.", "frozen.motion.", "cusum.sigma.",
                     "cusum.drift.")
_LOWER_IS_TIGHTER_KEYS = frozenset({"stale_timeout_s", "min_violation_s"})
_TRUE_IS_TIGHTER_KEYS = frozenset({"latch_faults", "stale_is_fault"})
_HIGHER_IS_TIGHTER_KEYS = frozenset({"reset_hold_s"})
_HIGHER_IS_TIGHTER = ("frozen.tolerance.",)  # more readings count as repeats


@dataclass(frozen=True)
class Change:
    """One parameter's change: full name, old and new values, and its :data:`DIRECTIONS`."""

    name: str
    old: object
    new: object
    direction: str


def _key(name: str, joints) -> str:
    """Return the parameter's key without its ``<joint>.`` prefix."""
    head, _, rest = name.partition(".")
    return rest if rest and head in joints else name


def direction(name: str, old, new, joints=()) -> str:
    """
    Return what changing parameter ``name`` from ``old`` to ``new`` does to detection.

    Parameters
    ----------
    name : str
        Full parameter name (``elbow.threshold.joint_dynamics``, ``stale_timeout_s``).
    old, new : object
        The values, as rclpy holds them (numbers, booleans, strings, lists).
    joints : collection of str
        The monitor's joint names, to strip from per-joint names.

    Returns
    -------
    str
        One of :data:`DIRECTIONS`.

    Examples
    --------
    >>> direction("elbow.threshold.torsional_spring", 12.0, 1e9, ["elbow"])
    'looser'
    >>> direction("elbow.constraints", ["joint_dynamics"],
    ...           ["torsional_spring", "joint_dynamics"], ["elbow"])
    'tighter'
    >>> direction("elbow.k_eq", 4583.7, 5729.6, ["elbow"])
    'undetermined'

    """
    if old == new:
        return "neutral"
    key = _key(name, joints)
    if key in NEUTRAL_KEYS:
        return "neutral"
    if key.startswith("frozen.max_repeats."):  # 0: not checked, as if never frozen
        return _ordered(*(math.inf if v == 0 else v for v in (old, new)), lower_is_tighter=True)
    if key.startswith(_LOWER_IS_TIGHTER) or key in _LOWER_IS_TIGHTER_KEYS:
        return _ordered(old, new, lower_is_tighter=True)
    if key in _HIGHER_IS_TIGHTER_KEYS or key.startswith(_HIGHER_IS_TIGHTER):
        return _ordered(old, new, lower_is_tighter=False)
    if key in _TRUE_IS_TIGHTER_KEYS:
        return _ordered(bool(old) if old is not None else None,
                        bool(new) if new is not None else None, lower_is_tighter=False)
    if key == "constraints":
        before, after = set(old or ()), set(new or ())
        if after > before:
            return "tighter"
        if after < before:
            return "looser"
    return "undetermined"


def _ordered(old, new, lower_is_tighter: bool) -> str:
    try:
        lower = new < old
    except TypeError:  # a value not set, or not a number: nothing can be said
        return "undetermined"
    if new == old:
        return "neutral"
    return "tighter" if lower == lower_is_tighter else "looser"


def describe(change: Change) -> str:
    """Return ``name: old -> new (direction)``, for logs, reasons and diagnostics."""
    return f"{change.name}: {change.old!r} -> {change.new!r} ({change.direction})"


def review(policy: str, changes) -> tuple[bool, str]:
    """
    Decide whether ``policy`` accepts ``changes`` (a list of :class:`Change`) as a whole.

    Returns
    -------
    (bool, str)
        Accepted, and the reason of a refusal (empty when accepted). One refused change refuses
        the whole set, as rclpy applies a set of parameters atomically.

    Raises
    ------
    ValueError
        For a policy not in :data:`POLICIES`.

    """
    if policy not in POLICIES:
        raise ValueError(f"{POLICY_PARAM} must be one of {', '.join(POLICIES)}, got {policy!r}")
    if policy == "open":
        return True, ""
    allowed = ("neutral",) if policy == "locked" else ("neutral", "tighter")
    refused = [c for c in changes if c.direction not in allowed]
    if not refused:
        return True, ""
    what = ("only changes that cannot decide a fault are accepted" if policy == "locked"
            else "only changes that make detection stricter are accepted")
    return False, (f"refused by {POLICY_PARAM} {policy} ({what}): "
                   + "; ".join(describe(c) for c in refused))
