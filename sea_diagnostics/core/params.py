"""
The monitor's parameters: validated, immutable, each defined once.

The mappings are shaped like the ``ros__parameters`` section of the monitor's YAML
(``docs/parameters.md``): node-wide keys at the top level, one nested mapping per joint.
Dotted keys (``joint1.threshold.torsional_spring``), as rclpy reports parameters, are accepted
too. Every field declared with :func:`~.spec.parameter` is a parameter: its key, type,
default, unit, bounds and description are written there and nowhere else.

Every error is a :class:`~.validation.ParameterError` whose message names the parameter, the
value given and what is allowed, e.g. ``joint1.k_eq must be > 0 N·m/rad, got -3.0``.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

from .signals import SENSORS
from .spec import REQUIRED, Param, build, keys_of, parameter, params_of
from .validation import (ParameterError, flatten, refuse_unknown, require_choice,
                         require_joint_names, split_prefix)

__all__ = ["CONSTRAINTS", "CusumParams", "EVALUATIONS", "EXCITATION", "FILTER_MODES",
           "GAIN_UNITS", "JOINTS_PARAM", "JointParams", "MonitorConfig", "MonitorSettings",
           "PAPER_CONSTRAINTS", "READS", "RESIDUAL_UNITS",
           "RUNTIME_CHANGE_POLICIES",
           "TRANSMISSIONS", "VELOCITY_SOURCES", "cusum_params", "monitor_parameters",
           "threshold_param"]

PAPER_CONSTRAINTS = ("torsional_spring", "joint_dynamics", "electrical_motor")
"""The paper's three constraints, eqs. (12), (13), (14): enabled by default."""
CONSTRAINTS = PAPER_CONSTRAINTS + ("motor_dynamics", "motor_velocity")
"""Every constraint: the paper's three, then two for isolation (``docs/method.md``)."""

RESIDUAL_UNITS = MappingProxyType(
    {"torsional_spring": "N·m", "joint_dynamics": "N·m", "electrical_motor": "V",
     "motor_dynamics": "N·m", "motor_velocity": "rad/s"}
)
"""Unit of each constraint's residual and threshold."""

EXCITATION = MappingProxyType(
    {"torsional_spring": "tau_sea", "joint_dynamics": "tau_sea", "electrical_motor": "i_m",
     "motor_dynamics": "tau_sea", "motor_velocity": "dtheta_m"}
)
"""
The signal each constraint's threshold may scale with: what its main parameters multiply.

A relative error of ``K_eq`` leaves that share of ``tau_sea`` in the spring's residual, one of
``K_T G_r`` that share of the motor torque (``tau_sea`` when the joint is not accelerating
hard) in the dynamics', and an error of ``R`` that many volts per ampere of ``i_m`` in the
electrical one; a scale error of the velocity sensor that share of ``dtheta_m``.
"""
GAIN_UNITS = MappingProxyType(
    {"torsional_spring": "N·m/N·m", "joint_dynamics": "N·m/N·m", "electrical_motor": "Ω",
     "motor_dynamics": "N·m/N·m", "motor_velocity": "(rad/s)/(rad/s)"}
)
"""Unit of ``threshold_gain.<constraint>``: the residual's per unit of its excitation."""

FILTER_MODES = ("abs_then_filter", "filter_then_abs")
EVALUATIONS = ("lowpass", "cusum", "both")
"""How a constraint's residual is evaluated: the paper's low-pass and threshold, a CUSUM, or
both side by side (a fault when either is over its limit)."""
RUNTIME_CHANGE_POLICIES = ("locked", "tighten_only", "open")
"""The node's runtime-change policies, strictest first (:mod:`~..online.policy`)."""
VELOCITY_SOURCES = ("differentiate", "measured")
MAX_SPRING_TERMS = 4
"""The most terms beyond the linear one a spring characteristic may have (degree 5)."""
TRANSMISSIONS = ("series_elastic", "rigid")

READS = MappingProxyType({
    "torsional_spring": ("gear_ratio", "k_eq"),
    "joint_dynamics": ("gear_ratio", "k_sea", "inertia", "damping", "k_t"),
    "electrical_motor": ("resistance", "k_e"),
    "motor_dynamics": ("gear_ratio", "inertia", "damping", "k_t"),
    "motor_velocity": (),
})
"""The required model parameters each constraint reads; the others need not be given."""


