"""
Residual generators of the three SEA constraints, eqs. (12), (13), (14).

Sign convention (``docs/method.md``): ``tau_sea > 0`` acts on the load towards increasing
``theta_l``, and the spring deflects by ``theta_m / G_r - theta_l``. The paper's eqs. (3), (12)
write the deflection the other way round; with this convention every residual is zero when the
model holds and the sensors are right.

Each generator is stateful (its filters) and processes a chunk of samples (arrays) or one sample
(floats) with the same code; chunking does not change the output. ``rate_scale`` is the sample
rate over the nominal one the filters are discretised at (from the joint's
:class:`~sea_diagnostics.core.clock.SampleClock`): a differentiator's output is a difference
over one nominal period, so multiplying it by the ratio gives the derivative per real second,
and the filter pairs keep their matched cutoffs, both moved by the ratio. ``inputs`` names the
signals it reads, ``settling_time_s`` how long its filters take to forget a start that was not
in steady state. :meth:`restart` forgets the filter states.

:meth:`fault_response` gives, for each input, the continuous-time transfer function from an
additive error on that reading to the residual, its nonlinear terms (gear play, friction,
ripple, resistance tracking) left out: the model isolation predicts residuals with
(:mod:`~sea_diagnostics.core.isolation`). ``motor_dynamics`` and ``motor_velocity`` go beyond
the paper's three, so that a fault of every sensor has a signature of its own
(``docs/method.md``, Isolation).
"""
from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from .filters import (RateTrackingFilter, SosFilter, differentiator_sos,
                      first_order_lowpass_sos, settling_time_s)
from .params import JointParams, MonitorSettings
from .tracking import ParameterTracker

__all__ = ["ElectricalMotor", "GENERATORS", "JointDynamics", "MotorDynamics", "MotorVelocity",
           "TorsionalSpring", "dead_zone", "spring_slope", "spring_torque"]

_STATIC = np.array([1.0])


def _tf(num, den=_STATIC) -> tuple:
    """Return a transfer function in s as two float arrays, highest power first."""
    return np.atleast_1d(np.asarray(num, dtype=float)), np.atleast_1d(np.asarray(den, dtype=float))


def _lowpass2(cutoff_hz: float) -> tuple:
    """``w^2 / (s^2 + sqrt(2) w s + w^2)``: the 2nd-order Butterworth of a rigid dynamics."""
    w = 2.0 * math.pi * cutoff_hz
    return [w * w], [1.0, math.sqrt(2.0) * w, w * w]


