"""
A simulated SEA joint whose physics is richer than the monitor's model (paper section V).

Physics, in the package's sign convention (``tau_sea > 0`` drives the load towards increasing
``theta_l``; ``theta_g = theta_m / G_r`` is the gearbox output angle):

- motor RL circuit with back-EMF, eq. (10): ``L di/dt = v - R i - K_e dtheta_m``;
- rotor and gearbox, seen at the gearbox output, eq. (4) with Coulomb friction added:
  ``J ddtheta_g = K_T G_r i - B dtheta_g - F_c tanh(dtheta_g / w_c) - tau_s``
  with ``J = J_rotor G_r^2 + J_gear`` and ``B = B_rotor G_r^2 + B_gear``;
- the elastic element of eq. (15):
  ``tau_s = K1 (theta_m / G_r - theta_l) + K2 (theta_m / G1 - theta_l)^2``, and, when given,
  a characteristic's higher terms ``c_2 D^2 + ... + c_n D^n`` (``spring_terms``);
- a load with inertia, viscous damping and gravity:
  ``J_l ddtheta_l = tau_s - B_l dtheta_l - m g l sin(theta_l)``;
- optional nuisances the monitor's model leaves out, all off by default
  (``docs/simulator.md`` gives the source of each realistic magnitude):

  - winding heating: ``R = R_20 (1 + alpha dT)`` with the winding's temperature rise ``dT``
    following ``tau_th d(dT)/dt = R_th i^2 R - dT`` (one thermal time constant);
  - gear backlash: the spring's deflection passes through a dead zone of ``backlash_rad``;
  - torque ripple: ``ripple_torque sin(ripple_cycles_per_rev theta_m)`` on the rotor, seen at
    the gearbox output;
  - a payload change: ``J_l`` and ``m g l`` step by ``payload_inertia`` and
    ``payload_gravity_torque`` at ``payload_start_s``, unknown to the controller;
- a cascade controller: a PD on the gearbox output angle with trajectory, gravity and
  spring-deflection feed-forward at the sample rate, and a PI current loop with back-EMF
  feed-forward, voltage and current limits, at the internal rate.

The controller sees the true state, so an injected sensor fault changes what is published and
never the motion: what the monitor sees of a fault is the fault alone.

Integration: the linear part is stepped exactly (zero-order-hold matrix exponential) at the
internal rate ``internal_rate_hz`` (default 5 kHz, five steps per 1 kHz sample; halving
the step to 10 kHz changes tau_sea by about 1e-3 N·m); the nonlinear
torques (eq. (15)'s quadratic term, backlash, Coulomb friction, ripple, gravity), the voltage
and the heated winding's extra drop are held over each internal step; the temperature is
stepped exactly once per sample with the sample's copper loss held.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np
from scipy.linalg import expm

from ..core.constraints import spring_torque
from ..core.params import MAX_SPRING_TERMS
from ..core.spec import build_exact, parameter
from ..core.validation import ParameterError, require_float

__all__ = ["PlantParams", "SeaPlant", "SeaPlantBatch", "TRUE_SIGNALS", "Trajectory", "substeps"]


def _p(default, unit, description, low=0.0, low_inclusive=False):
    """Define a plant parameter: a float with a lower bound (``None``: unbounded)."""
    return parameter(default, description=description, unit=unit, low=low,
                     low_inclusive=low_inclusive)


@dataclass(frozen=True)
class PlantParams:
    """
    Physical parameters of the simulated joint and its controller, SI units.

    Defaults are the paper's spring (``docs/method.md``) with the motor, gearbox and load
    values of ``config/paper_simulator.yaml``, where each value's reason is given.
    """

    gear_ratio: float = _p(105.0, "", "G_r, motor angle over gearbox output angle")
    k1: float = _p(5729.5779513, "N·m/rad", "linear spring stiffness of eq. (15), "
                                            "100 N·m/deg")
    k2: float = _p(65.6561270, "N·m/rad²", "quadratic spring term of eq. (15), 0.02 N·m/deg²",
                   low=None, low_inclusive=True)
    g1: float = _p(105.05, "", "G1, the ratio in eq. (15)'s quadratic term")
    spring_terms: tuple = parameter(
        (), kind="float_list", unit="N·m/rad^k",
        description="c_2 ... c_n added to eq. (15): k1 D + k2 q^2 + c_2 D^2 + ... + c_n D^n, D "
                    "the deflection past the backlash's dead zone (the monitor's spring.terms); "
                    f"at most {MAX_SPRING_TERMS}; empty: eq. (15) alone")
    k_t: float = _p(0.07, "N·m/A", "K_T, motor torque constant")
    k_e: float = _p(0.07, "V·s/rad", "K_e, back-EMF constant")
    resistance: float = _p(0.35, "Ω", "R, motor terminal resistance")
    inductance: float = _p(0.25e-3, "H", "L, motor inductance")
    rotor_inertia: float = _p(1.5e-5, "kg·m²", "rotor inertia on the motor side")
    gear_inertia: float = _p(0.01, "kg·m²", "gearbox inertia at its output", low_inclusive=True)
    rotor_damping: float = _p(2.0e-5, "N·m·s/rad", "rotor viscous damping on the motor side",
                              low_inclusive=True)
    gear_damping: float = _p(0.8, "N·m·s/rad", "gearbox viscous damping at its output",
                             low_inclusive=True)
    coulomb_friction: float = _p(0.3, "N·m", "F_c, Coulomb friction at the gearbox output "
                                             "(not in the monitor's model)", low_inclusive=True)
    coulomb_velocity_rad_s: float = _p(0.01, "rad/s", "w_c, velocity scale of the friction's "
                                                      "tanh")
    load_inertia: float = _p(0.6, "kg·m²", "J_l, load inertia")
    load_damping: float = _p(0.2, "N·m·s/rad", "B_l, load viscous damping", low_inclusive=True)
    gravity_torque: float = _p(40.0, "N·m", "m g l, gravity torque at the horizontal",
                               low_inclusive=True)
    voltage_limit: float = _p(48.0, "V", "supply voltage limit of the current loop")
    current_limit: float = _p(15.0, "A", "current command limit")
    position_kp: float = _p(800.0, "N·m/rad", "position controller stiffness")
    position_kd: float = _p(30.0, "N·m·s/rad", "position controller damping", low_inclusive=True)
    current_bandwidth_hz: float = _p(500.0, "Hz", "bandwidth of the PI current loop")
    thermal_resistance_k_per_w: float = _p(
        0.0, "K/W", "R_th, winding to ambient; 0: the winding does not heat",
        low_inclusive=True)
    thermal_time_constant_s: float = _p(300.0, "s", "tau_th, the winding's thermal time "
                                                    "constant")
    resistance_temp_coeff_per_k: float = _p(
        0.00393, "1/K", "alpha, the resistance's rise per kelvin (copper at 20 °C)",
        low_inclusive=True)
    initial_temperature_rise_k: float = _p(
        0.0, "K", "the winding's temperature above the one `resistance` is given at, at start",
        low=-200.0, low_inclusive=True)
    backlash_rad: float = _p(0.0, "rad", "total gear backlash at the gearbox output (dead zone "
                                         "of the deflection)", low_inclusive=True)
    ripple_torque: float = _p(0.0, "N·m", "amplitude of the torque ripple on the rotor, seen at "
                                          "the gearbox output", low_inclusive=True)
    ripple_cycles_per_rev: float = _p(6.0, "", "ripple periods per motor revolution",
                                      low_inclusive=True)
    payload_start_s: float = _p(30.0, "s", "when the payload change happens",
                                low_inclusive=True)
    payload_inertia: float = _p(0.0, "kg·m²", "added to J_l at payload_start_s (negative: a "
                                              "payload dropped)", low=None)
    payload_gravity_torque: float = _p(0.0, "N·m", "added to m g l at payload_start_s",
                                       low=None)

    def __post_init__(self):
        """Refuse a payload change that leaves a load without inertia or with negative m g l."""
        if len(self.spring_terms) > MAX_SPRING_TERMS:
            raise ParameterError(
                f"spring_terms must hold at most {MAX_SPRING_TERMS} numbers (c_2 ... "
                f"c_{MAX_SPRING_TERMS + 1}), got {len(self.spring_terms)}: "
                f"{list(self.spring_terms)!r}")
        if self.load_inertia + self.payload_inertia <= 0.0:
            raise ParameterError(
                f"load_inertia + payload_inertia must be > 0 kg·m², got "
                f"{self.load_inertia:g} + {self.payload_inertia:g}")
        if self.gravity_torque + self.payload_gravity_torque < 0.0:
            raise ParameterError(
                f"gravity_torque + payload_gravity_torque must be >= 0 N·m, got "
                f"{self.gravity_torque:g} + {self.payload_gravity_torque:g}")

    @classmethod
    def from_mapping(cls, mapping: Mapping, prefix: str = "plant.") -> "PlantParams":
        """Validate and build from a mapping; ``prefix`` is used in error messages."""
        return cls(**build_exact(cls, mapping, prefix))

    @property
    def inertia(self) -> float:
        """J, rotor and gearbox inertia seen at the gearbox output [kg·m²]."""
        return self.rotor_inertia * self.gear_ratio ** 2 + self.gear_inertia

    @property
    def damping(self) -> float:
        """B, viscous damping of rotor and gearbox seen at the gearbox output [N·m·s/rad]."""
        return self.rotor_damping * self.gear_ratio ** 2 + self.gear_damping

    @property
    def has_payload_change(self) -> bool:
        """Whether the load changes at ``payload_start_s``."""
        return bool(self.payload_inertia or self.payload_gravity_torque)

    def after_payload(self) -> "PlantParams":
        """Return the plant after the payload change (``self``'s equal when there is none)."""
        return replace(self, load_inertia=self.load_inertia + self.payload_inertia,
                       gravity_torque=self.gravity_torque + self.payload_gravity_torque,
                       payload_inertia=0.0, payload_gravity_torque=0.0)

    def spring_torque(self, theta_m, theta_l):
        """
        Eq. (15), through the backlash's dead zone, in the package's convention [N·m].

        With :attr:`spring_terms` added: ``c_2 D^2 + ... + c_n D^n`` of the deflection ``D``
        past the dead zone.
        """
        d = theta_m / self.gear_ratio - theta_l
        half = 0.5 * self.backlash_rad
        dz = d - np.clip(d, -half, half)
        return spring_torque(dz, self.k1, self.spring_terms) + self.k2 * (
            theta_m / self.g1 - theta_l) ** 2

    def _terms5(self) -> tuple:
        """``c_2 ... c_5``, zeros where not given."""
        return tuple(self.spring_terms) + (0.0,) * (MAX_SPRING_TERMS - len(self.spring_terms))


@dataclass(frozen=True)
class Trajectory:
    """
    Desired load angle: a smooth start from rest into a sum of sinusoids.

    ``theta_d(t) = start + w(t) (center - start + sum_k a_k sin(2 pi f_k t + phi_k))`` with
    ``w`` the quintic smoothstep from 0 to 1 over ``ramp_s`` seconds, so the joint starts at rest
    at ``start`` with continuous velocity and acceleration.

    Attributes
    ----------
    start, center : float
        Initial and mean load angle [rad].
    amplitudes : tuple of float
        ``a_k`` [rad].
    frequencies_hz : tuple of float
        ``f_k`` [Hz].
    phases : tuple of float
        ``phi_k`` [rad].
    ramp_s : float
        Blend time from rest into the motion [s].

    """

    start: float = parameter(0.2, unit="rad", description="initial load angle, at rest")
    center: float = parameter(0.8, unit="rad", description="mean load angle of the motion")
    amplitudes: tuple = parameter((0.5, 0.1), kind="float_list", unit="rad",
                                  description="amplitudes a_k of the sinusoids; as many as "
                                              "frequencies_hz and phases")
    frequencies_hz: tuple = parameter((0.25, 0.65), kind="float_list", unit="Hz", low=0.0,
                                      description="frequencies f_k of the sinusoids")
    phases: tuple = parameter((0.0, 0.0), kind="float_list", unit="rad",
                              description="phases phi_k of the sinusoids")
    ramp_s: float = parameter(1.0, unit="s", low=0.0,
                              description="blend time from rest into the motion")

    @classmethod
    def from_mapping(cls, mapping: Mapping, prefix: str = "trajectory.") -> "Trajectory":
        """Validate and build from a mapping; ``prefix`` is used in error messages."""
        trajectory = cls(**build_exact(cls, mapping, prefix))
        n = (len(trajectory.amplitudes), len(trajectory.frequencies_hz),
             len(trajectory.phases))
        if not n[0] == n[1] == n[2]:
            raise ParameterError(
                f"{prefix}amplitudes, {prefix}frequencies_hz and {prefix}phases must have the "
                f"same length, got {n[0]}, {n[1]} and {n[2]}")
        return trajectory

    def evaluate(self, t: np.ndarray):
        """Desired angle [rad], velocity [rad/s] and acceleration [rad/s²] at stamps ``t`` [s]."""
        t = np.asarray(t, dtype=float)
        g = np.full_like(t, self.center - self.start)
        dg = np.zeros_like(t)
        ddg = np.zeros_like(t)
        for a, f, phi in zip(self.amplitudes, self.frequencies_hz, self.phases):
            w = 2.0 * math.pi * f
            arg = w * t + phi
            g += a * np.sin(arg)
            dg += a * w * np.cos(arg)
            ddg -= a * w * w * np.sin(arg)
        s = np.clip(t / self.ramp_s, 0.0, 1.0)
        inside = (t > 0.0) & (t < self.ramp_s)
        blend = s ** 3 * (10.0 - 15.0 * s + 6.0 * s ** 2)
        dblend = np.where(inside, 30.0 * s ** 2 * (1.0 - s) ** 2 / self.ramp_s, 0.0)
        ddblend = np.where(inside, 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s) / self.ramp_s ** 2,
                           0.0)
        theta = self.start + blend * g
        dtheta = dblend * g + blend * dg
        ddtheta = ddblend * g + 2.0 * dblend * dg + blend * ddg
        return theta, dtheta, ddtheta


