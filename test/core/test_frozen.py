"""The frozen-reading check: runs of repeats, the motion gate, latching, and its parameters."""
import dataclasses
import math
import re

import numpy as np
import pytest

from sea_diagnostics.core.detector import Level
from sea_diagnostics.core.frozen import (FrozenOutput, FrozenReadings, implied, repeats_of,
                                         smooth, smoothing_gain)
from sea_diagnostics.core.monitor import JointMonitor
from sea_diagnostics.core.params import JointParams
from sea_diagnostics.core.validation import ParameterError
from sea_diagnostics.online.policy import direction
from sea_diagnostics.sim.faults import FaultSpec
from sea_diagnostics.sim.simulation import Simulation

CHECKED = dict(frozen_max_repeats_theta_m=5, frozen_max_repeats_theta_l=5,
               frozen_max_repeats_tau_sea=2, frozen_max_repeats_i_m=9,
               frozen_max_repeats_v_m=8, frozen_motion_theta_m=0.03,
               frozen_motion_theta_l=1.5e-4)
"""About what calibrate chooses on 60 s of the paper's joint (test_frozen_limits.py)."""


@pytest.fixture(scope="module")
def joint(monitor_config):
    return dataclasses.replace(monitor_config.joints[0], **CHECKED)


def stuck_run(simulator_config, sensor, seconds=6.0, start=4.0):
    sim = Simulation(simulator_config)
    js = sim.joints["sea_joint"]
    js.set_fault(FaultSpec(sensor, "stuck", start, 0.0))
    return js.advance(int(seconds * 1000))


def test_repeats_count_samples_equal_to_the_one_before_and_nan_breaks_a_run():
    y = np.array([1.0, 1.0, 1.0, 2.0, 2.0, np.nan, np.nan, 3.0, 3.0])
    repeats, since = repeats_of(y)
    assert repeats.tolist() == [0, 1, 2, 0, 1, 0, 0, 0, 1]
    assert since.tolist() == [0, 0, 0, 3, 3, 5, 6, 7, 7]
    # An infinite reading is invalid, not frozen: it never repeats.
    assert repeats_of(np.array([np.inf, np.inf, -np.inf, -np.inf]))[0].tolist() == [0, 0, 0, 0]
    # Carried on from a previous chunk that ended with two repeats of 1.0:
    repeats, since = repeats_of(np.array([1.0, 1.0, 4.0]), last=1.0, carried=2.0)
    assert repeats.tolist() == [3, 4, 0] and since.tolist() == [-1, -1, 2]


def test_smoothing_in_chunks_equals_one_pass_and_restarts_after_nan():
    rng = np.random.default_rng(4)
    u = rng.standard_normal(500)
    u[200:203] = np.nan
    a = smoothing_gain(1000.0)
    assert a == pytest.approx(1.0 - math.exp(-0.2))  # 5 ms at 1 kHz
    whole, last = smooth(u, a)
    parts, state = [], math.nan
    for lo in range(0, 500, 37):
        y, state = smooth(u[lo:lo + 37], a, state)
        parts.append(y)
    np.testing.assert_array_equal(np.concatenate(parts), whole)
    assert last == whole[-1]
    assert np.isnan(whole[200:203]).all()
    assert whole[203] == u[203]  # starts afresh from the first finite sample
    assert whole[0] == u[0] and whole[1] == pytest.approx(a * u[1] + (1 - a) * u[0])


def test_implied_values_satisfy_the_spring_relation():
    g_r, k = 105.0, 5000.0
    x = {"theta_m": 105.0 * 0.31, "theta_l": 0.3, "tau_sea": 50.0}  # 0.31 - 0.3 = 50 / 5000
    assert implied("theta_m", x, g_r, 1.0 / k) == pytest.approx(x["theta_m"])
    assert implied("theta_l", x, g_r, 1.0 / k) == pytest.approx(x["theta_l"])
    assert implied("tau_sea", x, g_r, 1.0 / k) == pytest.approx(x["tau_sea"])
    assert implied("theta_m", x, g_r, 0.0) == pytest.approx(105.0 * 0.3)  # rigid


