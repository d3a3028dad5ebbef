"""Residual generators against signals that satisfy the continuous-time model exactly."""
import dataclasses
import math

import numpy as np
import pytest

from sea_diagnostics.core.constraints import (ElectricalMotor, JointDynamics, MotorDynamics,
                                              MotorVelocity, TorsionalSpring, dead_zone,
                                              spring_slope, spring_torque)
from sea_diagnostics.core.params import MonitorSettings

FS = 1000.0
T = np.arange(0, 6.0, 1 / FS)


@pytest.fixture()
def joint(monitor_config):
    return monitor_config.joints[0]


def test_torsional_residual_is_eq_3(joint):
    settings = MonitorSettings()
    g = TorsionalSpring(joint, settings)
    theta_l = np.array([0.0, 1.2, -0.4])
    deflection = np.array([0.001, -0.002, 0.0])
    theta_m = joint.gear_ratio * (theta_l + deflection)
    tau = joint.k_eq * deflection
    np.testing.assert_allclose(
        g.residual({"theta_m": theta_m, "theta_l": theta_l, "tau_sea": tau}), 0.0, atol=1e-9)
    # A torque reading 2 N·m too high gives r1 = -2 N·m (r1 = K_eq * deflection - tau_sea).
    np.testing.assert_allclose(
        g.residual({"theta_m": theta_m, "theta_l": theta_l, "tau_sea": tau + 2.0}), -2.0,
        atol=1e-9)


def test_dead_zone_of_a_gear_trains_play():
    np.testing.assert_allclose(dead_zone(np.array([-3e-4, -1e-4, 0.0, 1e-4, 2.5e-4]), 1.5e-4),
                               [-1.5e-4, 0.0, 0.0, 0.0, 1e-4], atol=1e-15)
    assert dead_zone(-2e-4, 1.5e-4) == pytest.approx(-0.5e-4)
    assert dead_zone(1e-4, 1.5e-4) == 0.0


def test_torsional_residual_with_backlash_vanishes_through_the_dead_zone(joint):
    # The deflection the encoders see is tau / K_eq plus half the play on the side the load
    # pulls to; inside the play (tau = 0) anything within +-b/2 is healthy.
    b = 3e-4
    g = TorsionalSpring(dataclasses.replace(joint, backlash_rad=b), MonitorSettings())
    theta_l = np.array([0.3, 0.3, 0.3, 0.3])
    tau = np.array([20.0, -5.0, 0.0, 0.0])
    deflection = tau / joint.k_eq + 0.5 * b * np.sign(tau) + np.array([0, 0, 1e-4, -1.4e-4])
    x = {"theta_m": joint.gear_ratio * (theta_l + deflection), "theta_l": theta_l,
         "tau_sea": tau}
    np.testing.assert_allclose(g.residual(x), 0.0, atol=1e-9)
    one = {k: float(v[0]) for k, v in x.items()}
    assert g.residual(one) == pytest.approx(0.0, abs=1e-9)
    # Without the play in the model, the same healthy joint leaves K_eq b / 2 = 0.69 N·m.
    plain = TorsionalSpring(joint, MonitorSettings()).residual(x)
    assert plain[0] == pytest.approx(0.5 * b * joint.k_eq)


def test_spring_torque_is_the_polynomial():
    d = np.array([-2e-3, -5e-4, 0.0, 1e-3, 3e-3])
    k, terms = 5000.0, (2.0e5, -1.0e7, 3.0e9)
    want = k * d + terms[0] * d**2 + terms[1] * d**3 + terms[2] * d**4
    np.testing.assert_allclose(spring_torque(d, k, terms), want, rtol=1e-12)
    assert spring_torque(1e-3, k, terms) == pytest.approx(float(want[3]), rel=1e-12)
    # no terms: exactly the linear spring, bit for bit
    assert np.array_equal(spring_torque(d, k), k * d) and spring_torque(1e-3, k, ()) == k * 1e-3


def test_spring_slope_is_the_polynomials_derivative():
    d = np.array([-2e-3, 0.0, 1e-3, 3e-3])
    k, terms = 5000.0, (2.0e5, -1.0e7, 3.0e9)
    want = k + 2 * terms[0] * d + 3 * terms[1] * d**2 + 4 * terms[2] * d**3
    np.testing.assert_allclose(spring_slope(d, k, terms), want, rtol=1e-12)
    h = 1e-7  # and a central difference of spring_torque agrees
    np.testing.assert_allclose((spring_torque(d + h, k, terms) - spring_torque(d - h, k, terms))
                               / (2 * h), want, rtol=1e-6)
    assert spring_slope(0.3, k) == k