class TorsionalSpring:
    """
    Torsional spring constraint, eqs. (3)/(12).

    ``r1 = K_eq (theta_m / G_r - theta_l) - tau_sea``  [N·m]

    With a spring characteristic beyond the linear one (``spring_terms`` ``c_2 ... c_n``),
    ``K_eq d`` becomes ``f(d) = K_eq d + c_2 d^2 + ... + c_n d^n`` (:func:`spring_torque`):
    eq. (15) with ``G_1 = G_r`` is ``c_2 = K_2``, and odd and even terms fit a spring that
    stiffens, softens, or is stiffer one way than the other.

    With a gear train's lost motion ``b = backlash_rad`` > 0, the deflection passes through
    a dead zone of half-width ``b / 2`` first: ``r1 = K_eq D(theta_m / G_r - theta_l) -
    tau_sea`` with ``D(d) = sign(d) max(|d| - b / 2, 0)``. Under a load of one sign (gravity)
    the dead zone is a constant offset of ``K_eq b / 2``, which the linear model would
    otherwise fold into a lower ``K_eq`` and a residual growing with ``tau_sea``.

    Outside the calibrated range ``spring_range_rad`` ``(lo, hi)`` the characteristic is an
    extrapolation, and it is not trusted silently: a deflection ``D`` past the end ``a``
    (``lo`` or ``hi``) takes ``f_m = (f(D) + g(D)) / 2`` between the polynomial and its
    tangent ``g(D) = f(a) + f'(a) (D - a)`` there, and the residual ``f_m - tau_sea`` is
    brought towards zero by their half-difference ``w = |f(D) - g(D)| / 2``:
    ``r1 = sign(r) max(|r| - w, 0)``, which for the filtered residual is a threshold widened
    by ``w`` (a healthy torque between the two curves leaves no more than its noise). A linear
    spring's tangent is itself: only the warning is left. :attr:`outside` is ``D`` at each
    sample outside the range, NaN inside (the monitor reports it as ``tracked``).
    """

    name = "torsional_spring"
    inputs = ("theta_m", "theta_l", "tau_sea")
    tracker = None

    def __init__(self, joint: JointParams, settings: MonitorSettings):
        self._k_eq = joint.k_eq
        self._g_r = joint.gear_ratio
        self._half_play = 0.5 * joint.backlash_rad
        self._terms = tuple(joint.spring_terms)
        self.settling_time_s = 0.0
        self.range_rad = tuple(joint.spring_range_rad)
        self.watches_range = bool(self.range_rad)
        self.outside = math.nan
        # The characteristic and its slope at the range's ends: (lo, f, f', hi, f, f').
        self.edges = tuple(v for a in self.range_rad for v in (
            a, spring_torque(a, self._k_eq, self._terms),
            spring_slope(a, self._k_eq, self._terms)))

    def restart(self) -> None:
        """Nothing to forget: the constraint is algebraic."""

    def fault_response(self, signal: str) -> tuple:
        """
        ``(num, den)`` in s from an error on ``signal`` to ``r1``.

        Static, outside the play, and about zero deflection (the slope ``K_eq``): a
        characteristic's higher terms change the gain with the deflection, which the linear
        prediction leaves out.
        """
        gain = {"theta_m": self._k_eq / self._g_r, "theta_l": -self._k_eq, "tau_sea": -1.0}
        return _tf([gain[signal]])

    def residual(self, x: Mapping[str, np.ndarray], rate_scale=1.0) -> np.ndarray:
        """Residual; ``x`` maps each of :attr:`inputs` to an array of shape (n,) or a float."""
        d = x["theta_m"] / self._g_r - x["theta_l"]
        if self._half_play > 0.0:
            d = dead_zone(d, self._half_play)
        f = spring_torque(d, self._k_eq, self._terms)
        if not self.watches_range:
            return f - x["tau_sea"]
        lo, f_lo, s_lo, hi, f_hi, s_hi = self.edges
        d = np.asarray(d, dtype=float)
        above, below = d > hi, d < lo
        out = above | below
        self.outside = np.where(out, d, math.nan)
        r = f - x["tau_sea"]
        if not out.any():
            return r
        # (the compiled step's order of operations, for equal results)
        g = np.where(above, f_hi + s_hi * (d - hi), f_lo + s_lo * (d - lo))
        rm = 0.5 * (f + g) - x["tau_sea"]
        w = 0.5 * np.abs(f - g)
        return np.where(out, np.copysign(np.maximum(np.abs(rm) - w, 0.0), rm), r)


def spring_slope(d, k_eq: float, terms=()):
    """
    Return the characteristic's slope ``f'(d) = k_eq + 2 c_2 d + ... + n c_n d^(n-1)``.

    [N·m/rad], in the form of ``d`` [rad]; ``terms`` as :func:`spring_torque`'s.

    Examples
    --------
    >>> spring_slope(0.5, 100.0, (8.0, -4.0))  # 100 + 2 * 8 * 0.5 - 3 * 4 * 0.25
    105.0

    """
    poly = 0.0
    for k in range(len(terms) - 1, -1, -1):
        poly = (poly + (k + 2) * terms[k]) * d
    return k_eq + poly


def spring_torque(d, k_eq: float, terms=()):
    """
    Return the spring characteristic ``f(d) = k_eq d + c_2 d^2 + ... + c_n d^n`` [N·m].

    Parameters
    ----------
    d : float or numpy.ndarray
        Deflection [rad], past the gear train's dead zone; any shape.
    k_eq : float
        The linear term [N·m/rad].
    terms : sequence of float
        ``c_2 ... c_n`` [N·m/rad^k]; empty: linear.

    Returns
    -------
    float or numpy.ndarray
        In the form of ``d``.

    Examples
    --------
    >>> spring_torque(0.5, 100.0, (8.0, -4.0))  # 100 * 0.5 + 8 * 0.25 - 4 * 0.125
    51.5

    """
    # Horner, highest term first; the same order of operations as the compiled step's
    poly = 0.0
    for c in reversed(terms):
        poly = (poly + c) * d
    return (k_eq + poly) * d


def dead_zone(d, half_width: float):
    """
    ``sign(d) max(|d| - half_width, 0)``: a deflection ``d`` through a gear train's play.

    ``d`` is a float or an array [rad]; returned in the same form.
    """
    if isinstance(d, float):
        return math.copysign(max(abs(d) - half_width, 0.0), d)
    return np.sign(d) * np.maximum(np.abs(d) - half_width, 0.0)