@pytest.mark.parametrize("sensor", ["theta_m", "theta_l", "tau_sea", "i_m", "v_m"])
def test_a_stuck_sensor_is_found_within_milliseconds_and_chunks_and_steps_agree(
        simulator_config, monitor_config, joint, sensor):
    run = stuck_run(simulator_config, sensor)
    one = FrozenReadings(joint, monitor_config.settings).process(run.t, run.measured)
    chunked = FrozenReadings(joint, monitor_config.settings)
    parts = [chunked.process(run.t[a:a + 333], {k: v[a:a + 333] for k, v in run.measured.items()})
             for a in range(0, run.t.size, 333)]
    stepped = FrozenReadings(joint, monitor_config.settings)
    rows = [stepped.step(float(t), {k: float(v[i]) for k, v in run.measured.items()})
            for i, t in enumerate(run.t)]
    whole = FrozenOutput.concatenate(parts)
    for k in ("repeats", "level", "fault"):
        np.testing.assert_array_equal(getattr(whole, k), getattr(one, k))
    np.testing.assert_array_equal(np.array([[r[i][0] for r in rows] for i in range(5)]),
                                  one.repeats)
    np.testing.assert_array_equal(np.array([[r[i][2] for r in rows] for i in range(5)]),
                                  one.fault)
    row = one.signals.index(sensor)
    first = run.t[np.argmax(one.fault[row])]
    assert one.fault[row].any() and 4.0 <= first < 4.03, first
    assert not one.fault[row][run.t < 4.0].any()
    others = [r for r in range(5) if r != row]
    assert not one.fault[others].any()  # the other readings keep moving
    assert (one.level[row][one.fault[row]] == Level.FAULT).all()


def test_an_encoder_at_rest_is_not_frozen_but_one_frozen_while_the_spring_moves_is(
        monitor_config, joint):
    g_r, k = joint.gear_ratio, joint.k_eq
    q_m = 2.0 * math.pi / 4096  # theta_m's steps; at rest it reads one value
    n = 3000
    rng = np.random.default_rng(7)
    theta_l = np.full(n, 0.8)
    tau = 20.0 + 0.2 * rng.standard_normal(n)
    true_m = g_r * (theta_l + 20.0 / k)
    theta_m = np.round(true_m / q_m) * q_m
    x = {"theta_m": theta_m, "theta_l": theta_l, "tau_sea": tau,
         "i_m": rng.standard_normal(n), "v_m": rng.standard_normal(n)}
    t = np.arange(n) / 1000.0
    fz = FrozenReadings(joint, monitor_config.settings)
    out = fz.process(t, x)
    assert not out.fault.any()
    assert fz.repeats["theta_m"] == n - 1  # it did repeat, and that is fine at rest
    # Now the load turns at 0.1 rad/s while theta_m keeps its value: frozen within 8 ms.
    theta_l2 = 0.8 + 0.1 * np.arange(1, 101) / 1000.0
    x2 = {"theta_m": np.full(100, theta_m[-1]), "theta_l": theta_l2,
          "tau_sea": 20.0 + 0.2 * rng.standard_normal(100),
          "i_m": rng.standard_normal(100), "v_m": rng.standard_normal(100)}
    out2 = fz.process(t[-1] + np.arange(1, 101) / 1000.0, x2)
    row = out2.signals.index("theta_m")
    assert out2.fault[row].any() and np.argmax(out2.fault[row]) < 8
    assert fz.frozen == ("theta_m",)


def test_a_frozen_fault_latches_names_its_sensor_and_resets_once_the_reading_moves(
        simulator_config, monitor_config, joint):
    run = stuck_run(simulator_config, "tau_sea", seconds=4.2)
    jm = JointMonitor(joint, monitor_config.settings)
    jm.process(run.t, run.measured)
    assert jm.fault and jm.suspects == ("tau_sea",)
    ok, why = jm.clear_faults()
    assert not ok and "sea_joint/frozen_sensor: tau_sea is still frozen" in why
    # The reading moves again: the reset clears the frozen fault (and isolation's answer).
    more = Simulation(simulator_config).joints["sea_joint"].advance(10)
    jm.process(run.t[-1] + 0.001 * np.arange(1, 11), more.measured)
    jm.frozen.clear_faults()
    assert not jm.frozen.fault and jm.frozen.frozen == ()
    jm.restart()
    assert jm.frozen.repeats["tau_sea"] == 0