def substeps(rate_hz, internal_rate_hz) -> int:
    """Return the internal steps per sample; raise ParameterError unless a whole number >= 1."""
    fs = require_float("rate_hz", rate_hz, "Hz", low=0.0)
    ratio = require_float("internal_rate_hz", internal_rate_hz, "Hz", low=0.0) / fs
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise ParameterError(f"internal_rate_hz must be an integer multiple of the sample "
                             f"rate {fs:g} Hz, got {internal_rate_hz!r}")
    return int(round(ratio))


def _discretise(p: PlantParams, h: float) -> tuple:
    """
    Exact ZOH step of the linear part: ``(A_d, B_d)`` flattened row by row, 25 + 15 floats.

    State ``[i, theta_g, dtheta_g, theta_l, dtheta_l]``; inputs ``[v, torque on rotor,
    torque on load]``.
    """
    j, b, jl, gr = p.inertia, p.damping, p.load_inertia, p.gear_ratio
    a = np.array([
        [-p.resistance / p.inductance, 0.0, -p.k_e * gr / p.inductance, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0, 0.0],
        [p.k_t * gr / j, -p.k1 / j, -b / j, p.k1 / j, 0.0],
        [0.0, 0.0, 0.0, 0.0, 1.0],
        [0.0, p.k1 / jl, 0.0, -p.k1 / jl, -p.load_damping / jl],
    ])
    bm = np.array([
        [1.0 / p.inductance, 0.0, 0.0],
        [0.0, 0.0, 0.0],
        [0.0, 1.0 / j, 0.0],
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 1.0 / jl],
    ])
    aug = np.zeros((8, 8))
    aug[:5, :5] = a
    aug[:5, 5:] = bm
    phi = expm(aug * h)
    return tuple(map(float, phi[:5, :5].ravel())) + tuple(map(float, phi[:5, 5:].ravel()))