class _MotorTorque:
    """
    The current whose ``K_T G_r`` multiple is the motor's torque at the gearbox output.

    ``i_m`` with the torque ripple added, ``(a sin(n theta_m) + c cos(n theta_m)) / (K_T
    G_r)``, and the Coulomb friction taken off, ``F_c tanh(w_g / w_c) / (K_T G_r)`` with
    ``w_g`` the band-limited derivative of the gearbox output angle: both dynamics
    constraints, which take that angle from different sensors, share it.
    """

    def __init__(self, joint: JointParams, settings: MonitorSettings):
        self._n = joint.ripple_cycles_per_rev
        k_i = joint.k_t * joint.gear_ratio
        # The ripple's current equivalent [A] at sin and cos of n theta_m.
        self._ripple_a = (joint.ripple_sin / k_i, joint.ripple_cos / k_i)
        # The current that balances F_c [A], and the velocity estimate it needs.
        self._friction_a = joint.coulomb_friction / k_i
        self._w_c = joint.coulomb_velocity_rad_s
        self.velocity = None
        if self._friction_a > 0.0:
            self.velocity = SosFilter(differentiator_sos(settings.differentiator_cutoff_hz,
                                                         settings.sample_rate_hz))

    @property
    def ripple(self) -> bool:
        """Whether a ripple is modelled (and ``theta_m`` is read)."""
        return self._n > 0.0

    def current(self, x: Mapping[str, np.ndarray], theta_g, rate_scale=1.0):
        """``i_m`` of ``x`` corrected [A]; ``theta_g`` is the gearbox output angle [rad]."""
        i_m = x["i_m"]
        if self._n > 0.0:
            phase = self._n * x["theta_m"]
            sin, cos = (math.sin, math.cos) if isinstance(phase, float) else (np.sin, np.cos)
            i_m = i_m + self._ripple_a[0] * sin(phase) + self._ripple_a[1] * cos(phase)
        if self.velocity is not None:
            w_g = rate_scale * self.velocity(theta_g) / self._w_c
            i_m = i_m - self._friction_a * (math.tanh(w_g) if isinstance(w_g, float)
                                            else np.tanh(w_g))
        return i_m