def test_the_streaming_monitor_finds_a_frozen_reading_as_the_batch_one(
        simulator_config, monitor_config, joint):
    run = stuck_run(simulator_config, "i_m", seconds=4.1)
    batch = JointMonitor(joint, monitor_config.settings)
    batch.process(run.t, run.measured)
    stream = JointMonitor(joint, monitor_config.settings)
    for i, t in enumerate(run.t):
        stream.step(float(t), {k: float(v[i]) for k, v in run.measured.items()})
    assert batch.suspects == stream.suspects == ("i_m",)
    assert batch.frozen.detectors[3].state.detection_s == \
        stream.frozen.detectors[3].state.detection_s


def test_frozen_parameters_are_checked(monitor_params):
    joint = {k[len("sea_joint."):]: v for k, v in monitor_params.items()
             if k.startswith("sea_joint.")}
    with pytest.raises(ParameterError,
                       match=r"frozen\.max_repeats\.i_m must be an integer >= 0, got -1"):
        JointParams.from_mapping("sea_joint", dict(joint, frozen={"max_repeats": {"i_m": -1}}))
    no_spring = dict(joint, constraints=["joint_dynamics", "electrical_motor"],
                     frozen={"motion": {"theta_l": 1e-4}})
    with pytest.raises(ParameterError, match=r"frozen\.motion\.theta_l must be 0 unless "
                                             r"torsional_spring is enabled"):
        JointParams.from_mapping("sea_joint", no_spring)
    with pytest.raises(ParameterError, match=r"frozen\.motion\.i_m is not a joint parameter"):
        JointParams.from_mapping("sea_joint", dict(joint, frozen={"motion": {"i_m": 0.1}}))
    gated = dict(joint, frozen={"motion": {"theta_m": 0.03}, "tolerance": {"theta_m": 0.002}})
    with pytest.raises(ParameterError, match=r"sea_joint\.frozen\.tolerance\.theta_m must be 0 "
                                             r"when frozen\.motion\.theta_m is > 0: .*got 0\.002"):
        JointParams.from_mapping("sea_joint", gated)
    with pytest.raises(ParameterError, match=r"frozen\.tolerance\.v_m must be >= 0 V, got -0\.1"):
        JointParams.from_mapping("sea_joint", dict(joint, frozen={"tolerance": {"v_m": -0.1}}))


def test_a_wider_tolerance_tightens():
    assert direction("j.frozen.tolerance.i_m", 0.0, 0.0075, ["j"]) == "tighter"
    assert direction("j.frozen.tolerance.i_m", 0.0075, 0.0, ["j"]) == "looser"


def test_switching_a_frozen_check_off_loosens_and_on_tightens():
    assert direction("j.frozen.max_repeats.tau_sea", 0, 3, ["j"]) == "tighter"
    assert direction("j.frozen.max_repeats.tau_sea", 3, 0, ["j"]) == "looser"
    assert direction("j.frozen.max_repeats.tau_sea", 3, 10, ["j"]) == "looser"
    assert direction("j.frozen.motion.theta_m", 0.03, 0.01, ["j"]) == "tighter"


def test_a_reset_waits_for_reset_hold_and_a_parameter_change_keeps_the_run(
        simulator_config, monitor_config, joint):
    from sea_diagnostics.online.supervisor import JointSupervisor
    run = stuck_run(simulator_config, "i_m", seconds=4.3)
    moving = Simulation(simulator_config).joints["sea_joint"].advance(200)
    settings = dataclasses.replace(monitor_config.settings, reset_hold_s=0.5)
    jm = JointMonitor(joint, settings)
    jm.process(run.t, run.measured)
    jm.process(run.t[-1] + 0.001 * np.arange(1, 201), moving.measured)  # i_m moves again
    ok, why = jm.clear_faults()
    assert not ok and re.search(r"sea_joint/frozen_sensor: i_m: under threshold for 0\.2\d* s "
                                r"only; reset_hold_s asks 0\.5 s", why), why
    assert jm.fault and jm.suspects == ("i_m",)
    # A parameter change while i_m is frozen: the new supervisor keeps its run and fault.
    old = JointSupervisor(joint, monitor_config.settings)
    old.monitor.process(run.t, run.measured)
    new = JointSupervisor(dataclasses.replace(joint, frozen_max_repeats_i_m=12),
                          monitor_config.settings)
    new.inherit(old)
    assert new.monitor.frozen.repeats["i_m"] == old.monitor.frozen.repeats["i_m"] > 200
    ok, why = new.clear_faults()
    assert not ok and "i_m is still frozen" in why and new.monitor.suspects == ("i_m",)