def _coefficients(p: PlantParams, h: float, substeps: int) -> tuple:
    """
    Everything the integration loop reads of one plant, as floats (see :func:`_integrate`).

    ``h`` is the internal step [s], ``substeps`` the internal steps per sample.
    """
    w_ci = 2.0 * math.pi * p.current_bandwidth_hz
    return _discretise(p, h) + (
        p.gear_ratio, p.k1, p.k2, p.g1, p.position_kp, p.position_kd, p.k_t * p.gear_ratio,
        p.resistance, p.k_e, p.inductance * w_ci, p.resistance * w_ci * h, p.voltage_limit,
        p.current_limit, p.coulomb_friction, p.coulomb_velocity_rad_s, p.gravity_torque,
        0.5 * p.backlash_rad, p.ripple_torque, p.ripple_cycles_per_rev * p.gear_ratio,
        p.resistance * p.resistance_temp_coeff_per_k, p.thermal_resistance_k_per_w,
        math.exp(-h * substeps / p.thermal_time_constant_s), *p._terms5())


def _equilibrium(p: PlantParams, theta_l: float) -> list:
    """
    State at rest holding gravity, as :func:`_integrate` takes it.

    ``[i, theta_g, dtheta_g, theta_l, dtheta_l, current-loop integrator, temperature rise]``.
    """
    tau = p.gravity_torque * math.sin(theta_l)
    # Outside the backlash's dead zone, on the side the load pulls to.
    theta_g = theta_l + tau / p.k1 + math.copysign(0.5 * p.backlash_rad, tau)
    c = p._terms5()
    for _ in range(20):  # Newton on eq. (15) and spring_terms
        q = p.gear_ratio * theta_g / p.g1 - theta_l
        f = p.spring_torque(p.gear_ratio * theta_g, theta_l) - tau
        dz = theta_g - theta_l - max(min(theta_g - theta_l, 0.5 * p.backlash_rad),
                                     -0.5 * p.backlash_rad)
        slope = p.k1 + dz * (2.0 * c[0] + dz * (3.0 * c[1] + dz * (4.0 * c[2] + dz * 5.0
                                                                   * c[3])))
        theta_g -= f / (slope + 2.0 * p.k2 * q * p.gear_ratio / p.g1)
    return [tau / (p.k_t * p.gear_ratio), float(theta_g), 0.0, theta_l, 0.0, 0.0,
            p.initial_temperature_rise_k]