class JointDynamics:
    """
    Joint dynamics constraint, eqs. (8)/(13).

    ``r2 = tau_sea - H_i(s) i_m + H_l(s) theta_l``  [N·m] with
    ``H_i = K_T G_r K_SEA / (J s^2 + B s + K_SEA)`` and
    ``H_l = K_SEA (J s^2 + B s) / (J s^2 + B s + K_SEA)``. With
    ``P = K_SEA / (J s^2 + B s + K_SEA)`` these are ``H_i = K_T G_r P`` and
    ``H_l = K_SEA (1 - P)``, so ``r2 = tau_sea + K_SEA theta_l - P (K_T G_r i_m + K_SEA
    theta_l)``: one filter, which starts in steady state (``r2 = tau_sea - K_T G_r i_m`` at
    the first sample, as eq. (8) at rest). ``P`` is the joint's lightly damped resonance, so it is
    discretised (Tustin) at the rate the samples really come at
    (:class:`~sea_diagnostics.core.filters.RateTrackingFilter`): at the nominal rate, a driver 2 %
    off would move the resonance by 2 %.

    With a Coulomb friction ``F_c > 0`` the gearbox output also feels
    ``-F_c tanh(w_g / w_c)`` beside the motor torque ``K_T G_r i_m``, eq. (4) extended, so
    ``i_m`` reads ``i_m - F_c tanh(w_g / w_c) / (K_T G_r)``. The gearbox output velocity
    ``w_g`` is the band-limited derivative of ``theta_l + tau_sea / K_SEA`` (the
    electrical constraint's differentiator), so the constraint still reads only
    ``theta_l``, ``tau_sea`` and ``i_m``. ``F_c = 0`` is the paper's model, computed as before.

    With a torque ripple (``ripple.cycles_per_rev`` ``n`` > 0) the motor torque at the
    gearbox output gains ``a sin(n theta_m) + c cos(n theta_m)`` (cogging and commutation
    ripple are periodic in the motor angle), so ``i_m`` reads ``i_m + (a sin(n theta_m) + c
    cos(n theta_m)) / (K_T G_r)``, and the constraint reads ``theta_m`` too. The ripple
    matters where its frequency ``n |theta_m'| / 2 pi`` comes near the joint's resonance,
    which ``P`` amplifies: each reversal of the motion sweeps through it.

    A **rigid** joint (``transmission: rigid``: a gearbox with a torque sensor at its output,
    no series spring) is the limit ``K_SEA -> inf``, where ``theta_l`` is the gearbox output
    angle and eq. (8) reads ``tau_sea = K_T G_r i_m - J theta_l'' - B theta_l'``. Without the
    spring's resonance to filter it, every term passes through one 2nd-order Butterworth
    low-pass ``L`` at ``dynamics.cutoff_hz``: ``r2 = L (tau_sea - K_T G_r i_m) + (J s^2 + B s)
    L theta_l``, each filter discretised at the rate the samples come at.
    """

    name = "joint_dynamics"
    tracker = None

    def __init__(self, joint: JointParams, settings: MonitorSettings):
        fs = settings.sample_rate_hz
        self._torque = _MotorTorque(joint, settings)
        ripple_input = ("theta_m",) if self._torque.ripple else ()
        self.inputs = ripple_input + ("theta_l", "tau_sea", "i_m")
        j, b, k = joint.inertia, joint.damping, joint.k_sea
        self._jbk = (j, b, k)
        self._rigid = joint.transmission == "rigid"
        if self._rigid:
            self._l2 = _lowpass2(settings.dynamics_cutoff_hz)
            (w2,), den = self._l2
            self._p = RateTrackingFilter([w2], den, fs)
            self._acc = RateTrackingFilter([j * w2, b * w2, 0.0], den, fs)
            self._filters = [self._p, self._acc]
        else:
            self._p = RateTrackingFilter([k], [j, b, k], fs)
            self._filters = [self._p]
        self._k_sea = k
        self._k_i = joint.k_t * joint.gear_ratio  # output torque per ampere [N·m/A]
        if self._torque.velocity is not None:
            self._filters.append(self._torque.velocity)
        self.settling_time_s = max(settling_time_s(f.sos, fs) for f in self._filters)

    def restart(self) -> None:
        """Forget the filter states; the next sample starts them in steady state."""
        for f in self._filters:
            f.restart()

    def fault_response(self, signal: str) -> tuple:
        """
        ``(num, den)`` in s from an error on ``signal`` to ``r2``, friction and ripple left out.

        ``tau_sea``: 1; ``theta_l``: ``H_l``; ``i_m``: ``-H_i`` (rigid: ``L``, ``(J s^2 +
        B s) L``, ``-K_T G_r L``); ``theta_m``, read by the ripple only: 0.
        """
        j, b, k = self._jbk
        if self._rigid:
            (w2,), den = self._l2
            return _tf({"tau_sea": [w2], "theta_l": [j * w2, b * w2, 0.0],
                        "i_m": [-self._k_i * w2], "theta_m": [0.0]}[signal], den)
        return {"tau_sea": _tf([1.0]), "theta_l": _tf([k * j, k * b, 0.0], [j, b, k]),
                "i_m": _tf([-self._k_i * k], [j, b, k]), "theta_m": _tf([0.0])}[signal]

    def residual(self, x: Mapping[str, np.ndarray], rate_scale=1.0) -> np.ndarray:
        """
        Residual; ``x`` maps each of :attr:`inputs` to an array of shape (n,) or a float.

        ``rate_scale`` (a float or shape (n,)) is the rate over nominal: the resonance's
        discretisation follows it, and it scales the friction term's velocity.
        """
        i_m = self._torque.current(x, x["theta_l"] + x["tau_sea"] / self._k_sea, rate_scale)
        if self._rigid:
            return (self._p(x["tau_sea"] - self._k_i * i_m, rate_scale)
                    + self._acc(x["theta_l"], rate_scale))
        spring = self._k_sea * x["theta_l"]
        return x["tau_sea"] + spring - self._p(self._k_i * i_m + spring, rate_scale)


