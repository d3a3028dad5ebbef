"""
The paper's scenario (docs/method.md) and one fault in each other sensor, through the core.

Expected values: the paper's threshold of 12 N·m on the torsional constraint; a fault raised
after its start and never before it; no fault in the nominal run. The fault sizes and the
other thresholds are in config/paper_scenarios.yaml and config/paper_monitor.yaml.
"""
import dataclasses
import math

import numpy as np
import pytest

from sea_diagnostics.core.detector import Level
from sea_diagnostics.sim.faults import FaultSpec
from sea_diagnostics.core.monitor import JointMonitor
from sea_diagnostics.core.params import PAPER_CONSTRAINTS
from sea_diagnostics.sim.plant import Trajectory
from sea_diagnostics.analysis.scenarios import Scenario, run_scenario
from sea_diagnostics.sim.simulation import Simulation
from rounding import assert_close


@pytest.fixture(scope="module")
def results(scenarios, simulator_config, monitor_config):
    duration, items = scenarios
    return {name: run_scenario(s, simulator_config, monitor_config, duration)
            for name, s in items.items()}


def test_nominal_run_stays_under_every_threshold(results):
    r = results["nominal"]
    assert r.samples.t[-1] == pytest.approx(9.999)
    for c in PAPER_CONSTRAINTS:
        s = r.summary[c]
        assert not s.detected, c
        assert s.peak < s.threshold, c
        assert not r.outputs[c].fault.any()
    # The paper's model error (K_eq = 80 vs K1 = 100 N·m/deg) shows: the torsional residual
    # is well above noise yet under 12 N·m.
    assert 0.3 < r.summary["torsional_spring"].peak / 12.0 < 1.0


@pytest.mark.parametrize("name, t0", [("tau_sea_bias", 5.0), ("tau_sea_stuck", 3.1)])
def test_paper_torque_faults_latch_after_their_start(results, name, t0):
    r = results[name]
    assert r.scenario.fault.start_s == t0
    tors = r.outputs["torsional_spring"]
    s = r.summary["torsional_spring"]
    assert s.detected and s.detection_s >= t0
    assert not tors.fault[r.samples.t < t0].any()
    # Latched: raised from the detection to the end, even where the residual dips back.
    assert tors.fault[r.samples.t >= s.detection_s].all()
    assert s.peak_before_fault < s.threshold


@pytest.mark.parametrize("name", ["theta_m_stuck", "theta_l_stuck", "i_m_bias", "v_m_bias",
                                  "tau_sea_bias", "tau_sea_stuck"])
def test_each_sensor_fault_is_raised_by_the_constraints_that_contain_it(results, name):
    r = results[name]
    t0 = r.scenario.fault.start_s
    for c in PAPER_CONSTRAINTS:
        s = r.summary[c]
        if c in r.scenario.expect:
            assert s.detected and s.detection_s >= t0, c
            assert s.detection_s - t0 < 2.0, c
        else:
            assert not s.detected, c  # a constraint without that sensor stays quiet
    # Isolation names the sensor alone, within 0.6 s of the fault's start.
    assert r.suspects == (r.scenario.fault.sensor,)
    assert t0 < r.isolated_s < t0 + 0.6


def test_expectations_follow_which_constraint_reads_which_sensor(scenarios, monitor_config):
    reads = {c: set(JointMonitor(monitor_config.joints[0], monitor_config.settings)
                    .channels[c].inputs) for c in PAPER_CONSTRAINTS}
    for s in scenarios[1].values():
        if s.fault.active:
            assert set(s.expect) == {c for c in PAPER_CONSTRAINTS if s.fault.sensor in reads[c]}


def test_start_at_1_2_rad_with_torque_and_current_raises_nothing(simulator_config,
                                                                 monitor_config):
    joint = simulator_config.joints[0]
    start = dataclasses.replace(joint.trajectory, start=1.2)
    sim = dataclasses.replace(simulator_config,
                              joints=(dataclasses.replace(joint, trajectory=start),))
    r = run_scenario(Scenario("start_1_2", FaultSpec()), sim, monitor_config, 6.0)
    first = {k: v[0] for k, v in r.samples.measured.items()}
    assert first["theta_l"] == pytest.approx(1.2, abs=1e-3)
    assert first["tau_sea"] > 30.0 and first["i_m"] > 4.0  # holding 40 N·m sin(1.2)
    for c in PAPER_CONSTRAINTS:
        out = r.outputs[c]
        assert not out.fault.any(), c
        # No start-up transient either: even during warm-up, e stays under threshold.
        assert np.nanmax(out.e) < r.summary[c].threshold, c


def test_monitor_started_while_the_joint_moves_warms_up_without_false_alarm(
        simulator_config, monitor_config):
    sim = Simulation(simulator_config)
    js = sim.joints["sea_joint"]
    js.advance(3000)  # the joint is moving at 3 s; the monitor starts now
    rec = js.advance(5000)
    jm = JointMonitor(monitor_config.joints[0], monitor_config.settings)
    out = jm.process(rec.t, rec.measured)
    for c, o in out.items():
        warm = rec.t < rec.t[0] + jm.channels[c].warmup_s
        assert (o.level[warm] == Level.WARMUP).all(), c
        assert not o.fault.any(), c
        assert not (o.level[~warm] == Level.WARMUP).any(), c


def test_chunked_scenario_run_equals_one_pass(scenarios, simulator_config, monitor_config,
                                              results):
    duration, items = scenarios
    r = run_scenario(items["tau_sea_stuck"], simulator_config, monitor_config, duration,
                     chunk_size=37)
    ref = results["tau_sea_stuck"]
    for c in PAPER_CONSTRAINTS:
        assert_close(r.outputs[c].e, ref.outputs[c].e)
        np.testing.assert_array_equal(r.outputs[c].fault, ref.outputs[c].fault)
        assert r.summary[c].detection_s == ref.summary[c].detection_s or (
            math.isnan(r.summary[c].detection_s) and math.isnan(ref.summary[c].detection_s))


def test_other_trajectories_stay_healthy(simulator_config, monitor_config):
    joint = simulator_config.joints[0]
    for k, tr in enumerate([Trajectory(center=0.6, amplitudes=(0.4, 0.15),
                                       frequencies_hz=(0.3, 0.9), phases=(0.5, 1.0)),
                            Trajectory(start=-0.3, center=0.0, amplitudes=(0.8,),
                                       frequencies_hz=(0.2,), phases=(0.0,))]):
        sim = dataclasses.replace(simulator_config, seed=10 + k,
                                  joints=(dataclasses.replace(joint, trajectory=tr),))
        r = run_scenario(Scenario("other", FaultSpec()), sim, monitor_config, 10.0)
        for c in PAPER_CONSTRAINTS:
            assert not r.summary[c].detected, (k, c)


def test_scenario_joint_must_be_monitored(scenarios, simulator_config, monitor_config):
    with pytest.raises(ValueError, match=r"joint 'elbow' is not in the monitor's joints "
                                         r"\['sea_joint'\]"):
        run_scenario(Scenario("x", FaultSpec()), simulator_config, monitor_config, 1.0,
                     joint="elbow")