def _feedforward(p: PlantParams, trajectory: Trajectory, t: np.ndarray) -> tuple:
    """Desired angle and the controller's references at stamps ``t``, each shape (n,)."""
    theta_d, dtheta_d, ddtheta_d = trajectory.evaluate(t)
    # Load torque the trajectory needs, and the gearbox angle that produces it.
    tau_ff = p.load_inertia * ddtheta_d + p.load_damping * dtheta_d \
        + p.gravity_torque * np.sin(theta_d)
    theta_g_d = theta_d + tau_ff / p.k1
    u_ff = p.inertia * ddtheta_d + p.damping * dtheta_d + tau_ff
    return theta_d, u_ff, theta_g_d, dtheta_d


_SCALAR_OPS = (math.sin, math.tanh, min, max)
_ARRAY_OPS = (np.sin, np.tanh, np.minimum, np.maximum)


def _integrate(n: int, substeps: int, coef: tuple, state: list, refs: tuple, ops: tuple,
               out: np.ndarray) -> list:
    """
    Advance the closed loop by ``n`` samples of ``substeps`` internal steps each.

    One loop serves a single plant (``coef`` and ``state`` floats, ``ops`` the ``math``
    functions: fastest for one joint in real time) and a batch of plants (arrays of shape
    (m,), numpy functions: one pass for many Monte Carlo runs). Both do the same operations
    in the same order.

    Parameters
    ----------
    n : int
        Samples to advance; ``refs`` and ``out`` hold at least this many.
    substeps : int
        Internal steps per sample; ``coef`` must be for the matching step length.
    coef : tuple
        :func:`_coefficients`.
    state : list
        ``[i, theta_g, dtheta_g, theta_l, dtheta_l, current-loop integrator, temperature
        rise]``.
    refs : tuple
        ``u_ff, theta_g_d, dtheta_d``, each indexed by sample.
    ops : tuple
        ``sin, tanh, minimum, maximum``.
    out : ndarray, shape (7, n) or (7, n, m)
        Filled with :data:`TRUE_SIGNALS`.

    Returns
    -------
    list
        The new state.

    """
    # Coefficients as locals: subscripting in the inner loop costs a third of its time.
    (a00, a01, a02, a03, a04, a10, a11, a12, a13, a14, a20, a21, a22, a23, a24,
     a30, a31, a32, a33, a34, a40, a41, a42, a43, a44,
     b00, b01, b02, b10, b11, b12, b20, b21, b22, b30, b31, b32, b40, b41, b42,
     gr, k1, k2, g1, kp, kd, kti, r, ke, kpi, kii_h, vmax, imax, fc, wc, grav,
     half_bl, ripple, ripple_w, dr_k, rth, decay, sc2, sc3, sc4, sc5) = coef
    # (the terms' arithmetic only where some plant has them: it is a tenth of the loop)
    curved = any(bool(np.any(np.asarray(c) != 0.0)) for c in (sc2, sc3, sc4, sc5))
    sin, tanh, minimum, maximum = ops
    u_ff, theta_g_d, dtheta_d = refs
    i, thg, wg, thl, wl, z, temp = state
    for k in range(n):
        u = u_ff[k] + kp * (theta_g_d[k] - thg) + kd * (dtheta_d[k] - wg)
        i_cmd = maximum(minimum(u / kti, imax), -imax)
        dr = dr_k * temp  # the hot winding's extra resistance, held over the sample
        i0 = i
        out[0, k] = gr * thg
        out[1, k] = gr * wg
        out[2, k] = thl
        out[4, k] = i
        out[6, k] = temp
        for s in range(substeps):
            q = gr * thg / g1 - thl
            # eq. (15)'s quadratic term, and the backlash's dead zone cancelling the linear
            # spring inside it
            play = maximum(minimum(thg - thl, half_bl), -half_bl)
            tau_nl = k2 * q * q - k1 * play
            if curved:  # spring_terms, of the deflection past the dead zone
                dz = thg - thl - play
                tau_nl = tau_nl + dz * dz * (sc2 + dz * (sc3 + dz * (sc4 + dz * sc5)))
            if s == 0:
                out[3, k] = k1 * (thg - thl) + tau_nl
            err = i_cmd - i
            v_pi = r * i_cmd + ke * gr * wg + kpi * err + z
            v = maximum(minimum(v_pi, vmax), -vmax)
            z = z + kii_h * err * (v == v_pi)  # integrate only when not saturated (anti-windup)
            if s == 0:
                out[5, k] = v
            dm = -tau_nl - fc * tanh(wg / wc) - ripple * sin(ripple_w * thg)
            dl = tau_nl - grav * sin(thl)
            ve = v - dr * i  # what drives the nominal RL circuit once the winding is hot
            i, thg, wg, thl, wl = (
                a00 * i + a01 * thg + a02 * wg + a03 * thl + a04 * wl
                + b00 * ve + b01 * dm + b02 * dl,
                a10 * i + a11 * thg + a12 * wg + a13 * thl + a14 * wl
                + b10 * ve + b11 * dm + b12 * dl,
                a20 * i + a21 * thg + a22 * wg + a23 * thl + a24 * wl
                + b20 * ve + b21 * dm + b22 * dl,
                a30 * i + a31 * thg + a32 * wg + a33 * thl + a34 * wl
                + b30 * ve + b31 * dm + b32 * dl,
                a40 * i + a41 * thg + a42 * wg + a43 * thl + a44 * wl
                + b40 * ve + b41 * dm + b42 * dl,
            )
        # First-order thermal model, stepped exactly with the sample's copper loss held.
        rise = rth * i0 * i0 * (r + dr)
        temp = rise + (temp - rise) * decay
    return [i, thg, wg, thl, wl, z, temp]


