"""The simulated joint: physics, trajectory, seeding and chunk invariance."""
import math

import numpy as np
import pytest

from sea_diagnostics.core.validation import ParameterError
from sea_diagnostics.sim.plant import PlantParams, SeaPlant, Trajectory
from sea_diagnostics.sim.simulation import (JointSimConfig, SimChunk, Simulation, SimulationConfig)


def test_paper_spring_in_si_units():
    p = PlantParams()
    # docs/method.md, the paper's scenario: K1 = 100 N·m/deg, K2 = 0.02 N·m/deg², G1 = 105.05,
    # G_r = 105.
    deg = math.pi / 180.0
    assert p.k1 == pytest.approx(100.0 / deg, rel=1e-9)
    assert p.k2 == pytest.approx(0.02 / deg ** 2, rel=1e-9)
    # One degree of deflection at theta_l = 0: 100 N·m plus K2 (G_r/G1 deg)^2.
    theta_m = p.gear_ratio * deg
    expected = 100.0 + 0.02 * (p.gear_ratio / p.g1) ** 2
    assert p.spring_torque(theta_m, 0.0) == pytest.approx(expected, rel=1e-9)


def test_a_spring_characteristic_in_the_plant_is_the_monitors():
    # A polynomial spring through a dead zone (k2 = 0, so that eq. (15)'s G1 term is out):
    # the true torque is the characteristic of the true deflection, and the monitor's
    # torsional constraint given the same characteristic leaves nothing of it.
    import dataclasses

    from sea_diagnostics.core.constraints import TorsionalSpring
    from sea_diagnostics.core.params import JointParams, MonitorSettings
    terms = (-2.0e5, 1.0e7)  # -10 and +3.4 N·m at 7 mrad: stiffer one way than the other
    p = PlantParams(k2=0.0, backlash_rad=2e-4, spring_terms=terms)
    out = SeaPlant(p, Trajectory()).advance(6000)
    assert np.ptp(out["tau_sea"]) > 20.0  # the sweep spans the characteristic
    np.testing.assert_allclose(p.spring_torque(out["theta_m"], out["theta_l"]), out["tau_sea"],
                               rtol=1e-12, atol=1e-9)
    joint = JointParams(name="j", gear_ratio=p.gear_ratio, k_eq=p.k1, backlash_rad=2e-4,
                        spring_terms=terms, k_sea=p.k1, inertia=p.inertia,
                        damping=p.damping, k_t=p.k_t, resistance=p.resistance, k_e=p.k_e,
                        thresholds={"torsional_spring": 1.0})
    x = {s: out[s] for s in ("theta_m", "theta_l", "tau_sea")}
    r = TorsionalSpring(joint, MonitorSettings()).residual(x)
    np.testing.assert_allclose(r, 0.0, atol=1e-9)
    linear = TorsionalSpring(dataclasses.replace(joint, spring_terms=()), MonitorSettings())
    assert np.max(np.abs(linear.residual(x))) > 1.0  # what a linear K_eq leaves
    with pytest.raises(ParameterError, match=r"spring_terms must hold at most 4 numbers "
                                             r"\(c_2 \.\.\. c_5\), got 5: \[1, 2, 3, 4, 5\]"):
        PlantParams(spring_terms=(1, 2, 3, 4, 5))


def test_reflected_inertia_and_damping():
    p = PlantParams()
    assert p.inertia == pytest.approx(1.5e-5 * 105 ** 2 + 0.01)
    assert p.damping == pytest.approx(2.0e-5 * 105 ** 2 + 0.8)


def test_joint_starts_at_rest_in_equilibrium_and_stays():
    p = PlantParams()
    hold = Trajectory(start=1.2, center=1.2, amplitudes=(), frequencies_hz=(), phases=())
    out = SeaPlant(p, hold).advance(3000)
    tau_g = p.gravity_torque * math.sin(1.2)
    # The controller's deflection feed-forward is linear in K1 while eq. (15) adds K2 q^2
    # (1e-3 N·m here), so the joint settles 1e-6 rad away from the exact equilibrium.
    np.testing.assert_allclose(out["theta_l"], 1.2, atol=1e-6)
    np.testing.assert_allclose(out["tau_sea"], tau_g, rtol=1e-4)
    np.testing.assert_allclose(out["i_m"], tau_g / (p.k_t * p.gear_ratio), rtol=1e-4)
    np.testing.assert_allclose(out["dtheta_m"], 0.0, atol=1e-3)  # motor side, rad/s
    np.testing.assert_allclose(p.spring_torque(out["theta_m"], out["theta_l"]), out["tau_sea"],
                               rtol=1e-12)


