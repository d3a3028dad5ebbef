"""Model uncertainty: thresholds scaled with the excitation, the tracked winding resistance."""
import dataclasses
import math

import numpy as np
import pytest

from sea_diagnostics.core.evaluation import ResidualEvaluator
from sea_diagnostics.core.monitor import JointMonitor
from sea_diagnostics.core.tracking import ParameterTracker
from sea_diagnostics.online.supervisor import Health, JointSupervisor
from sea_diagnostics.sim.faults import FaultSpec
from sea_diagnostics.sim.simulation import Simulation
from rounding import assert_close as close


def test_limit_is_base_plus_gain_times_the_filtered_excitation(monitor_config):
    # The low-pass starts in steady state, so a constant excitation gives its value at once.
    ev = ResidualEvaluator(monitor_config.settings, threshold=2.0, gain=0.25)
    e, limit = ev.process(np.full(50, 1.0), np.full(50, -12.0))
    close(limit, np.full(50, 2.0 + 0.25 * 12.0))
    fixed = ResidualEvaluator(monitor_config.settings, threshold=2.0)
    assert fixed.process(np.ones(5), np.ones(5))[1] == 2.0


def test_tracker_learns_a_constant_error_and_relaxes_without_excitation():
    rng = np.random.default_rng(1)
    fs, tau = 1000.0, 2.0
    phi = 4.0 + np.sin(np.arange(20000) / 300.0)
    r = 0.05 * phi + 0.01 * rng.standard_normal(phi.size)
    tr = ParameterTracker(tau, fs, -0.1, 0.2, min_regressor=0.2)
    corrected, d = tr.process(phi, r)
    # after 5 time constants, 1 - exp(-5) of the way, less the prior's pull (0.2² / 4² share)
    assert d[-1] == pytest.approx(0.05, rel=0.01)
    assert abs(np.mean(corrected[-2000:])) < 1e-3
    # Without current the prior pulls it back to 0 once what was learnt has faded below it:
    # with S_1 = 4² (1 - lam^n) / (1 - lam) the current's share, S_0 = 0.2² / (1 - lam) the
    # prior's, d = 0.05 lam^n S_1 / (lam^n S_1 + S_0) after n samples at rest.
    _, d0 = tr.process(np.zeros(20000), 0.01 * rng.standard_normal(20000))
    faded = math.exp(-10.0) * 4.0 ** 2
    assert d0[-1] == pytest.approx(0.05 * faded / (faded + 0.2 ** 2), rel=0.1)


def test_tracker_follows_a_warm_start_within_a_second():
    # The prior is a pseudo-observation per sample, not a lump at the start: with 4 A the
    # estimate is d x 16 / 16.04 once the first second has averaged the noise away.
    rng = np.random.default_rng(6)
    phi = np.full(1000, 4.0)
    _, d = ParameterTracker(300.0, 1000.0, -0.1, 0.2, 0.2).process(
        phi, 0.05 * phi + 0.01 * rng.standard_normal(1000))
    assert d[-1] == pytest.approx(0.05 * 16.0 / 16.04, rel=0.01)


def test_tracker_chunks_equal_one_pass_and_one_sample_at_a_time():
    rng = np.random.default_rng(2)
    phi = rng.uniform(1.0, 5.0, 3000)
    r = 0.3 * phi + rng.standard_normal(3000)
    whole = ParameterTracker(0.5, 1000.0, -0.1, 0.2, 0.2).process(phi, r)
    tr = ParameterTracker(0.5, 1000.0, -0.1, 0.2, 0.2)
    parts = [tr.process(phi[:1000], r[:1000]), tr.process(phi[1000:1001], r[1000:1001]),
             tr.process(phi[1001:], r[1001:])]
    for k in range(2):
        close(np.concatenate([p[k] for p in parts]), whole[k])
    ts = ParameterTracker(0.5, 1000.0, -0.1, 0.2, 0.2)
    steps = [ts.process(float(p), float(x)) for p, x in zip(phi, r)]
    for k in range(2):
        close(np.array([s[k] for s in steps]), whole[k])
    # the estimate leaves [-0.1, 0.2]; the correction stays clamped at 0.2
    assert whole[1][-1] > 0.25
    close(whole[0][-500:], r[-500:] - 0.2 * phi[-500:])