def _run(k0: int, n: int, substeps: int, coefs: tuple, switch, state: list, refs: tuple,
         ops: tuple, out: np.ndarray) -> list:
    """
    :func:`_integrate` samples ``k0 .. k0 + n - 1``, switching to the after-payload plant.

    ``coefs`` is ``(before, after)`` coefficient tuples; ``switch`` the first sample that uses
    ``after`` (an int, or an int array of one per member when ``ops`` are numpy's).
    """
    switch = np.asarray(switch)
    cuts = {0, n, *(int(c) - k0 for c in switch.ravel() if k0 < c < k0 + n)}
    bounds = sorted(cuts)
    for a, b in zip(bounds[:-1], bounds[1:]):
        after = switch <= k0 + a
        if switch.ndim:
            coef = tuple(np.where(after, y, x) for x, y in zip(*coefs))
        else:
            coef = coefs[bool(after)]
        state = _integrate(b - a, substeps, coef, state, tuple(r[a:b] for r in refs), ops,
                           out[:, a:b])
    return state


def _switch_sample(p: PlantParams, fs: float) -> int:
    """Return the first sample [index] the payload change acts on; never, when there is none."""
    if not p.has_payload_change:
        return 1 << 62
    return int(math.ceil(p.payload_start_s * fs - 1e-9))