def test_outside_the_calibrated_range_the_residual_is_the_distance_to_the_band(joint):
    """
    Take r1 as the distance of the torque from the band between f and its tangent g.

    Past the range's end a, the truth may lie anywhere between the characteristic f and its
    tangent g at a: r1 is 0 for a torque between them, else minus the distance beyond the
    nearer one (a torque above both is a negative residual, as for r1 = f - tau_sea).
    """
    k, terms, lo, hi = 5730.0, (-2.0e5, 1.0e7), 0.002, 0.005
    j = dataclasses.replace(joint, k_eq=k, spring_terms=terms, spring_range_rad=(lo, hi))
    g = TorsionalSpring(j, MonitorSettings())
    d = np.array([0.001, 0.003, 0.008, 0.008, 0.008, -0.004, 0.0035, 0.00499])
    f = spring_torque(d, k, terms)
    edge = np.where(d > hi, hi, lo)
    tangent = spring_torque(edge, k, terms) + spring_slope(edge, k, terms) * (d - edge)
    upper, lower = np.maximum(f, tangent), np.minimum(f, tangent)
    tau = np.array([f[0] - 0.3, f[1] + 0.2, 0.5 * (f[2] + tangent[2]), upper[3] + 1.5,
                    lower[4] - 0.7, f[5], f[6], f[7] + 0.1])
    theta_l = np.full(d.size, 0.4)
    x = {"theta_m": j.gear_ratio * (theta_l + d), "theta_l": theta_l, "tau_sea": tau}
    r = g.residual(x)
    # at 8 mrad, 3 mrad past hi: f - g = f''(hi) / 2 (3e-3)^2 + c_3 (3e-3)^3, with
    # f''(hi) = 2 c_2 + 6 c_3 hi = -1e5: -0.45 + 0.27 = -0.18 N·m, the band's width
    assert (f - tangent)[2] == pytest.approx(-0.18, rel=1e-9)
    np.testing.assert_allclose(r, [0.3, -0.2, 0.0, -1.5, 0.7, 0.0, 0.0, -0.1], atol=1e-9)
    # the torque at the polynomial and at the tangent are both healthy out there
    for curve in (f, tangent):
        np.testing.assert_allclose(g.residual(dict(x, tau_sea=curve))[2:5], 0.0, atol=1e-9)
    # what is outside is reported, with its deflection; inside is NaN
    np.testing.assert_allclose(g.outside, [0.001, np.nan, 0.008, 0.008, 0.008, -0.004, np.nan,
                                           np.nan], atol=1e-12, equal_nan=True)
    # one sample at a time gives the same
    for n in range(d.size):
        one = {key: float(v[n]) for key, v in x.items()}
        assert float(g.residual(one)) == pytest.approx(r[n], abs=1e-9)
    # within the range, and without one, the characteristic itself
    plain = TorsionalSpring(dataclasses.replace(j, spring_range_rad=()), MonitorSettings())
    assert not plain.watches_range
    np.testing.assert_array_equal(r[[1, 6, 7]], plain.residual(x)[[1, 6, 7]])


def test_a_linear_spring_out_of_its_range_is_only_reported(joint):
    j = dataclasses.replace(joint, spring_range_rad=(0.002, 0.005))
    theta_l = np.full(3, 0.2)
    d = np.array([0.001, 0.003, 0.009])
    x = {"theta_m": j.gear_ratio * (theta_l + d), "theta_l": theta_l,
         "tau_sea": j.k_eq * d + np.array([0.4, -0.4, 2.0])}
    g = TorsionalSpring(j, MonitorSettings())
    np.testing.assert_allclose(g.residual(x), [-0.4, 0.4, -2.0], atol=1e-9)
    assert np.isfinite(g.outside).tolist() == [True, False, True]


