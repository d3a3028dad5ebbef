"""The simulator's optional nuisance physics: heating, backlash, ripple, payload, sensor drift."""
import dataclasses
import math

import numpy as np
import pytest

from sea_diagnostics.core.validation import ParameterError, flatten
from sea_diagnostics.io.param_files import load_node_parameters
from sea_diagnostics.sim.plant import PlantParams, SeaPlant, SeaPlantBatch, Trajectory
from sea_diagnostics.sim.sensors import SensorBank, SensorSpec, play
from sea_diagnostics.sim.simulation import JointSimConfig, SimulationConfig

from conftest import CONFIG


def hold(angle):
    """Return a trajectory that holds ``angle`` [rad] from rest."""
    return Trajectory(start=angle, center=angle, amplitudes=(), frequencies_hz=(), phases=())


def test_winding_heats_as_a_first_order_model_and_the_voltage_follows():
    # At rest holding gravity the current i0 is constant, so with alpha = 0 the rise is
    # R_th i0² R0 (1 - exp(-t / tau_th)) exactly (the model is stepped exactly per sample).
    p = dataclasses.replace(PlantParams(), thermal_resistance_k_per_w=5.0,
                            thermal_time_constant_s=2.0, resistance_temp_coeff_per_k=0.0)
    out = SeaPlant(p, hold(1.0)).advance(4000)
    i0 = p.gravity_torque * math.sin(1.0) / (p.k_t * p.gear_ratio)
    t = np.arange(4000) / 1000.0
    np.testing.assert_allclose(out["temperature_rise_k"],
                               5.0 * i0 ** 2 * p.resistance * (1.0 - np.exp(-t / 2.0)),
                               rtol=1e-3, atol=1e-6)
    # With copper's coefficient the steady rise solves T = R_th i0² R0 (1 + alpha T), and at
    # rest (no back-EMF) the drive applies the hot winding's R i0.
    # (the time constant grows to tau_th / (1 - alpha loss), 2.3 s here)
    hot = dataclasses.replace(p, resistance_temp_coeff_per_k=0.00393,
                              initial_temperature_rise_k=20.0)
    out = SeaPlant(hot, hold(1.0)).advance(30000)
    loss = 5.0 * i0 ** 2 * p.resistance
    steady = loss / (1.0 - 0.00393 * loss)
    assert out["temperature_rise_k"][0] == 20.0
    assert out["temperature_rise_k"][-1] == pytest.approx(steady, rel=1e-3)
    r_hot = p.resistance * (1.0 + 0.00393 * steady)
    assert out["v_m"][-1000:].mean() == pytest.approx(r_hot * i0, rel=1e-3)


def test_backlash_adds_half_its_width_to_the_deflection_at_rest():
    p = dataclasses.replace(PlantParams(), backlash_rad=2e-3)
    for angle in (1.0, -1.0):  # the load pulls to either side
        # The controller does not know the backlash: the joint settles a little off the angle.
        out = {k: v[-500:] for k, v in SeaPlant(p, hold(angle)).advance(3000).items()}
        tau = p.gravity_torque * np.sin(out["theta_l"])
        deflection = out["theta_m"] / p.gear_ratio - out["theta_l"]
        np.testing.assert_allclose(out["tau_sea"], tau, rtol=1e-5)
        # K2's term is 1e-3 N·m: the deflection is tau / K1 + sign(tau) b / 2 to 1e-6 rad
        np.testing.assert_allclose(deflection, tau / p.k1 + math.copysign(1e-3, angle),
                                   atol=1e-6)
    # Inside the dead zone the spring carries no linear torque.
    q = PlantParams(k2=0.0, backlash_rad=2e-3)
    assert q.spring_torque(q.gear_ratio * 0.9e-3, 0.0) == 0.0
    assert q.spring_torque(q.gear_ratio * 1.5e-3, 0.0) == pytest.approx(q.k1 * 0.5e-3)