def threshold_param(constraint: str) -> Param:
    """Define ``threshold.<constraint>``, required when the constraint is enabled."""
    return Param(f"threshold.{constraint}", "float", REQUIRED,
                 f"threshold of {constraint}; required when it is enabled (with evaluation "
                 f"cusum, the residual's scale isolation compares mismatches with)",
                 RESIDUAL_UNITS[constraint], low=0.0)


def cusum_params(constraint: str) -> tuple:
    """
    Define ``evaluation.<constraint>`` and the ``cusum.*.<constraint>`` parameters.

    ``cusum.threshold`` and ``cusum.sigma`` are required when the evaluation is ``cusum``
    (:mod:`~.sequential`); the others have defaults.
    """
    unit = RESIDUAL_UNITS[constraint]
    when = f"; required when evaluation.{constraint} is cusum or both"
    return (
        Param(f"evaluation.{constraint}", "choice", "lowpass",
              f"how {constraint}'s residual is evaluated: the paper's low-pass and threshold, "
              f"a CUSUM on the whitened residual, or both (a fault when either is over)",
              choices=EVALUATIONS),
        Param(f"cusum.threshold.{constraint}", "float", REQUIRED,
              f"h, the CUSUM's decision threshold in healthy standard deviations{when}",
              low=0.0),
        Param(f"cusum.sigma.{constraint}", "float", REQUIRED,
              f"standard deviation of the healthy whitened residual{when}", unit, low=0.0),
        Param(f"cusum.mean.{constraint}", "float", 0.0,
              "mean of the healthy whitened residual", unit),
        Param(f"cusum.drift.{constraint}", "float", 0.25,
              "k, subtracted from each normalised sample: half the shift detected fastest, "
              "in standard deviations", low=0.0),
        Param(f"cusum.whitening.{constraint}", "float_list", (),
              "a_1 ... a_p: the residual r_k - a_1 r_(k-1) - ... - a_p r_(k-p) is the "
              "whitened one; empty: r itself"),
    )


@dataclass(frozen=True)
class CusumParams:
    """
    The CUSUM evaluation of one constraint (:mod:`~.sequential`), as ``cusum.*.<c>`` give it.

    Attributes
    ----------
    threshold : float
        ``h`` [healthy SDs].
    sigma, mean : float
        SD and mean of the healthy whitened residual [the residual's unit].
    drift : float
        ``k`` [SDs].
    whitening : tuple of float
        ``a_1 ... a_p``.
    beside : bool
        Whether the low-pass evaluation runs beside it (``evaluation.<c>: both``).

    """

    threshold: float
    sigma: float
    mean: float = 0.0
    drift: float = 0.25
    whitening: tuple = ()
    beside: bool = False


def _cusum_of(name: str, constraint: str, flat: Mapping, enabled) -> CusumParams | None:
    """Validate ``constraint``'s evaluation parameters; its CusumParams when it is a CUSUM."""
    params = cusum_params(constraint)
    values = {}
    for p in params:
        if p.key in flat:
            values[p.key] = p.check(flat[p.key], f"{name}.{p.key}")
    evaluation = values.get(params[0].key, "lowpass")
    if evaluation == "lowpass" or constraint not in enabled:
        return None
    for p in params[1:3]:
        if p.key not in values:
            raise ParameterError(p.missing_message(f"{name}.{p.key}"))
    a = values.get(params[5].key, ())
    if a and not 1.0 - sum(a) > 0.0:
        raise ParameterError(
            f"{name}.{params[5].key} must pass a constant shift of the residual through "
            f"(1 - sum of the coefficients > 0), got a sum of {sum(a):.6g}")
    return CusumParams(threshold=values[params[1].key], sigma=values[params[2].key],
                       mean=values.get(params[3].key, 0.0),
                       drift=values.get(params[4].key, 0.25), whitening=tuple(a),
                       beside=evaluation == "both")