def test_torsional_residual_with_eq_15s_quadratic_term(joint):
    # eq. (15) with G_1 = G_r: tau = K1 d + K2 d^2 (the package's sign of d), K1 = 100 N·m/deg,
    # K2 = 0.02 N·m/deg^2. The characteristic explains it to rounding; the linear K1 leaves
    # K2 d^2, and the paper's K_eq = 80 N·m/deg leaves the fifth of K1 d besides.
    k1, k2 = math.degrees(100.0), 0.02 * math.degrees(1.0) ** 2
    theta_l = np.array([0.3, -0.8, 1.1])
    d = np.array([0.02, -0.015, 0.004])  # up to 115 N·m, the paper's amplitudes
    x = {"theta_m": joint.gear_ratio * (theta_l + d), "theta_l": theta_l,
         "tau_sea": k1 * d + k2 * d * d}
    curved = TorsionalSpring(dataclasses.replace(joint, k_eq=k1, spring_terms=(k2,)),
                             MonitorSettings())
    np.testing.assert_allclose(curved.residual(x), 0.0, atol=1e-9)
    one = {key: float(v[1]) for key, v in x.items()}
    assert curved.residual(one) == pytest.approx(0.0, abs=1e-9)
    linear = TorsionalSpring(dataclasses.replace(joint, k_eq=k1), MonitorSettings())
    np.testing.assert_allclose(linear.residual(x), -k2 * d * d, rtol=1e-6)
    # The prediction isolation uses is the slope at zero deflection, K_eq, for both.
    assert curved.fault_response("theta_l") == linear.fault_response("theta_l")


def test_joint_dynamics_with_torque_ripple_reads_theta_m_and_explains_the_ripple(joint):
    # The motor torque at the output gains a sin(n theta_m) + c cos(n theta_m), so the current
    # that eq. (4) needs is smaller by that over K_T G_r.
    n, a, c = 24.0, -0.5, 0.2
    x = dynamics_signals(joint)
    x["theta_m"] = joint.gear_ratio * (x["theta_l"] + x["tau_sea"] / joint.k_sea)
    ripple = a * np.sin(n * x["theta_m"]) + c * np.cos(n * x["theta_m"])
    x["i_m"] = x["i_m"] - ripple / (joint.k_t * joint.gear_ratio)
    plain = JointDynamics(joint, MonitorSettings())
    ripply = dataclasses.replace(joint, ripple_cycles_per_rev=n, ripple_sin=a, ripple_cos=c)
    model = JointDynamics(ripply, MonitorSettings())
    assert model.inputs == ("theta_m", "theta_l", "tau_sea", "i_m")
    assert plain.inputs == ("theta_l", "tau_sea", "i_m")
    late = T >= 2 * model.settling_time_s
    r = model.residual(x)
    rms_plain = np.sqrt(np.mean(plain.residual(x)[late] ** 2))
    assert rms_plain > 0.1  # the ripple seen through P, which filters most of it here
    assert np.max(np.abs(r[late])) < 2e-3
    # One sample at a time gives the same residual as the whole array.
    step = JointDynamics(ripply, MonitorSettings())
    one = [step.residual({k: float(v[i]) for k, v in x.items()}) for i in range(300)]
    np.testing.assert_allclose(one, r[:300], rtol=1e-12, atol=1e-9)


def dynamics_signals(joint, w=2 * math.pi * 0.7):
    """theta_l and tau_sea chosen freely; theta_g from eq. (5), i_m from eq. (4)."""
    a, tq, psi = 0.5, 20.0, 0.4
    theta_l = 1.2 + a * np.sin(w * T)
    tau = 15.0 + tq * np.sin(w * T + psi)
    dtau, ddtau = tq * w * np.cos(w * T + psi), -tq * w * w * np.sin(w * T + psi)
    dth, ddth = a * w * np.cos(w * T), -a * w * w * np.sin(w * T)
    k = joint.k_sea
    dg, ddg = dth + dtau / k, ddth + ddtau / k  # theta_g = theta_l + tau / K_SEA
    i_m = (joint.inertia * ddg + joint.damping * dg + tau) / (joint.k_t * joint.gear_ratio)
    return {"theta_l": theta_l, "tau_sea": tau, "i_m": i_m}


def test_joint_dynamics_residual_vanishes_on_eqs_4_and_5(joint):
    g = JointDynamics(joint, MonitorSettings())
    x = dynamics_signals(joint)
    r = g.residual(x)
    # The joint moves at t = 0, so the steady-state start is off and the lightly damped poles
    # ring; by the settling time the ringing is down to 1e-3 of its start. What remains after
    # that is Tustin's frequency warping at 0.7 Hz, (w T)^2 / 12 ~ 2e-6 relative.
    start = np.max(np.abs(r[:50]))
    assert start > 10.0  # the start transient the warm-up must cover
    assert np.max(np.abs(r[T >= g.settling_time_s])) < 1e-3 * start + 2e-3
    assert np.max(np.abs(r[T >= 2 * g.settling_time_s])) < 2e-3