class ElectricalMotor:
    """
    Electrical motor constraint, eqs. (10)/(11)/(14).

    ``r3 = v_m - R i_m - L di_m/dt - K_e dtheta_m``  [V]

    The derivatives come from the band-limited differentiator ``w s / (s + w)``
    (:func:`~sea_diagnostics.core.filters.differentiator_sos`, ``w`` from
    ``differentiator.cutoff_hz``), and the other terms pass through the matching first-order
    low-pass ``w / (s + w)``. The residual is thus eq. (10) low-passed as a whole: the terms keep
    their relative timing, so acceleration does not show up as a residual. With
    ``velocity_source: differentiate`` the motor velocity is the derivative of ``theta_m``;
    with ``measured`` it is the ``dtheta_m`` reading, low-passed with the other terms.
    ``L = 0`` gives eq. (11).

    With ``tracking.resistance_time_constant_s`` > 0 the winding resistance is tracked as it
    heats (:class:`~sea_diagnostics.core.tracking.ParameterTracker` on ``r3 = (R_true - R)
    LPF{i_m}``, the same low-pass), the residual is corrected by the tracked value within
    ``[resistance_min_ratio, resistance_max_ratio] x R``, and :attr:`tracked` holds the
    estimate of each sample [Ω] (NaN without tracking); :attr:`out_of_range` whether it left
    that range.
    """

    name = "electrical_motor"

    def __init__(self, joint: JointParams, settings: MonitorSettings):
        fs, fc = settings.sample_rate_hz, settings.differentiator_cutoff_hz
        self._w = 2.0 * math.pi * fc
        self._r, self._l, self._k_e = joint.resistance, joint.inductance, joint.k_e
        self._measured = joint.velocity_source == "measured"
        self.inputs = ("dtheta_m" if self._measured else "theta_m", "i_m", "v_m")
        sos = first_order_lowpass_sos(fc, fs)
        self._lowpass = SosFilter(sos)
        self._derivative = SosFilter(differentiator_sos(fc, fs))
        self._filters = [self._lowpass, self._derivative]
        self.tracker = None
        self.tracked = self.out_of_range = math.nan
        if joint.resistance_tracking_s > 0.0:
            r = joint.resistance
            self.tracker = ParameterTracker(
                joint.resistance_tracking_s, fs, r * (joint.resistance_min_ratio - 1.0),
                r * (joint.resistance_max_ratio - 1.0), joint.resistance_tracking_current_a)
            self._current = SosFilter(sos)
            self._filters.append(self._current)
        self.settling_time_s = settling_time_s(sos, fs)

    def restart(self) -> None:
        """Forget the filter states, not the tracked resistance (a gap does not cool it)."""
        for f in self._filters:
            f.restart()

    def fault_response(self, signal: str) -> tuple:
        """
        ``(num, den)`` in s from an error on ``signal`` to ``r3``, the tracking left out.

        ``v_m``: ``w / (s + w)``; ``i_m``: ``-(R + L s) w / (s + w)``; ``theta_m``: ``-K_e w s
        / (s + w)``; ``dtheta_m``: ``-K_e w / (s + w)``.
        """
        w, den = self._w, [1.0, self._w]
        num = {"v_m": [w], "i_m": [-self._l * w, -self._r * w], "theta_m": [-self._k_e * w, 0.0],
               "dtheta_m": [-self._k_e * w]}[signal]
        return _tf(num, den)

    def residual(self, x: Mapping[str, np.ndarray], rate_scale=1.0) -> np.ndarray:
        """
        Residual; ``x`` maps each of :attr:`inputs` to an array of shape (n,) or a float.

        ``rate_scale`` (a float or shape (n,)) scales the derivative.
        """
        i_m = x["i_m"]
        if self._measured:
            static = x["v_m"] - self._r * i_m - self._k_e * x["dtheta_m"]
            flux = self._l * i_m
        else:
            static = x["v_m"] - self._r * i_m
            # d/dt (L i_m + K_e theta_m): one differentiator serves both terms.
            flux = self._l * i_m + self._k_e * x["theta_m"]
        r3 = self._lowpass(static) - rate_scale * self._derivative(flux)
        if self.tracker is None:
            return r3
        r3, d = self.tracker.process(self._current(i_m), r3)
        self.tracked = self._r + d
        self.out_of_range = (d < self.tracker.low) | (d > self.tracker.high)
        return r3