def test_trajectory_starts_at_rest_and_derivatives_are_consistent():
    tr = Trajectory()
    t = np.arange(0.0, 4.0, 1e-4)
    th, dth, ddth = tr.evaluate(t)
    assert th[0] == tr.start and dth[0] == 0.0 and ddth[0] == 0.0
    np.testing.assert_allclose(np.gradient(th, t)[1:-1], dth[1:-1], atol=1e-5)
    # The jerk steps at the end of the ramp: one central difference there is off by h * jerk.
    np.testing.assert_allclose(np.gradient(dth, t)[1:-1], ddth[1:-1], atol=2e-3)


def test_controller_tracks_the_trajectory():
    out = SeaPlant(PlantParams(), Trajectory()).advance(10000)
    assert np.max(np.abs(out["theta_l"] - out["theta_d"])) < 0.005
    assert np.max(np.abs(out["i_m"])) < PlantParams().current_limit


def test_finer_integration_changes_little():
    p, tr = PlantParams(), Trajectory()
    coarse = SeaPlant(p, tr, internal_rate_hz=5000.0).advance(5000)
    fine = SeaPlant(p, tr, internal_rate_hz=20000.0).advance(5000)
    assert np.max(np.abs(coarse["tau_sea"] - fine["tau_sea"])) < 0.01
    assert np.max(np.abs(coarse["v_m"] - fine["v_m"])) < 0.01


def test_internal_rate_must_be_a_multiple_of_the_sample_rate():
    with pytest.raises(ParameterError, match=r"internal_rate_hz must be an integer multiple of "
                                             r"the sample rate 1000 Hz, got 2500\.0"):
        SeaPlant(PlantParams(), Trajectory(), 1000.0, 2500.0)


def test_simulation_is_seeded_and_chunk_invariant(simulator_config):
    whole = Simulation(simulator_config).advance(3000)["sea_joint"]
    sim = Simulation(simulator_config)
    rng = np.random.default_rng(11)
    parts, done = [], 0
    while done < 3000:
        n = int(min(rng.integers(1, 400), 3000 - done))
        parts.append(sim.advance(n)["sea_joint"])
        done += n
    chunked = SimChunk.concatenate(parts)
    for k in whole.measured:
        np.testing.assert_allclose(chunked.measured[k], whole.measured[k], rtol=1e-12, atol=0)
    other = Simulation(SimulationConfig(joints=simulator_config.joints, seed=99)).advance(3000)
    assert not np.array_equal(other["sea_joint"].measured["tau_sea"], whole.measured["tau_sea"])
    np.testing.assert_array_equal(other["sea_joint"].true["tau_sea"], whole.true["tau_sea"])


def test_sensor_noise_and_quantisation(simulator_config):
    rec = Simulation(simulator_config).advance(5000)["sea_joint"]
    spec = simulator_config.joints[0].sensors
    for name in ("theta_l", "i_m"):
        q = spec[name].quantum
        y = rec.measured[name]
        np.testing.assert_allclose(y / q, np.round(y / q), atol=1e-6)
    err = rec.measured["tau_sea"] - rec.true["tau_sea"]
    assert np.std(err) == pytest.approx(spec["tau_sea"].noise_std, rel=0.05)
    assert abs(np.mean(err)) < 4 * spec["tau_sea"].noise_std / math.sqrt(err.size)


@pytest.mark.parametrize("section, match", [
    ({"plant": {"k1": -1.0}}, r"j\.plant\.k1 must be > 0 N·m/rad, got -1\.0"),
    ({"plant": {"inductance": 0.0}}, r"j\.plant\.inductance must be > 0 H, got 0\.0"),
    ({"plant": {"k3": 1.0}}, r"j\.plant\.k3 is not a parameter here; allowed: "),
    ({"trajectory": {"amplitudes": [0.1, 0.2, 0.3]}},
     r"j\.trajectory\.amplitudes, j\.trajectory\.frequencies_hz and j\.trajectory\.phases must "
     r"have the same length, got 3, 2 and 2"),
    ({"trajectory": {"frequencies_hz": [-1.0, 0.5]}},
     r"j\.trajectory\.frequencies_hz must be > 0 Hz, got -1\.0"),
    ({"trajectory": {"phases": 0.0}}, r"j\.trajectory\.phases must be a list of numbers"),
    ({"trajectory": {"ramp_s": 0.0}}, r"j\.trajectory\.ramp_s must be > 0 s, got 0\.0"),
    ({"noise": {"theta_l": -1e-3}}, r"j\.noise\.theta_l must be >= 0 rad, got -0\.001"),
    ({"noise": {"torque": 0.1}}, r"j\.noise\.torque is not a sensor parameter"),
    ({"fault": {"sensor": "gyro"}},
     r"j\.fault\.sensor must be one of none, theta_m, theta_l, tau_sea, i_m, v_m; got 'gyro'"),
    ({"fault": {"kind": "spike"}},
     r"j\.fault\.kind must be one of bias, stuck, drift, gain, noise, dropout, flicker; "
     r"got 'spike'"),
    ({"fault": {"start_s": -1.0}}, r"j\.fault\.start_s must be >= 0 s, got -1\.0"),
    ({"fault": {"sensor": "i_m", "kind": "noise", "magnitude": -0.1}},
     r"j\.fault\.magnitude must be >= 0 A, got -0\.1"),
    ({"fault": {"duration_s": 1.0}}, r"j\.fault\.duration_s is not a fault parameter"),
    ({"sensors": {"theta_l": 1.0}},
     r"j\.sensors\.theta_l is not a simulator joint parameter; allowed groups: "),
])
def test_bad_simulator_parameter_is_refused(section, match):
    with pytest.raises(ParameterError, match=match):
        JointSimConfig.from_mapping("j", section)