def test_a_rigid_joints_gate_reads_no_torque(monitor_config):
    # (the compiled step had asked for tau_sea, which a rigid joint's gate does not read)
    rigid = dataclasses.replace(
        monitor_config.joints[0], transmission="rigid", k_sea=math.inf, k_eq=math.nan,
        constraints=("joint_dynamics", "electrical_motor"), frozen_max_repeats_theta_m=5,
        frozen_motion_theta_m=0.03)
    compiled, objects = JointMonitor(rigid, monitor_config.settings), \
        JointMonitor(rigid, monitor_config.settings)
    objects._packed = None
    assert compiled.frozen.inputs == ("theta_m", "theta_l")
    for k in range(400):
        values = {"theta_m": 1.0, "theta_l": 0.8 + 1e-3 * k, "i_m": 0.1 * (k % 7),
                  "v_m": 0.2 * (k % 5)}
        if k % 2:
            values["tau_sea"] = 10.0
        compiled.step(k * 1e-3, values)
        objects.step(k * 1e-3, values)
    assert compiled.frozen.repeats == objects.frozen.repeats == {"theta_m": 399}
    assert compiled.frozen.frozen == objects.frozen.frozen == ("theta_m",)


def test_a_step_of_another_reading_at_rest_does_not_make_a_gated_sensor_the_culprit(
        simulator_config, monitor_config, joint):
    # At rest theta_m reads one value; a theta_l bias moves the spring relation, so theta_m's
    # gate opens and it is found "frozen". It is named a suspect beside the isolation's, not
    # the culprit: the true sensor stays among the suspects.
    rest = dataclasses.replace(simulator_config, joints=tuple(
        dataclasses.replace(js, trajectory=dataclasses.replace(js.trajectory,
                                                               amplitudes=(0.0, 0.0)))
        for js in simulator_config.joints))
    js = Simulation(rest).joints["sea_joint"]
    js.set_fault(FaultSpec("theta_l", "bias", 4.0, 2e-3))
    run = js.advance(5000)
    jm = JointMonitor(joint, monitor_config.settings)
    jm.process(run.t, run.measured)
    assert jm.fault
    assert "theta_l" in jm.suspects, jm.suspects
    assert jm.frozen.frozen == ("theta_m",) and jm.frozen.direct == ()


def test_after_a_gap_longer_than_the_bridged_ones_the_runs_begin_afresh(monitor_config, joint):
    # i_m's reading holds across 3 lost samples (bridged: the run goes on, counting what was
    # received) and then across 100 (a gap: the run begins afresh, as the filters do).
    rng = np.random.default_rng(8)
    stamps = np.concatenate([np.arange(0, 50), np.arange(54, 70), np.arange(171, 180)]) * 1e-3
    n = stamps.size
    x = {"theta_m": rng.standard_normal(n), "theta_l": rng.standard_normal(n),
         "tau_sea": rng.standard_normal(n), "i_m": np.full(n, 2.0),
         "v_m": rng.standard_normal(n)}
    batch = JointMonitor(joint, monitor_config.settings)
    batch.process(stamps, x)
    compiled, objects = (JointMonitor(joint, monitor_config.settings) for _ in range(2))
    objects._packed = None
    for k, t in enumerate(stamps):
        for m in (compiled, objects):
            m.step(float(t), {s: float(v[k]) for s, v in x.items()})
    # 65 repeats of the 66 samples up to the gap, then 8 of the 9 after it.
    assert batch.frozen.repeats["i_m"] == compiled.frozen.repeats["i_m"] \
        == objects.frozen.repeats["i_m"] == 8
    i = batch.frozen_output.signals.index("i_m")
    assert batch.frozen_output.repeats[i][65] == 65 and batch.frozen_output.repeats[i][66] == 0
    assert batch.frozen.fault and compiled.frozen.fault and objects.frozen.fault