TRUE_SIGNALS = ("theta_m", "dtheta_m", "theta_l", "tau_sea", "i_m", "v_m",
                "temperature_rise_k")
"""
What :meth:`SeaPlant.advance` returns besides ``t`` and ``theta_d``, in this order: the true
value of every sensed signal, and the winding's temperature rise [K].
"""


class SeaPlant:
    """
    The closed-loop joint, advanced sample by sample.

    Parameters
    ----------
    params : PlantParams
    trajectory : Trajectory
    sample_rate_hz : float
        Rate of the published samples and of the position controller [Hz].
    internal_rate_hz : float
        Integration rate [Hz]; an integer multiple of ``sample_rate_hz``.

    Notes
    -----
    The joint starts at rest at ``trajectory.start`` in static equilibrium: spring torque equal
    to gravity, motor current holding it. Sample ``k`` is the state at ``t = k / sample_rate_hz``
    and the voltage applied from then on.

    """

    def __init__(self, params: PlantParams, trajectory: Trajectory,
                 sample_rate_hz: float = 1000.0, internal_rate_hz: float = 5000.0):
        self.params = params
        self.trajectory = trajectory
        self.substeps = substeps(sample_rate_hz, internal_rate_hz)
        self.sample_rate_hz = fs = float(sample_rate_hz)
        h = 1.0 / (fs * self.substeps)
        self._coefs = (_coefficients(params, h, self.substeps),
                       _coefficients(params.after_payload(), h, self.substeps))
        self._switch = _switch_sample(params, fs)
        self._k = 0
        self._state = _equilibrium(params, trajectory.start)

    @property
    def time_s(self) -> float:
        """Stamp of the next sample [s]."""
        return self._k / self.sample_rate_hz

    def advance(self, n: int) -> dict:
        """
        Simulate the next ``n`` samples.

        Returns
        -------
        dict
            ``t`` [s], the desired ``theta_d`` [rad] and :data:`TRUE_SIGNALS`; each an array
            of shape (n,).

        """
        t = (self._k + np.arange(n)) / self.sample_rate_hz
        theta_d, *refs = _feedforward(self.params, self.trajectory, t)
        out = np.empty((len(TRUE_SIGNALS), n))
        self._state = _run(self._k, n, self.substeps, self._coefs, self._switch, self._state,
                           tuple(refs), _SCALAR_OPS, out)
        self._k += n
        result = {"t": t, "theta_d": theta_d}
        result.update(zip(TRUE_SIGNALS, out))
        return result


