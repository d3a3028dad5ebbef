"""Validated, immutable monitor parameters built from plain mappings.

The mappings are shaped like the ``ros__parameters`` section of the monitor's per-joint YAML
(DESIGN section 5): node-wide keys at the top level, one nested mapping per joint. Dotted keys
(``joint1.threshold.torsional_spring``), as rclpy reports parameters, are accepted too.

Every error is a :class:`ParameterError` whose message names the parameter, the value given and
what is allowed, e.g. ``joint1.k_eq must be > 0 N·m/rad, got -3.0``.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

CONSTRAINTS = ("torsional_spring", "joint_dynamics", "electrical_motor")
"""Names of the three constraints, eqs. (12), (13), (14)."""

RESIDUAL_UNITS = MappingProxyType(
    {"torsional_spring": "N·m", "joint_dynamics": "N·m", "electrical_motor": "V"}
)
"""Unit of each constraint's residual and threshold."""

FILTER_MODES = ("abs_then_filter", "filter_then_abs")
VELOCITY_SOURCES = ("differentiate", "measured")


class ParameterError(ValueError):
    """A parameter value that is missing, of the wrong type or out of its allowed range."""


# --------------------------------------------------------------------------------------------
# Generic checks. Each returns the converted value or raises ParameterError naming `name`.


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def require_float(name: str, value, unit: str, *, low: float | None = None,
                  low_inclusive: bool = False, high: float | None = None,
                  high_inclusive: bool = True) -> float:
    """Return ``value`` as a finite float within the bounds, or raise :class:`ParameterError`.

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
    """
    allowed = _describe_range(unit, low, low_inclusive, high, high_inclusive)
    if not _is_number(value) or not math.isfinite(value):
        raise ParameterError(f"{name} must be a finite number {allowed}, got {value!r}")
    value = float(value)
    too_low = low is not None and (value < low or (value == low and not low_inclusive))
    too_high = high is not None and (value > high or (value == high and not high_inclusive))
    if too_low or too_high:
        raise ParameterError(f"{name} must be {allowed}, got {value!r}")
    return value


def _describe_range(unit, low, low_inclusive, high, high_inclusive) -> str:
    suffix = f" {unit}" if unit else ""
    parts = []
    if low is not None:
        parts.append(f"{'>=' if low_inclusive else '>'} {low:g}{suffix}")
    if high is not None:
        parts.append(f"{'<=' if high_inclusive else '<'} {high:g}{suffix}")
    return " and ".join(parts) if parts else (f"in{suffix}" if suffix else "")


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