def test_torque_ripple_is_a_torque_periodic_in_the_motor_angle():
    # At rest the motor-side balance is K_T G_r i = tau_sea + ripple sin(c theta_m): the
    # ripple is what the current holds beyond the spring.
    p = dataclasses.replace(PlantParams(), ripple_torque=0.5, ripple_cycles_per_rev=24.0,
                            gravity_torque=10.0)
    out = SeaPlant(p, hold(0.3)).advance(5000)
    extra = p.k_t * p.gear_ratio * out["i_m"][-1] - out["tau_sea"][-1]
    expected = 0.5 * math.sin(24.0 * out["theta_m"][-1])
    assert abs(expected) > 0.05  # the held angle is not a zero of the ripple
    assert extra == pytest.approx(expected, abs=2e-3)


def test_payload_steps_gravity_and_inertia_at_its_time():
    p = dataclasses.replace(PlantParams(), payload_start_s=1.0, payload_inertia=0.3,
                            payload_gravity_torque=5.0)
    out = SeaPlant(p, hold(1.0)).advance(4000)
    np.testing.assert_allclose(out["tau_sea"][900:1000], 40.0 * math.sin(1.0), rtol=1e-4)
    # The controller does not know the payload: its PD holds the new torque with an angle error.
    after = out["tau_sea"][-1] / math.sin(out["theta_l"][-1])
    assert after == pytest.approx(45.0, rel=1e-3)
    assert abs(out["theta_l"][-1] - 1.0) > 1e-3
    assert p.after_payload().load_inertia == pytest.approx(0.9)
    assert p.after_payload().after_payload() == p.after_payload()


def test_nuisances_are_chunk_invariant_and_batch_equals_single():
    real = dataclasses.replace(
        PlantParams(), thermal_resistance_k_per_w=5.0, thermal_time_constant_s=5.0,
        initial_temperature_rise_k=30.0, backlash_rad=3e-4, ripple_torque=0.5,
        ripple_cycles_per_rev=24.0, payload_start_s=0.8, payload_inertia=0.3,
        payload_gravity_torque=4.0)
    early = dataclasses.replace(real, payload_start_s=0.35)
    members = [(real, Trajectory()), (early, Trajectory()), (PlantParams(), Trajectory())]
    whole = [SeaPlant(p, tr).advance(1500) for p, tr in members]
    batch = SeaPlantBatch(members)
    singles = [SeaPlant(p, tr) for p, tr in members]
    for a, b in ((0, 350), (350, 810), (810, 1500)):  # chunks cut at and across the switches
        got = batch.advance(b - a)
        for j, plant in enumerate(singles):
            part = plant.advance(b - a)
            for key, want in whole[j].items():
                np.testing.assert_allclose(part[key], want[a:b], rtol=1e-12, atol=1e-12,
                                           err_msg=key)
                np.testing.assert_allclose(got[key][:, j] if got[key].ndim == 2 else got[key],
                                           want[a:b], rtol=1e-9, atol=1e-11, err_msg=key)


def test_default_plant_has_no_nuisance():
    out = SeaPlant(PlantParams(), Trajectory()).advance(10)
    assert not np.any(out["temperature_rise_k"])
    assert not PlantParams().has_payload_change


@pytest.mark.parametrize("fields, match", [
    ({"payload_inertia": -0.6}, r"load_inertia \+ payload_inertia must be > 0 kg·m², "
                                r"got 0\.6 \+ -0\.6"),
    ({"payload_gravity_torque": -41.0}, r"gravity_torque \+ payload_gravity_torque must be "
                                        r">= 0 N·m, got 40 \+ -41"),
])
def test_impossible_payload_is_refused(fields, match):
    with pytest.raises(ParameterError, match=match):
        PlantParams(**fields)