class SeaPlantBatch:
    """
    Many independent plants advanced together, for Monte Carlo runs.

    Member ``j`` gives the same samples as ``SeaPlant(*members[j])`` (tested to 1e-9; numpy's
    ``sin`` and ``tanh`` may differ from ``math``'s in the last bit).

    Parameters
    ----------
    members : sequence of (PlantParams, Trajectory)
    sample_rate_hz, internal_rate_hz : float
        As for :class:`SeaPlant`, shared by all members.

    """

    def __init__(self, members, sample_rate_hz: float = 1000.0,
                 internal_rate_hz: float = 5000.0):
        self.members = tuple(members)
        self.substeps = substeps(sample_rate_hz, internal_rate_hz)
        self.sample_rate_hz = fs = float(sample_rate_hz)
        h = 1.0 / (fs * self.substeps)
        self._coefs = tuple(
            tuple(np.array(c) for c in zip(*(_coefficients(q, h, self.substeps) for q in ps)))
            for ps in ([p for p, _ in self.members],
                       [p.after_payload() for p, _ in self.members]))
        self._switch = np.array([_switch_sample(p, fs) for p, _ in self.members], dtype=np.int64)
        self._k = 0
        start = [_equilibrium(p, tr.start) for p, tr in self.members]
        self._state = [np.array(x) for x in zip(*start)]

    def advance(self, n: int) -> dict:
        """
        Simulate the next ``n`` samples of every member.

        Returns
        -------
        dict
            ``t`` [s], shape (n,), and ``theta_d`` and the true signals of
            :data:`TRUE_SIGNALS`, each shape (n, m).

        """
        t = (self._k + np.arange(n)) / self.sample_rate_hz
        per_member = [_feedforward(p, tr, t) for p, tr in self.members]
        theta_d, *refs = (np.stack(x, axis=1) for x in zip(*per_member))
        out = np.empty((len(TRUE_SIGNALS), n, len(self.members)))
        self._state = _run(self._k, n, self.substeps, self._coefs, self._switch, self._state,
                           tuple(refs), _ARRAY_OPS, out)
        self._k += n
        result = {"t": t, "theta_d": theta_d}
        result.update(zip(TRUE_SIGNALS, out))
        return result