def heating_joint(simulator_config, seconds):
    """Simulate a joint whose winding heats fast: +20 % R within 30 s (a test's time scale)."""
    base = simulator_config.joints[0]
    plant = dataclasses.replace(base.plant, thermal_resistance_k_per_w=10.0,
                                thermal_time_constant_s=10.0)
    sim = Simulation(dataclasses.replace(simulator_config,
                                         joints=(dataclasses.replace(base, plant=plant),)))
    return sim.joints[base.name].advance(int(seconds * 1000))


def electrical_only(monitor_config, **fields):
    j = dataclasses.replace(monitor_config.joints[0], constraints=("electrical_motor",),
                            **fields)
    return j, monitor_config.settings


def test_tracking_follows_a_heating_winding_where_a_fixed_r_latches(monitor_config,
                                                                    simulator_config):
    rec = heating_joint(simulator_config, 40.0)
    rise = rec.true["temperature_rise_k"]
    true_r = 0.35 * (1.0 + 0.00393 * rise)
    assert true_r[-1] / 0.35 - 1.0 > 0.15
    fixed = JointMonitor(*electrical_only(monitor_config)).process(rec.t, rec.measured)
    assert fixed["electrical_motor"].fault.any()  # the paper's 0.2 V: (R_hot - R) i is over
    tracked = JointMonitor(*electrical_only(monitor_config, resistance_tracking_s=2.0)).process(
        rec.t, rec.measured)["electrical_motor"]
    assert not tracked.fault.any()
    late = rec.t > 10.0
    assert np.max(np.abs(tracked.tracked[late] / true_r[late] - 1.0)) < 0.03
    # the corrected residual stays where the paper's model leaves it on a cold motor
    assert np.max(tracked.e[late]) < 0.5 * 0.2


def test_tracked_resistance_out_of_range_is_a_fault_of_its_own(monitor_config,
                                                               simulator_config):
    # The monitor was told half the true resistance: the tracked value goes past 1.7 x R.
    joint, settings = electrical_only(monitor_config, resistance=0.175,
                                      resistance_tracking_s=1.0)
    sup = JointSupervisor(joint, settings)
    rec = Simulation(simulator_config).joints["sea_joint"].advance(8000)
    for k, t in enumerate(rec.t):
        sup.add(float(t), {s: float(v[k]) for s, v in rec.measured.items()}, float(t))
    ch = sup.monitor.channels["electrical_motor"]
    assert ch.state.latched
    statuses = {s.constraint: s for s in sup.statuses(8.0)}
    track = statuses["winding_resistance"]
    assert track.level == Health.ERROR
    assert re_search(r"winding resistance 0\.3\d* Ω outside its physical range "
                     r"\[0\.1225, 0\.2975\] Ω", track.message)
    assert dict(track.values)["resistance_calibrated [Ω]"] == "0.175"
    ok, why = sup.clear_faults()
    assert not ok and "tracked model parameter is still outside its physical range" in why


def re_search(pattern, text):
    import re
    return re.search(pattern, text) is not None


def test_scaled_spring_threshold_sees_a_bias_a_fixed_one_misses(monitor_config,
                                                                simulator_config):
    # The paper's K_eq = 80 N·m/deg against the plant's 100 leaves about -0.2 tau_sea in r1,
    # which is why its threshold is 12 N·m. A limit 0.5 N·m + 0.25 |tau_sea| covers that error
    # at any torque, and sees a 3 N·m bias (0.2 tau + 3 > 0.5 + 0.25 (tau + 3) while
    # tau < 30 N·m) that 12 N·m does not (0.2 x 39 + 3 < 12 at the motion's highest torque).
    sim = Simulation(simulator_config)
    js = sim.joints["sea_joint"]
    healthy = js.advance(3000)
    js.set_fault(FaultSpec("tau_sea", "bias", 3.0, 3.0))
    faulty = js.advance(3000)
    j = dataclasses.replace(monitor_config.joints[0], constraints=("torsional_spring",))
    scaled = dataclasses.replace(j, thresholds={"torsional_spring": 0.5},
                                 threshold_gain_torsional_spring=0.25)
    for joint, detects in ((j, False), (scaled, True)):
        jm = JointMonitor(joint, monitor_config.settings)
        before = jm.process(healthy.t, healthy.measured)["torsional_spring"]
        assert not before.fault.any()
        after = jm.process(faulty.t, faulty.measured)["torsional_spring"]
        assert after.fault.any() == detects
    assert jm.channels["torsional_spring"].state.peak_ratio > 1.0