class MotorDynamics:
    """
    Motor-side joint dynamics, eq. (4) with the gearbox output angle from the motor angle.

    ``r4 = L (tau_sea - K_T G_r i_m) + (J s^2 + B s) L theta_m / G_r``  [N·m]

    Eq. (4), ``J theta_G'' + B theta_G' + tau_sea = K_T G_r i_m``, with ``theta_G = theta_m /
    G_r`` where :class:`JointDynamics` takes ``theta_G = theta_l + tau_sea / K_SEA`` (eq. (7)).
    It reads ``theta_m``, ``tau_sea`` and ``i_m``, not ``theta_l``, so that a fault of the load
    encoder and one of the torque sensor, which the paper's three constraints read alike, differ
    here. With no spring resonance to filter it every term passes through the 2nd-order
    Butterworth ``L`` at ``dynamics.cutoff_hz``, as a rigid joint's dynamics do; friction and
    ripple enter as in :class:`JointDynamics`. Not one of the paper's constraints.
    """

    name = "motor_dynamics"
    inputs = ("theta_m", "tau_sea", "i_m")
    tracker = None

    def __init__(self, joint: JointParams, settings: MonitorSettings):
        fs = settings.sample_rate_hz
        self._torque = _MotorTorque(joint, settings)
        self._g_r, self._k_i = joint.gear_ratio, joint.k_t * joint.gear_ratio
        j, b = joint.inertia, joint.damping
        self._l2 = _lowpass2(settings.dynamics_cutoff_hz)
        (w2,), den = self._l2
        self._jb = (j, b)
        self._p = RateTrackingFilter([w2], den, fs)
        self._acc = RateTrackingFilter([j * w2, b * w2, 0.0], den, fs)
        self._filters = [self._p, self._acc]
        if self._torque.velocity is not None:
            self._filters.append(self._torque.velocity)
        self.settling_time_s = max(settling_time_s(f.sos, fs) for f in self._filters)

    def restart(self) -> None:
        """Forget the filter states; the next sample starts them in steady state."""
        for f in self._filters:
            f.restart()

    def fault_response(self, signal: str) -> tuple:
        """``(num, den)`` in s from an error on ``signal`` to ``r4``, friction, ripple left out."""
        (w2,), den = self._l2
        j, b = self._jb
        num = {"tau_sea": [w2], "i_m": [-self._k_i * w2],
               "theta_m": [j * w2 / self._g_r, b * w2 / self._g_r, 0.0]}[signal]
        return _tf(num, den)

    def residual(self, x: Mapping[str, np.ndarray], rate_scale=1.0) -> np.ndarray:
        """Residual; ``x`` maps each of :attr:`inputs` to an array of shape (n,) or a float."""
        theta_g = x["theta_m"] / self._g_r
        i_m = self._torque.current(x, theta_g, rate_scale)
        return (self._p(x["tau_sea"] - self._k_i * i_m, rate_scale)
                + self._acc(theta_g, rate_scale))


class MotorVelocity:
    """
    Consistency of the measured motor velocity with the motor angle.

    ``r5 = w / (s + w) dtheta_m - w s / (s + w) theta_m``  [rad/s]

    The measured velocity low-passed by the first-order filter that band-limits the derivative
    of the angle (``differentiator.cutoff_hz``), so the two have the same delay. Only with
    ``velocity_source: measured``; it separates a fault of ``dtheta_m`` from one of ``theta_m``.
    Not one of the paper's constraints.
    """

    name = "motor_velocity"
    inputs = ("theta_m", "dtheta_m")
    tracker = None

    def __init__(self, joint: JointParams, settings: MonitorSettings):
        fs, fc = settings.sample_rate_hz, settings.differentiator_cutoff_hz
        self._w = 2.0 * math.pi * fc
        self._lowpass = SosFilter(first_order_lowpass_sos(fc, fs))
        self._derivative = SosFilter(differentiator_sos(fc, fs))
        self.settling_time_s = settling_time_s(self._lowpass.sos, fs)

    def restart(self) -> None:
        """Forget the filter states; the next sample starts them in steady state."""
        self._lowpass.restart()
        self._derivative.restart()

    def fault_response(self, signal: str) -> tuple:
        """``(num, den)`` in s from an error on ``signal`` to ``r5``."""
        w = self._w
        return _tf({"dtheta_m": [w], "theta_m": [-w, 0.0]}[signal], [1.0, w])

    def residual(self, x: Mapping[str, np.ndarray], rate_scale=1.0) -> np.ndarray:
        """
        Residual; ``x`` maps each of :attr:`inputs` to an array of shape (n,) or a float.

        ``rate_scale`` (a float or shape (n,)) scales the derivative.
        """
        return self._lowpass(x["dtheta_m"]) - rate_scale * self._derivative(x["theta_m"])


GENERATORS = {c.name: c for c in (TorsionalSpring, JointDynamics, ElectricalMotor, MotorDynamics,
                                  MotorVelocity)}
"""Residual generator class of each constraint name."""