def test_joint_dynamics_with_coulomb_friction_explains_a_joint_with_friction(joint):
    # Eq. (4) with -F_c tanh(w_g / w_c) at the gearbox output: i_m carries the friction.
    f_c, w_c = 0.5, 0.1
    x = dynamics_signals(joint)
    w = 2 * math.pi * 0.7
    w_g = 0.5 * w * np.cos(w * T) + 20.0 * w * np.cos(w * T + 0.4) / joint.k_sea  # as there
    x["i_m"] = x["i_m"] + f_c * np.tanh(w_g / w_c) / (joint.k_t * joint.gear_ratio)
    plain = JointDynamics(joint, MonitorSettings())
    model = JointDynamics(dataclasses.replace(joint, coulomb_friction=f_c,
                                              coulomb_velocity_rad_s=w_c), MonitorSettings())
    late = T >= 2 * model.settling_time_s
    rms_plain = np.sqrt(np.mean(plain.residual(x)[late] ** 2))
    rms_model = np.sqrt(np.mean(model.residual(x)[late] ** 2))
    # Without the term the residual is the friction seen through H_i (0.51 N·m RMS here);
    # with it, what remains (0.034 N·m) is the velocity estimate's lag at the reversals: the
    # differentiator's 1.6 ms at 100 Hz against 9.7 rad/s² there, 0.015 rad/s of w_c's 0.1.
    assert rms_plain > 0.3
    assert rms_model < 0.1 * rms_plain


def test_joint_dynamics_residual_sees_a_torque_offset(joint):
    g = JointDynamics(joint, MonitorSettings())
    x = dynamics_signals(joint)
    x["tau_sea"] = x["tau_sea"] + 3.0
    r = g.residual(x)
    assert np.mean(r[T >= g.settling_time_s]) == pytest.approx(3.0, abs=2e-3)


def test_joint_dynamics_at_rest_has_no_start_transient(joint):
    # A joint held at theta_l = 1.2 rad against 30 N·m: eq. (4) at rest, K_T G_r i = tau.
    g = JointDynamics(joint, MonitorSettings())
    n = 3000
    tau = np.full(n, 30.0)
    x = {"theta_l": np.full(n, 1.2), "tau_sea": tau,
         "i_m": tau / (joint.k_t * joint.gear_ratio)}
    assert np.max(np.abs(g.residual(x))) < 1e-9


def electrical_signals(joint, w=2 * math.pi * 1.3):
    i_m = 3.0 + 2.0 * np.sin(w * T)
    theta_m = 100.0 + 50.0 * np.sin(0.5 * w * T + 0.3)
    dtheta_m = 50.0 * 0.5 * w * np.cos(0.5 * w * T + 0.3)
    v_m = joint.resistance * i_m + joint.inductance * 2.0 * w * np.cos(w * T) \
        + joint.k_e * dtheta_m  # eq. (10)
    return {"theta_m": theta_m, "dtheta_m": dtheta_m, "i_m": i_m, "v_m": v_m}


@pytest.mark.parametrize("source", ["differentiate", "measured"])
def test_electrical_residual_vanishes_on_eq_10(joint, source):
    j = dataclasses.replace(joint, velocity_source=source)
    g = ElectricalMotor(j, MonitorSettings())
    assert g.inputs[0] == ("theta_m" if source == "differentiate" else "dtheta_m")
    x = electrical_signals(j)
    r = g.residual(x)
    assert np.max(np.abs(r[T >= 0.5])) < 1e-4  # volts; Tustin warping of d/dt at 1.3 Hz


def test_electrical_without_inductance_is_eq_11(joint):
    j = dataclasses.replace(joint, inductance=0.0)
    g = ElectricalMotor(j, MonitorSettings())
    x = electrical_signals(j)
    x["v_m"] = j.resistance * x["i_m"] + j.k_e * x["dtheta_m"]
    assert np.max(np.abs(g.residual(x)[T >= 0.5])) < 1e-4