@dataclass(frozen=True)
class JointParams:
    """
    Model parameters and thresholds of one SEA joint.

    Attributes
    ----------
    name : str
        Joint name, as in ``JointState.name``.
    gear_ratio, k_eq, k_sea, inertia, damping, k_t, resistance, inductance, k_e : float
        The model parameters; see their definitions below (and ``docs/parameters.md``).
    coulomb_friction, coulomb_velocity_rad_s, backlash_rad, ripple_cycles_per_rev, \
ripple_sin, ripple_cos : float
        The optional terms beyond the paper's model: dry friction and torque ripple in the
        joint dynamics, the gear train's lost motion in the spring; 0: off.
    spring_terms : tuple of float
        ``c_2 ... c_n`` [N·m/rad^k]: the spring characteristic's terms beyond ``k_eq``
        (:func:`~.constraints.spring_torque`); empty: linear.
    spring_range_rad : tuple of float
        ``(low, high)`` [rad]: the deflections the characteristic was calibrated over
        (:class:`~.constraints.TorsionalSpring`); empty: no range.
    constraints : tuple of str
        Enabled constraints, a subset of :data:`CONSTRAINTS`, in that order; by default
        the paper's three (:data:`PAPER_CONSTRAINTS`).
    thresholds : Mapping[str, float]
        Threshold of each enabled constraint, in :data:`RESIDUAL_UNITS`: the base of
        ``threshold + threshold_gain x LPF{|excitation|}`` (:data:`EXCITATION`).
    cusum : Mapping[str, CusumParams]
        The enabled constraints whose ``evaluation.<c>`` is ``cusum`` or ``both``, and the
        CUSUM's parameters.
    threshold_gain_torsional_spring, threshold_gain_joint_dynamics, \
threshold_gain_electrical_motor, threshold_gain_motor_dynamics, \
threshold_gain_motor_velocity : float
        How the threshold grows with the excitation (:attr:`threshold_gains`); 0: a fixed
        threshold, as in the paper.
    resistance_tracking_s, resistance_min_ratio, resistance_max_ratio, \
resistance_tracking_current_a : float
        Slow tracking of the winding resistance in the electrical constraint (0 s: off), the
        physical range of the tracked value relative to ``resistance``, and the current below
        which the estimate relaxes back to ``resistance``.
    velocity_source : str
        ``differentiate`` (dtheta_m from a filtered differentiator of theta_m) or ``measured``
        (dtheta_m from ``motor_states.velocity``).
    transmission : str
        ``series_elastic`` (the paper's joint) or ``rigid`` (a gearbox with a torque sensor at
        its output, no series spring: ``k_sea`` is infinite, ``theta_l`` is the gearbox output
        angle, and ``torsional_spring`` cannot be enabled).

    A model parameter that no enabled constraint reads (:data:`READS`) need not be given; it
    is NaN then (``k_sea`` of a rigid joint is inf).

    """

    name: str
    gear_ratio: float = parameter(description="G_r, motor angle over gearbox output angle",
                                  low=0.0)
    k_eq: float = parameter(description="K_eq, stiffness of spring and gear train in series, "
                                        "eq. (3)", unit="N·m/rad", low=0.0)
    k_sea: float = parameter(description="K_SEA, stiffness of the series spring, eqs. (4)-(8); "
                                         "not given for a rigid joint",
                             unit="N·m/rad", low=0.0)
    inertia: float = parameter(description="J, inertia of rotor and gearbox at the gearbox "
                                           "output", unit="kg·m²", low=0.0)
    damping: float = parameter(description="B, viscous damping at the gearbox output",
                               unit="N·m·s/rad", low=0.0, low_inclusive=True)
    k_t: float = parameter(description="K_T, motor torque constant", unit="N·m/A", low=0.0)
    resistance: float = parameter(description="R, motor terminal resistance", unit="Ω",
                                  low=0.0)
    k_e: float = parameter(description="K_e, back-EMF constant on the motor side",
                           unit="V·s/rad", low=0.0)
    inductance: float = parameter(0.0, description="L, motor inductance; 0 gives eq. (11) "
                                                   "instead of eq. (10)", unit="H", low=0.0,
                                  low_inclusive=True)
    coulomb_friction: float = parameter(0.0, unit="N·m", low=0.0, low_inclusive=True,
                                        description="F_c, Coulomb friction at the gearbox "
                                                    "output in the joint dynamics; 0: none, "
                                                    "as in the paper")
    coulomb_velocity_rad_s: float = parameter(0.01, unit="rad/s", low=0.0,
                                              description="w_c, the gearbox output velocity "
                                                          "over which the friction changes "
                                                          "sign (F_c tanh(w / w_c))")
    backlash_rad: float = parameter(0.0, unit="rad", low=0.0, low_inclusive=True,
                                    description="b, total lost motion of the gear train at its "
                                                "output, a dead zone of the deflection in the "
                                                "spring constraint; 0: none, as in the paper")
    spring_terms: tuple = parameter(
        (), key="spring.terms", kind="float_list", unit="N·m/rad^k",
        description="c_2 ... c_n, the spring characteristic beyond K_eq: tau_sea = K_eq d + "
                    "c_2 d^2 + ... + c_n d^n, d the deflection (past the dead zone); at most "
                    f"{MAX_SPRING_TERMS} terms; empty: linear, as the paper's model")
    spring_range_rad: tuple = parameter(
        (), key="spring.range_rad", kind="float_list", unit="rad",
        description="[low, high]: the deflections (past the dead zone) the spring was "
                    "calibrated over; outside them the monitor warns, takes the characteristic "
                    "midway between itself and its tangent at the range's end, and lowers the "
                    "residual by half their difference (a threshold widened by it); empty: no "
                    "range")
    ripple_cycles_per_rev: float = parameter(
        0.0, key="ripple.cycles_per_rev", low=0.0, low_inclusive=True,
        description="n, periods of the motor's torque ripple (cogging, commutation) per motor "
                    "revolution in the joint dynamics; 0: none, as in the paper")
    ripple_sin: float = parameter(0.0, key="ripple.sin", unit="N·m",
                                  description="a, the ripple a sin(n theta_m) + c cos(n "
                                              "theta_m) adds to the motor torque at the "
                                              "gearbox output")
    ripple_cos: float = parameter(0.0, key="ripple.cos", unit="N·m",
                                  description="c, its cosine part")
    constraints: tuple = parameter(PAPER_CONSTRAINTS, kind="choice_list", choices=CONSTRAINTS,
                                   description="the constraints evaluated")
    threshold_gain_torsional_spring: float = parameter(
        0.0, key="threshold_gain.torsional_spring", unit="N·m/N·m", low=0.0,
        low_inclusive=True,
        description="the spring's threshold grows by this times LPF{|tau_sea|}; 0: fixed")
    threshold_gain_joint_dynamics: float = parameter(
        0.0, key="threshold_gain.joint_dynamics", unit="N·m/N·m", low=0.0, low_inclusive=True,
        description="the dynamics' threshold grows by this times LPF{|tau_sea|}; 0: fixed")
    threshold_gain_electrical_motor: float = parameter(
        0.0, key="threshold_gain.electrical_motor", unit="Ω", low=0.0, low_inclusive=True,
        description="the electrical threshold grows by this times LPF{|i_m|}; 0: fixed")
    threshold_gain_motor_dynamics: float = parameter(
        0.0, key="threshold_gain.motor_dynamics", unit="N·m/N·m", low=0.0, low_inclusive=True,
        description="the motor-side dynamics' threshold grows by this times LPF{|tau_sea|}; "
                    "0: fixed")
    threshold_gain_motor_velocity: float = parameter(
        0.0, key="threshold_gain.motor_velocity", unit="(rad/s)/(rad/s)", low=0.0,
        low_inclusive=True,
        description="the velocity check's threshold grows by this times LPF{|dtheta_m|}; "
                    "0: fixed")
    resistance_tracking_s: float = parameter(
        0.0, key="tracking.resistance_time_constant_s", unit="s", low=0.0, low_inclusive=True,
        description="memory of the winding-resistance tracking (minutes: as the winding "
                    "heats); 0: R is fixed")
    resistance_min_ratio: float = parameter(
        0.7, key="tracking.resistance_min_ratio", low=0.0, high=1.0, high_inclusive=True,
        description="lowest tracked R over `resistance` before a winding_resistance fault "
                    "(copper at -55 °C against 20 °C)")
    resistance_max_ratio: float = parameter(
        1.7, key="tracking.resistance_max_ratio", low=1.0, low_inclusive=True,
        description="highest tracked R over `resistance` before a winding_resistance fault "
                    "(copper at 200 °C against 20 °C)")
    resistance_tracking_current_a: float = parameter(
        0.2, key="tracking.min_current_a", unit="A", low=0.0,
        description="RMS current below which the tracked R relaxes to `resistance` rather "
                    "than follow noise")
    thresholds: Mapping = field(default_factory=lambda: MappingProxyType({}))
    cusum: Mapping = field(default_factory=lambda: MappingProxyType({}))
    velocity_source: str = parameter("differentiate", kind="choice", choices=VELOCITY_SOURCES,
                                     description="dtheta_m from a differentiator of theta_m, "
                                                 "or the motor_states velocity")
    transmission: str = parameter("series_elastic", kind="choice", choices=TRANSMISSIONS,
                                  description="the paper's series elastic joint, or a rigid "
                                              "gearbox with an output torque sensor (no "
                                              "spring: k_sea infinite, torsional_spring off)")
    frozen_max_repeats_theta_m: int = parameter(
        0, key="frozen.max_repeats.theta_m", kind="int", low=0, low_inclusive=True,
        description="frozen theta_m: more samples in a row equal to the one before (while the "
                    "spring relation says it moved by frozen.motion.theta_m) is a fault; 0: "
                    "not checked")
    frozen_max_repeats_theta_l: int = parameter(
        0, key="frozen.max_repeats.theta_l", kind="int", low=0, low_inclusive=True,
        description="frozen theta_l: as frozen.max_repeats.theta_m")
    frozen_max_repeats_tau_sea: int = parameter(
        0, key="frozen.max_repeats.tau_sea", kind="int", low=0, low_inclusive=True,
        description="frozen tau_sea: as frozen.max_repeats.theta_m")
    frozen_max_repeats_i_m: int = parameter(
        0, key="frozen.max_repeats.i_m", kind="int", low=0, low_inclusive=True,
        description="frozen i_m: more samples in a row equal to the one before is a fault; 0: "
                    "not checked")
    frozen_max_repeats_v_m: int = parameter(
        0, key="frozen.max_repeats.v_m", kind="int", low=0, low_inclusive=True,
        description="frozen v_m: as frozen.max_repeats.i_m")
    frozen_tolerance_theta_m: float = parameter(
        0.0, key="frozen.tolerance.theta_m", unit="rad", low=0.0, low_inclusive=True,
        description="a reading within this of the one before counts as a repeat (a frozen "
                    "sensor whose last bit flickers, or whose noise collapsed); 0: only "
                    "bit-identical readings; must be 0 with a motion gate")
    frozen_tolerance_theta_l: float = parameter(
        0.0, key="frozen.tolerance.theta_l", unit="rad", low=0.0, low_inclusive=True,
        description="as frozen.tolerance.theta_m")
    frozen_tolerance_tau_sea: float = parameter(
        0.0, key="frozen.tolerance.tau_sea", unit="N·m", low=0.0, low_inclusive=True,
        description="as frozen.tolerance.theta_m")
    frozen_tolerance_i_m: float = parameter(
        0.0, key="frozen.tolerance.i_m", unit="A", low=0.0, low_inclusive=True,
        description="as frozen.tolerance.theta_m")
    frozen_tolerance_v_m: float = parameter(
        0.0, key="frozen.tolerance.v_m", unit="V", low=0.0, low_inclusive=True,
        description="as frozen.tolerance.theta_m")
    frozen_motion_theta_m: float = parameter(
        0.0, key="frozen.motion.theta_m", unit="rad", low=0.0, low_inclusive=True,
        description="repeats of theta_m count only once the value the spring relation gives "
                    "it, G_r (theta_l + tau_sea / K_eq), has moved this far since the reading "
                    "last changed; 0: they always count")
    frozen_motion_theta_l: float = parameter(
        0.0, key="frozen.motion.theta_l", unit="rad", low=0.0, low_inclusive=True,
        description="as frozen.motion.theta_m, of theta_m / G_r - tau_sea / K_eq")
    frozen_motion_tau_sea: float = parameter(
        0.0, key="frozen.motion.tau_sea", unit="N·m", low=0.0, low_inclusive=True,
        description="as frozen.motion.theta_m, of K_eq (theta_m / G_r - theta_l)")

    def __reduce__(self):
        """Pickle as a plain mapping of fields (a mappingproxy does not pickle)."""
        values = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        values["thresholds"] = dict(self.thresholds)
        values["cusum"] = dict(self.cusum)
        return _rebuild_joint, (values,)

    @property
    def frozen_max_repeats(self) -> Mapping:
        """``frozen.max_repeats.<sensor>`` of every sensor [samples]; 0: not checked."""
        return MappingProxyType({s: getattr(self, f"frozen_max_repeats_{s}") for s in SENSORS})

    @property
    def frozen_tolerance(self) -> Mapping:
        """``frozen.tolerance.<sensor>`` of every sensor, in its unit; 0: bit-identical."""
        return MappingProxyType({s: getattr(self, f"frozen_tolerance_{s}") for s in SENSORS})

    @property
    def frozen_motion(self) -> Mapping:
        """``frozen.motion.<sensor>`` of every sensor, in its unit; 0 (and i_m, v_m): none."""
        return MappingProxyType({s: getattr(self, f"frozen_motion_{s}", 0.0) for s in SENSORS})

    @property
    def threshold_gains(self) -> Mapping:
        """``threshold_gain.<constraint>`` of every constraint, in :data:`GAIN_UNITS`."""
        return MappingProxyType({c: getattr(self, f"threshold_gain_{c}") for c in CONSTRAINTS})

    @classmethod
    def from_mapping(cls, name: str, mapping: Mapping) -> "JointParams":
        """
        Build and validate the parameters of joint ``name``.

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
        allowed = set(keys_of(cls)) | {threshold_param(c).key for c in CONSTRAINTS} | {
            p.key for c in CONSTRAINTS for p in cusum_params(c)}
        unknown = sorted(set(flat) - allowed)
        if unknown:
            raise ParameterError(f"{name}.{unknown[0]} is not a joint parameter; allowed: "
                                 f"{', '.join(sorted(allowed))}")
        enabled = _constraints(f"{name}.constraints", flat.get("constraints", PAPER_CONSTRAINTS))
        rigid = flat.get("transmission") == "rigid"
        if rigid and "torsional_spring" in enabled:
            raise ParameterError(f"{name}.constraints must not hold torsional_spring for "
                                 f"transmission rigid: a rigid joint has no series spring; "
                                 f"got {list(flat.get('constraints', PAPER_CONSTRAINTS))!r}")
        if "motor_velocity" in enabled and flat.get("velocity_source") != "measured":
            raise ParameterError(f"{name}.constraints must not hold motor_velocity unless "
                                 f"velocity_source is measured: it checks the measured "
                                 f"dtheta_m against theta_m; got velocity_source "
                                 f"{flat.get('velocity_source', 'differentiate')!r}")
        read = {k for c in enabled for k in READS[c]}
        unused = {k: math.nan for ks in READS.values() for k in ks if k not in read}
        if rigid:
            if "k_sea" in flat:
                raise ParameterError(f"{name}.k_sea must not be given for transmission rigid: "
                                     f"a rigid joint has no series spring; got "
                                     f"{flat['k_sea']!r}")
            unused["k_sea"] = math.inf
        values = build(cls, {k: v for k, v in flat.items() if k != "constraints"}, f"{name}.",
                       unused)
        values["constraints"] = enabled
        if len(values["spring_terms"]) > MAX_SPRING_TERMS:
            raise ParameterError(
                f"{name}.spring.terms must hold at most {MAX_SPRING_TERMS} numbers (c_2 ... "
                f"c_{MAX_SPRING_TERMS + 1}), got {len(values['spring_terms'])}: "
                f"{list(values['spring_terms'])!r}")
        if values["spring_terms"] and rigid:
            raise ParameterError(f"{name}.spring.terms must be empty for transmission rigid: "
                                 f"a rigid joint has no series spring; got "
                                 f"{list(values['spring_terms'])!r}")
        span = list(values["spring_range_rad"])
        if span and (rigid or len(span) != 2 or not all(map(math.isfinite, span))
                     or not span[0] < span[1]):
            raise ParameterError(
                f"{name}.spring.range_rad must be empty or two finite deflections, the lower "
                f"first" + (" (and empty for transmission rigid)" if rigid else "")
                + f"; got {span!r}")
        for s in ("theta_m", "theta_l", "tau_sea"):
            motion = values[f"frozen_motion_{s}"]
            if motion > 0.0 and values[f"frozen_tolerance_{s}"] > 0.0:
                raise ParameterError(
                    f"{name}.frozen.tolerance.{s} must be 0 when frozen.motion.{s} is > 0: "
                    f"while the joint moves slowly a quantised reading changes by steps "
                    f"within the tolerance, and would look frozen; got "
                    f"{values[f'frozen_tolerance_{s}']!r}")
            if motion > 0.0 and (rigid and s == "tau_sea"
                                 or not rigid and "torsional_spring" not in enabled):
                raise ParameterError(
                    f"{name}.frozen.motion.{s} must be 0 unless "
                    + ("the joint has a spring (transmission series_elastic)" if rigid else
                       "torsional_spring is enabled")
                    + f": it is the spring relation that says {s} moved; got {motion!r}")
        thresholds = {}
        for c in enabled:
            p = threshold_param(c)
            if p.key not in flat:
                raise ParameterError(p.missing_message(f"{name}.{p.key}"))
            thresholds[c] = p.check(flat[p.key], f"{name}.{p.key}")
        cusum = {c: _cusum_of(name, c, flat, enabled) for c in CONSTRAINTS}
        return cls(name=name, thresholds=MappingProxyType(thresholds),
                   cusum=MappingProxyType({c: v for c, v in cusum.items() if v is not None}),
                   **values)


def _rebuild_joint(values: dict) -> JointParams:
    return JointParams(**dict(values, thresholds=MappingProxyType(values["thresholds"]),
                              cusum=MappingProxyType(values.get("cusum", {}))))


def _constraints(name: str, value) -> tuple:
    """Return the enabled constraints in the order of :data:`CONSTRAINTS`, or ParameterError."""
    if isinstance(value, str) or not isinstance(value, (list, tuple)) or not value:
        raise ParameterError(f"{name} must be a non-empty list of {', '.join(CONSTRAINTS)}; "
                             f"got {value!r}")
    for c in value:
        require_choice(name, c, CONSTRAINTS)
    if len(set(value)) != len(value):
        raise ParameterError(f"{name} must not repeat a constraint, got {list(value)!r}")
    return tuple(c for c in CONSTRAINTS if c in value)


def _nyquist(values: Mapping) -> float:
    return values["sample_rate_hz"] / 2.0


@dataclass(frozen=True)
class MonitorSettings:
    """
    Node-wide settings of the monitor; each field's definition says what it does.

    ``stale_timeout_s``, ``stale_is_fault``, ``sync_tolerance_s``, ``diagnostic_period_s``,
    ``qos_depth`` and ``residual_decimation`` are used by the ROS node only.
    """

    sample_rate_hz: float = parameter(1000.0, description="nominal sample rate; the filters "
                                                          "are discretised at it",
                                      unit="Hz", low=0.0)
    filter_cutoff_hz: float = parameter(5.0, key="filter.cutoff_hz", unit="Hz", low=0.0,
                                        high_of=_nyquist, high_text="sample_rate_hz / 2",
                                        description="cutoff of the 2nd-order Butterworth "
                                                    "residual low-pass, eqs. (12)-(14)")
    filter_mode: str = parameter("abs_then_filter", key="filter.mode", kind="choice",
                                 choices=FILTER_MODES,
                                 description="e = LPF{|r|} (the paper) or e = |LPF{r}|")
    differentiator_cutoff_hz: float = parameter(
        100.0, key="differentiator.cutoff_hz", unit="Hz", low=0.0, high_of=_nyquist,
        high_text="sample_rate_hz / 2",
        description="band limit of the differentiator in the electrical constraint")
    dynamics_cutoff_hz: float = parameter(
        20.0, key="dynamics.cutoff_hz", unit="Hz", low=0.0, high_of=_nyquist,
        high_text="sample_rate_hz / 2",
        description="cutoff of the 2nd-order Butterworth low-pass that every term of a rigid "
                    "joint's dynamics passes through (its acceleration is taken through it)")
    warn_fraction: float = parameter(0.8, low=0.0, high=1.0,
                                     description="WARN above this fraction of the threshold")
    latch_faults: bool = parameter(True, kind="bool",
                                   description="keep a fault until ~/reset_faults clears it")
    min_violation_s: float = parameter(0.0, unit="s", low=0.0, low_inclusive=True,
                                       description="how long a violation must last before a "
                                                   "fault")
    reset_hold_s: float = parameter(0.0, unit="s", low=0.0, low_inclusive=True,
                                    description="a latched fault is reset only after its "
                                                "constraint stayed under threshold this long; "
                                                "0: as soon as it is under")
    max_bridged_gap_s: float = parameter(0.02, unit="s", low=0.0, low_inclusive=True,
                                         description="missing samples up to this long are "
                                                     "interpolated; a longer gap restarts the "
                                                     "filters")
    isolation_enabled: bool = parameter(
        True, key="isolation.enabled", kind="bool",
        description="name the faulty sensor (docs/method.md, Isolation); off saves its cost "
                    "where the monitor has no CPU to spare")
    isolation_model_tolerance: float = parameter(
        0.25, key="isolation.model_tolerance", low=0.0, low_inclusive=True, high=1.0,
        description="relative model error allowed when a hypothesis' predicted residual is "
                    "compared with the measured one (isolation)")
    isolation_transient_cutoff_hz: float = parameter(
        50.0, key="isolation.transient_cutoff_hz", unit="Hz", low=0.0, high_of=_nyquist,
        high_text="sample_rate_hz / 2",
        description="isolation also compares predictions in this wider band, for the onset "
                    "transients the residual filter removes; at or below filter.cutoff_hz: "
                    "only in the residual filter's band")
    isolation_reject_s: float = parameter(
        0.02, key="isolation.reject_s", unit="s", low=0.0,
        description="how long the residuals must contradict a sensor's fault before it is "
                    "no longer a suspect")
    isolation_window_s: float = parameter(
        2.0, key="isolation.window_s", unit="s", low=0.0,
        description="isolation judges the hypotheses for this long after the first fault "
                    "raised, then keeps its answer until a reset (its cost is paid once per "
                    "fault)")
    isolation_baseline_s: float = parameter(
        2.0, key="isolation.baseline_s", unit="s", low=0.0,
        description="residual history before an alarm from which isolation learns the "
                    "healthy mismatch of each hypothesis")
    stale_timeout_s: float = parameter(0.5, unit="s", low=0.0,
                                       description="(node) no input for this long is STALE")
    stale_is_fault: bool = parameter(True, kind="bool",
                                     description="(node) a stale input raises sensor_fault "
                                                 "(fail-safe)")
    sync_tolerance_s: float = parameter(5e-5, unit="s", low=0.0, low_inclusive=True,
                                        description="(node) stamps this close (after the "
                                                    "offset followed between topics' clocks) "
                                                    "belong to one sample; keep it below the "
                                                    "closest two cycles' stamps come")
    diagnostic_period_s: float = parameter(0.5, unit="s", low=0.0,
                                           description="(node) period of /diagnostics and of "
                                                       "sensor_fault")
    qos_depth: int = parameter(100, kind="int", low=1, read_only=True,
                               description="(node) depth of the input subscriptions and most "
                                           "frames waiting per joint")
    residual_decimation: int = parameter(10, kind="int", low=1,
                                         description="(node) publish every n-th sample on "
                                                     "~/residuals")
    runtime_change_policy: str = parameter(
        "locked", kind="choice", choices=RUNTIME_CHANGE_POLICIES, read_only=True,
        description="(node) which parameter changes a running monitor accepts: locked, only "
                    "those that cannot decide a fault; tighten_only, also those that make "
                    "detection stricter; open, all (commissioning)")

    @classmethod
    def from_mapping(cls, mapping: Mapping) -> "MonitorSettings":
        """
        Build and validate the node-wide settings; absent keys take their defaults.

        Raises
        ------
        ParameterError
            For an out-of-range or wrongly typed value.

        """
        return cls(**build(cls, flatten(mapping)))


JOINTS_PARAM = Param("joints", "name_list", REQUIRED, "names of the monitored joints",
                     read_only=True, attribute="joints")
"""The ``joints`` parameter of the monitor."""


@dataclass(frozen=True)
class MonitorConfig:
    """Everything one monitor needs: node-wide settings and the joints in order."""

    settings: MonitorSettings
    joints: tuple

    @classmethod
    def from_mapping(cls, mapping: Mapping) -> "MonitorConfig":
        """
        Build from a ``ros__parameters`` mapping with a ``joints`` list.

        Raises
        ------
        ParameterError
            For any bad value, the first one found.

        """
        flat = flatten(mapping)
        names = require_joint_names(flat.get("joints"))
        settings_keys = set(keys_of(MonitorSettings))
        refuse_unknown(flat, settings_keys | {"joints"}, names, "monitor")
        settings = MonitorSettings.from_mapping(
            {k: v for k, v in flat.items() if k in settings_keys})
        joints = tuple(JointParams.from_mapping(n, split_prefix(flat, n)) for n in names)
        return cls(settings=settings, joints=joints)


def monitor_parameters(joints) -> dict:
    """
    Every parameter of a monitor of ``joints``: full name -> :class:`~.spec.Param`.

    ``joints`` may be ``["<joint>"]`` for the reference table.
    """
    table = {"joints": JOINTS_PARAM}
    table.update((p.key, p) for p in params_of(MonitorSettings))
    for j in joints:
        table.update((f"{j}.{p.key}", p) for p in params_of(JointParams))
        table.update((f"{j}.{p.key}", p) for p in map(threshold_param, CONSTRAINTS))
        table.update((f"{j}.{p.key}", p) for c in CONSTRAINTS for p in cusum_params(c))
    return table