# Parameters every rclpy node may carry; a parameter file may set them beside the node's own.
ROS_NODE_PARAMETERS = ("use_sim_time", "start_type_description_service")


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
    """Flatten nested mappings into one level with dotted keys.

    ``{"j1": {"threshold": {"torsional_spring": 12.0}}}`` becomes
    ``{"j1.threshold.torsional_spring": 12.0}``; dotted keys pass through unchanged.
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


# --------------------------------------------------------------------------------------------

# (key, unit, lower bound, lower bound allowed, default or None when required)
_JOINT_FLOATS = (
    ("gear_ratio", "", 0.0, False, None),
    ("k_eq", "N·m/rad", 0.0, False, None),
    ("k_sea", "N·m/rad", 0.0, False, None),
    ("inertia", "kg·m²", 0.0, False, None),
    ("damping", "N·m·s/rad", 0.0, True, None),
    ("k_t", "N·m/A", 0.0, False, None),
    ("resistance", "Ω", 0.0, False, None),
    ("inductance", "H", 0.0, True, 0.0),
    ("k_e", "V·s/rad", 0.0, False, None),
)
_JOINT_KEYS = {k for k, *_ in _JOINT_FLOATS} | {"constraints", "velocity_source"} | {
    f"threshold.{c}" for c in CONSTRAINTS}


@dataclass(frozen=True)
class JointParams:
    """Model parameters and thresholds of one SEA joint (DESIGN section 5).

    Attributes
    ----------
    name : str
        Joint name, as in ``JointState.name``.
    gear_ratio : float
        G_r, motor angle over gearbox output angle (dimensionless, > 0).
    k_eq : float
        K_eq, stiffness of spring and gear train in series, eq. (3) [N·m/rad].
    k_sea : float
        K_SEA, stiffness of the series spring, eqs. (4)-(8) [N·m/rad].
    inertia : float
        J, inertia of rotor and gearbox seen at the gearbox output [kg·m²].
    damping : float
        B, viscous damping seen at the gearbox output [N·m·s/rad].
    k_t : float
        K_T, motor torque constant [N·m/A].
    resistance : float
        R, motor terminal resistance [Ω].
    inductance : float
        L, motor inductance [H]; 0 gives eq. (11) instead of eq. (10).
    k_e : float
        K_e, back-EMF constant on the motor side [V·s/rad].
    constraints : tuple of str
        Enabled constraints, a subset of :data:`CONSTRAINTS`, in that order.
    thresholds : Mapping[str, float]
        Threshold of each enabled constraint, in :data:`RESIDUAL_UNITS`.
    velocity_source : str
        ``differentiate`` (dtheta_m from a filtered differentiator of theta_m) or ``measured``
        (dtheta_m from ``motor_states.velocity``).
    """

    name: str
    gear_ratio: float
    k_eq: float
    k_sea: float
    inertia: float
    damping: float
    k_t: float
    resistance: float
    k_e: float
    inductance: float = 0.0
    constraints: tuple = CONSTRAINTS
    thresholds: Mapping = field(default_factory=lambda: MappingProxyType({}))
    velocity_source: str = "differentiate"

    @classmethod
    def from_mapping(cls, name: str, mapping: Mapping) -> "JointParams":
        """Build and validate the parameters of joint ``name``.

        Parameters
        ----------
        name : str
            Joint name; also the prefix used in error messages.
        mapping : Mapping
            The joint's section of the YAML, nested (``threshold: {torsional_spring: 12}``) or
            with dotted keys (``threshold.torsional_spring``).

        Raises
        ------
        ParameterError
            For a missing, unknown or out-of-range parameter.
        """
        if not isinstance(name, str) or not name:
            raise ParameterError(f"joint names must be non-empty strings, got {name!r}")
        flat = flatten(mapping)
        unknown = sorted(set(flat) - _JOINT_KEYS)
        if unknown:
            raise ParameterError(
                f"{name}.{unknown[0]} is not a joint parameter; allowed: "
                f"{', '.join(sorted(_JOINT_KEYS))}")
        values = {}
        for key, unit, low, low_inclusive, default in _JOINT_FLOATS:
            if key not in flat:
                if default is None:
                    raise ParameterError(
                        f"{name}.{key} is missing; it must be a number "
                        f"{_describe_range(unit, low, low_inclusive, None, True)}")
                values[key] = default
                continue
            values[key] = require_float(f"{name}.{key}", flat[key], unit,
                                        low=low, low_inclusive=low_inclusive)
        constraints = flat.get("constraints", list(CONSTRAINTS))
        if isinstance(constraints, str) or not isinstance(constraints, (list, tuple)) \
                or not constraints:
            raise ParameterError(
                f"{name}.constraints must be a non-empty list of {', '.join(CONSTRAINTS)}; "
                f"got {constraints!r}")
        for c in constraints:
            require_choice(f"{name}.constraints", c, CONSTRAINTS)
        if len(set(constraints)) != len(constraints):
            raise ParameterError(f"{name}.constraints must not repeat a constraint, "
                                 f"got {list(constraints)!r}")
        enabled = tuple(c for c in CONSTRAINTS if c in constraints)
        thresholds = {}
        for c in enabled:
            key = f"threshold.{c}"
            if key not in flat:
                raise ParameterError(
                    f"{name}.{key} is missing; it must be a number > 0 {RESIDUAL_UNITS[c]}")
            thresholds[c] = require_float(f"{name}.{key}", flat[key], RESIDUAL_UNITS[c],
                                          low=0.0)
        velocity_source = require_choice(f"{name}.velocity_source",
                                         flat.get("velocity_source", "differentiate"),
                                         VELOCITY_SOURCES)
        return cls(name=name, constraints=enabled, thresholds=MappingProxyType(thresholds),
                   velocity_source=velocity_source, **values)


_SETTINGS_SPEC = {
    # key: (default, checker)
    "sample_rate_hz": 1000.0,
    "filter.cutoff_hz": 5.0,
    "filter.mode": "abs_then_filter",
    "differentiator.cutoff_hz": 100.0,
    "warn_fraction": 0.8,
    "latch_faults": True,
    "min_violation_s": 0.0,
    "max_bridged_gap_s": 0.02,
    "stale_timeout_s": 0.5,
    "stale_is_fault": True,
    "sync_tolerance_s": 0.0005,
    "diagnostic_period_s": 0.5,
    "qos_depth": 100,
    "residual_decimation": 10,
}


@dataclass(frozen=True)
class MonitorSettings:
    """Node-wide settings of the monitor (DESIGN section 5).

    Attributes
    ----------
    sample_rate_hz : float
        Nominal sample rate at which the filters are discretised [Hz].
    filter_cutoff_hz : float
        Cutoff of the 2nd-order Butterworth residual filter, eqs. (12)-(14) [Hz].
    filter_mode : str
        ``abs_then_filter`` (the paper: e = LPF{|r|}) or ``filter_then_abs`` (e = |LPF{r}|).
    differentiator_cutoff_hz : float
        Cutoff of the first-order low-pass in the electrical constraint's differentiator [Hz].
    warn_fraction : float
        WARN when the filtered residual exceeds this fraction of the threshold, in (0, 1].
    latch_faults : bool
        Keep a fault raised until reset, even after the residual is back under threshold.
    min_violation_s : float
        Minimum time the filtered residual must stay above threshold before a fault [s].
    max_bridged_gap_s : float
        Missing samples up to this long are bridged by linear interpolation; a longer gap
        restarts the filters with a warm-up [s].
    stale_timeout_s, stale_is_fault, sync_tolerance_s, diagnostic_period_s, qos_depth,
    residual_decimation
        Used by the ROS node only (see the README).
    """

    sample_rate_hz: float = 1000.0
    filter_cutoff_hz: float = 5.0
    filter_mode: str = "abs_then_filter"
    differentiator_cutoff_hz: float = 100.0
    warn_fraction: float = 0.8
    latch_faults: bool = True
    min_violation_s: float = 0.0
    max_bridged_gap_s: float = 0.02
    stale_timeout_s: float = 0.5
    stale_is_fault: bool = True
    sync_tolerance_s: float = 0.0005
    diagnostic_period_s: float = 0.5
    qos_depth: int = 100
    residual_decimation: int = 10

    @classmethod
    def from_mapping(cls, mapping: Mapping) -> "MonitorSettings":
        """Build and validate the node-wide settings; absent keys take their defaults.

        Raises
        ------
        ParameterError
            For an out-of-range or wrongly typed value.
        """
        flat = flatten(mapping)
        get = {k: flat.get(k, d) for k, d in _SETTINGS_SPEC.items()}
        fs = require_float("sample_rate_hz", get["sample_rate_hz"], "Hz", low=0.0)
        nyquist = fs / 2.0
        return cls(
            sample_rate_hz=fs,
            filter_cutoff_hz=require_float("filter.cutoff_hz", get["filter.cutoff_hz"], "Hz",
                                           low=0.0, high=nyquist, high_inclusive=False),
            filter_mode=require_choice("filter.mode", get["filter.mode"], FILTER_MODES),
            differentiator_cutoff_hz=require_float(
                "differentiator.cutoff_hz", get["differentiator.cutoff_hz"], "Hz", low=0.0,
                high=nyquist, high_inclusive=False),
            warn_fraction=require_float("warn_fraction", get["warn_fraction"], "", low=0.0,
                                        high=1.0),
            latch_faults=require_bool("latch_faults", get["latch_faults"]),
            min_violation_s=require_float("min_violation_s", get["min_violation_s"], "s",
                                          low=0.0, low_inclusive=True),
            max_bridged_gap_s=require_float("max_bridged_gap_s", get["max_bridged_gap_s"], "s",
                                            low=0.0, low_inclusive=True),
            stale_timeout_s=require_float("stale_timeout_s", get["stale_timeout_s"], "s",
                                          low=0.0),
            stale_is_fault=require_bool("stale_is_fault", get["stale_is_fault"]),
            sync_tolerance_s=require_float("sync_tolerance_s", get["sync_tolerance_s"], "s",
                                           low=0.0, low_inclusive=True),
            diagnostic_period_s=require_float("diagnostic_period_s",
                                              get["diagnostic_period_s"], "s", low=0.0),
            qos_depth=require_int("qos_depth", get["qos_depth"], low=1),
            residual_decimation=require_int("residual_decimation", get["residual_decimation"],
                                            low=1),
        )


@dataclass(frozen=True)
class MonitorConfig:
    """Everything one monitor needs: node-wide settings and the joints in order."""

    settings: MonitorSettings
    joints: tuple

    @classmethod
    def from_mapping(cls, mapping: Mapping) -> "MonitorConfig":
        """Build from a ``ros__parameters`` mapping with a ``joints`` list.

        Raises
        ------
        ParameterError
            For any bad value, the first one found.
        """
        flat = flatten(mapping)
        names = require_joint_names(flat.get("joints"))
        refuse_unknown(flat, set(_SETTINGS_SPEC) | {"joints"}, names, "monitor")
        settings = MonitorSettings.from_mapping(
            {k: v for k, v in flat.items() if k in _SETTINGS_SPEC})
        joints = tuple(JointParams.from_mapping(n, split_prefix(flat, n)) for n in names)
        return cls(settings=settings, joints=joints)


_SETTING_DOCS = {
    "sample_rate_hz": ("Hz", "> 0", "nominal sample rate; the filters are discretised at it"),
    "filter.cutoff_hz": ("Hz", "> 0 and < sample_rate_hz / 2", "residual low-pass cutoff"),
    "filter.mode": ("", " | ".join(FILTER_MODES), "residual evaluation, eqs. (12)-(14)"),
    "differentiator.cutoff_hz": ("Hz", "> 0 and < sample_rate_hz / 2",
                                 "band limit of the differentiator in the electrical constraint"),
    "warn_fraction": ("", "> 0 and <= 1", "WARN above this fraction of the threshold"),
    "latch_faults": ("", "true | false", "keep faults until ~/reset_faults"),
    "min_violation_s": ("s", ">= 0", "how long a violation must last before a fault"),
    "max_bridged_gap_s": ("s", ">= 0", "missing samples up to this long are interpolated"),
    "stale_timeout_s": ("s", "> 0", "no input for this long is STALE"),
    "stale_is_fault": ("", "true | false", "a stale input raises sensor_fault (fail-safe)"),
    "sync_tolerance_s": ("s", ">= 0", "stamps this close belong to one sample"),
    "diagnostic_period_s": ("s", "> 0", "period of /diagnostics and of sensor_fault"),
    "qos_depth": ("", "integer >= 1", "depth of the input subscriptions"),
    "residual_decimation": ("", "integer >= 1", "publish every n-th sample on ~/residuals"),
}


def monitor_parameter_table(joints) -> dict:
    """Every monitor parameter for ``joints``: name -> (default, description, allowed).

    ``default`` is ``None`` where the parameter is required.
    """
    table = {"joints": (list(joints), "names of the monitored joints", "non-empty, distinct")}
    for key, default in _SETTINGS_SPEC.items():
        unit, allowed, doc = _SETTING_DOCS[key]
        table[key] = (default, f"{doc}{f' [{unit}]' if unit else ''}", allowed)
    for j in joints:
        for key, unit, low, low_inclusive, default in _JOINT_FLOATS:
            table[f"{j}.{key}"] = (default, f"{key} of {j} [{unit or '-'}]",
                                   _describe_range(unit, low, low_inclusive, None, True))
        table[f"{j}.constraints"] = (list(CONSTRAINTS), f"enabled constraints of {j}",
                                     "non-empty subset of " + ", ".join(CONSTRAINTS))
        table[f"{j}.velocity_source"] = ("differentiate", f"source of dtheta_m for {j}",
                                         " | ".join(VELOCITY_SOURCES))
        for c in CONSTRAINTS:
            table[f"{j}.threshold.{c}"] = (None, f"threshold of {c} for {j} "
                                                 f"[{RESIDUAL_UNITS[c]}]",
                                           f"> 0 {RESIDUAL_UNITS[c]}")
    return table