def test_bad_nuisance_parameter_is_refused():
    with pytest.raises(ParameterError, match=r"j\.plant\.backlash_rad must be >= 0 rad"):
        JointSimConfig.from_mapping("j", {"plant": {"backlash_rad": -1e-3}})
    with pytest.raises(ParameterError, match=r"j\.drift\.tau_sea must be >= 0 N·m/√s"):
        JointSimConfig.from_mapping("j", {"drift": {"tau_sea": -1.0}})
    with pytest.raises(ParameterError, match=r"j\.creep\.tau_sea is not a simulator joint "
                                             r"parameter; allowed groups: plant, trajectory, "
                                             r"noise, quantum, drift, hysteresis, fault"):
        JointSimConfig.from_mapping("j", {"creep": {"tau_sea": 1.0}})


def test_play_operator_equals_its_recursion():
    rng = np.random.default_rng(5)
    x = np.cumsum(rng.standard_normal(1000))
    for width, start in ((0.7, 0.3), (0.0, 0.0), (100.0, -2.0)):
        want = np.empty_like(x)
        y = start
        for k, xk in enumerate(x):
            y = min(max(y, xk - width), xk + width)
            want[k] = y
        np.testing.assert_array_equal(play(x, width, start), want)
    assert play(np.array([]), 1.0, 0.0).size == 0


def test_sensor_hysteresis_and_drift_are_chunk_invariant_and_leave_the_noise_alone():
    specs = {"tau_sea": SensorSpec(noise_std=0.2, drift=0.05, hysteresis=0.1)}
    x = {"tau_sea": 10.0 * np.sin(np.linspace(0.0, 20.0, 3000))}
    whole = SensorBank(specs, np.random.SeedSequence(3)).read(x)["tau_sea"]
    bank = SensorBank(specs, np.random.SeedSequence(3))
    parts = [bank.read({"tau_sea": x["tau_sea"][a:b]})["tau_sea"]
             for a, b in ((0, 1000), (1000, 1001), (1001, 3000))]
    np.testing.assert_allclose(np.concatenate(parts), whole, rtol=0, atol=1e-12)
    # Same seed without drift and hysteresis: the noise draws are the same ones.
    plain = SensorBank({"tau_sea": SensorSpec(noise_std=0.2)},
                       np.random.SeedSequence(3)).read(x)["tau_sea"]
    offset = whole - play(x["tau_sea"], 0.1, x["tau_sea"][0]) - (plain - x["tau_sea"])
    # what is left is the walk: increments of drift / sqrt(rate)
    assert np.std(np.diff(offset)) == pytest.approx(0.05 / math.sqrt(1000.0), rel=0.1)


def test_drift_spreads_as_a_random_walk():
    # After T seconds the offset's standard deviation is drift sqrt(T): 400 sensors, 2 s.
    spec = {"i_m": SensorSpec(drift=0.01)}
    ends = [SensorBank(spec, np.random.SeedSequence(s), 500.0).read(
        {"i_m": np.zeros(1000)})["i_m"][-1] for s in range(400)]
    assert np.std(ends) == pytest.approx(0.01 * math.sqrt(2.0), rel=0.1)


def test_realistic_profile_is_the_paper_joint_with_the_nuisances_on():
    paper = flatten(load_node_parameters(CONFIG / "paper_simulator.yaml", "sea_simulator"))
    real = flatten(load_node_parameters(CONFIG / "realistic_simulator.yaml", "sea_simulator"))
    nuisances = {"timing", "drift", "hysteresis"}
    plant_nuisances = {f.name for f in dataclasses.fields(PlantParams)} - {
        k.split(".")[-1] for k in paper if ".plant." in k}
    for key, value in real.items():
        group = key.split(".")[-2] if key.count(".") >= 2 else key.split(".")[0]
        if key.split(".")[0] in nuisances or group in nuisances \
                or key.split(".")[-1] in plant_nuisances:
            continue
        assert paper[key] == value, key
    config = SimulationConfig.from_mapping(real)
    joint = config.joints[0]
    assert config.timing.jitter_periods > 0 and config.timing.loss_probability > 0
    assert joint.plant.thermal_resistance_k_per_w > 0 and joint.plant.backlash_rad > 0
    assert joint.plant.ripple_torque > 0 and joint.plant.has_payload_change
    assert joint.sensors["tau_sea"].drift > 0 and joint.sensors["tau_sea"].hysteresis > 0