def test_electrical_residual_sees_a_voltage_offset(joint):
    g = ElectricalMotor(joint, MonitorSettings())
    x = electrical_signals(joint)
    x["v_m"] = x["v_m"] + 0.5
    assert np.mean(g.residual(x)[T >= 0.5]) == pytest.approx(0.5, abs=1e-4)


def test_reset_restarts_generators_in_steady_state(joint):
    settings = MonitorSettings()
    for cls, x in ((JointDynamics, dynamics_signals(joint)),
                   (ElectricalMotor, electrical_signals(joint))):
        g = cls(joint, settings)
        g.residual(x)
        g.restart()
        held = {k: np.full(100, v[-1]) for k, v in x.items()}
        r = g.residual(held)
        assert np.ptp(r) < 1e-9  # constant input from a fresh steady state: constant output


# -- rigid joints ---------------------------------------------------------------------------

def rigid_joint(joint, **kw):
    return dataclasses.replace(joint, transmission="rigid", k_sea=math.inf, k_eq=math.nan,
                               constraints=("joint_dynamics",), **kw)


def rigid_signals(joint, w=2 * math.pi * 0.5):
    """Return a rigid joint's signals on eq. (8) with K_SEA -> inf (tau = K_i i - J a - B v)."""
    theta = 0.3 + 0.8 * np.sin(w * T)
    i_m = 1.0 + 0.5 * np.sin(3 * w * T + 0.2)
    tau = (joint.k_t * joint.gear_ratio * i_m + joint.inertia * w * w * 0.8 * np.sin(w * T)
           - joint.damping * 0.8 * w * np.cos(w * T))
    return {"theta_l": theta, "tau_sea": tau, "i_m": i_m}


def test_a_rigid_joint_residual_vanishes_on_its_dynamics_and_sees_a_torque_bias(joint):
    rigid = rigid_joint(joint)
    x = rigid_signals(rigid)
    settings = MonitorSettings()
    warm = T > 1.0  # past the 20 Hz low-pass's settling
    r = JointDynamics(rigid, settings).residual(x)
    # The terms reach K_T G_r i_m = 11 N·m; the residual is their discretisation error.
    assert np.abs(r[warm]).max() < 1e-3
    # The low-pass has unit gain at DC: a 0.5 N·m torque bias reads as r2 = 0.5 N·m.
    biased = JointDynamics(rigid, settings).residual(dict(x, tau_sea=x["tau_sea"] + 0.5))
    np.testing.assert_allclose(biased[warm], 0.5, atol=1e-3)


def test_motor_dynamics_vanishes_on_eq_4_with_the_gearbox_angle_from_theta_m(joint):
    # theta_m = G_r theta_g, with theta_g = theta_l + tau / K_SEA and i_m from eq. (4).
    x = dynamics_signals(joint)
    x["theta_m"] = joint.gear_ratio * (x["theta_l"] + x["tau_sea"] / joint.k_sea)
    g = MotorDynamics(joint, MonitorSettings())
    r = g.residual(x)
    # The joint moves at t = 0: the 20 Hz Butterworth rings off its steady-state start (tens of
    # N·m) for a few of its settling times; the rest is Tustin's warping at 0.7 Hz.
    assert np.max(np.abs(r[:50])) > 10.0
    assert np.max(np.abs(r[T >= 3 * g.settling_time_s])) < 2e-3
    # It reads no load angle: a bias there changes nothing, and a torque bias shows whole.
    assert np.array_equal(r, MotorDynamics(joint, MonitorSettings()).residual(
        dict(x, theta_l=x["theta_l"] + 0.1)))
    biased = MotorDynamics(joint, MonitorSettings()).residual(dict(x, tau_sea=x["tau_sea"] + 2.0))
    assert np.allclose(biased[T >= 1.0] - r[T >= 1.0], 2.0, atol=1e-6)


def test_motor_velocity_vanishes_when_the_velocity_is_the_angles_derivative(joint):
    w = 2 * math.pi * 1.3
    x = {"theta_m": 50.0 + 20.0 * np.sin(w * T), "dtheta_m": 20.0 * w * np.cos(w * T)}
    g = MotorVelocity(joint, MonitorSettings())
    r = g.residual(x)
    # Starts in steady state (the derivative of a constant: 0) while the angle moves; after
    # the 100 Hz pair settles, Tustin's warping of a 1.3 Hz sine is left, far below 1e-3 rad/s.
    assert np.max(np.abs(r[T >= 0.1])) < 1e-3
    assert g.inputs == ("theta_m", "dtheta_m")