@pytest.mark.parametrize("params, match", [
    ({"joints": []}, r"joints must be a non-empty list"),
    ({"joints": ["a", "a"]}, r"joints must not repeat a name"),
    ({"joints": ["a"], "rate_hz": 0.0}, r"rate_hz must be > 0 Hz, got 0\.0"),
    ({"joints": ["a"], "seed": -1}, r"seed must be an integer >= 0, got -1"),
    ({"joints": ["a"], "rate_hz": 3000.0},
     r"internal_rate_hz must be an integer multiple of the sample rate 3000 Hz, got 5000\.0"),
    ({"joints": ["a"], "rate_hzz": 1.0}, r"rate_hzz is not a simulator parameter"),
    ({"joints": [""]}, r"joints must be a non-empty list of joint names"),
])
def test_bad_simulator_settings_are_refused(params, match):
    with pytest.raises(ParameterError, match=match):
        SimulationConfig.from_mapping(params)


def test_paper_simulator_config_matches_the_documented_defaults(simulator_config):
    # config/paper_simulator.yaml spells out every value; they are the code's defaults.
    j = simulator_config.joints[0]
    assert j.plant == PlantParams()
    assert j.trajectory == Trajectory()


def test_batch_members_equal_single_plants():
    # Three members with different loads, gains and trajectories, one saturating the voltage
    # (a 2 V limit) so that the anti-windup branch is exercised in both forms of the loop.
    import dataclasses

    from sea_diagnostics.sim.plant import SeaPlantBatch
    members = [
        (PlantParams(), Trajectory()),
        (dataclasses.replace(PlantParams(), gravity_torque=25.0, load_inertia=0.9),
         dataclasses.replace(Trajectory(), center=0.5, frequencies_hz=(0.4, 0.9))),
        (dataclasses.replace(PlantParams(), voltage_limit=2.0),
         dataclasses.replace(Trajectory(), amplitudes=(0.8, 0.2))),
        (dataclasses.replace(PlantParams(), backlash_rad=2e-4, spring_terms=(-2e5, 1e7, 3e8)),
         Trajectory()),
    ]
    batch = SeaPlantBatch(members)
    singles = [SeaPlant(p, tr) for p, tr in members]
    for n in (700, 1300):  # two chunks: the state carries over
        got = batch.advance(n)
        for j, plant in enumerate(singles):
            want = plant.advance(n)
            np.testing.assert_array_equal(got["t"], want["t"])
            for key in ("theta_d", "theta_m", "dtheta_m", "theta_l", "tau_sea", "i_m", "v_m"):
                np.testing.assert_allclose(got[key][:, j], want[key], rtol=1e-9, atol=1e-12,
                                           err_msg=key)
    assert np.ptp(got["v_m"][:, 2]) <= 4.0 + 1e-12  # the saturating member stayed at +-2 V


def test_batch_simulation_members_equal_joint_simulations(simulator_config):
    import dataclasses

    from sea_diagnostics.sim.faults import FaultSpec
    from sea_diagnostics.sim.simulation import BatchSimulation, JointSimulation
    base = simulator_config.joints[0]
    configs = [base,
               dataclasses.replace(base, fault=FaultSpec("tau_sea", "noise", 0.3, 2.0)),
               dataclasses.replace(base, fault=FaultSpec("theta_m", "stuck", 0.5, 0.0),
                                   plant=dataclasses.replace(base.plant, gravity_torque=30.0))]
    # SeedSequence.spawn counts its children, so each side gets its own, equal, sequences
    batch = BatchSimulation(configs, np.random.SeedSequence(42).spawn(3))
    singles = [JointSimulation(c, 1000.0, 5000.0, s)
               for c, s in zip(configs, np.random.SeedSequence(42).spawn(3))]
    seqs = np.random.SeedSequence(42).spawn(3)
    for n in (400, 600):
        got = batch.advance(n)
        for chunk, sim in zip(got, singles):
            want = sim.advance(n)
            for k in want.measured:
                np.testing.assert_allclose(chunk.measured[k], want.measured[k], rtol=1e-9,
                                           atol=1e-12, err_msg=k)
    with pytest.raises(ValueError, match="3 members need as many seed sequences, got 2"):
        BatchSimulation(configs, seqs[:2])
