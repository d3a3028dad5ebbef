"""
Isolation: the fault responses it predicts with, the hypotheses, and its answers.

The fault responses are checked against the residual generators themselves: a step error on one
input of a joint at rest moves the residual exactly as the response, discretised the way the
generator is (Tustin), says; every nonlinear term is off at rest, with no play or friction.
"""
import dataclasses
import math

import numpy as np
import pytest
from scipy import signal as sps

from sea_diagnostics.core.constraints import GENERATORS
from sea_diagnostics.core import isolation
from sea_diagnostics.core.isolation import Isolator, _Sustained, hypotheses, signature
from sea_diagnostics.core.monitor import JointMonitor
from sea_diagnostics.core.params import CONSTRAINTS
from sea_diagnostics.sim.faults import FaultSpec
from sea_diagnostics.sim.simulation import Simulation

FS = 1000.0


@pytest.fixture()
def joint(monitor_config):
    return monitor_config.joints[0]


def measured(joint, **kw):
    return dataclasses.replace(joint, velocity_source="measured", **kw)


def at_rest(joint, n):
    """Return the readings of a joint at rest holding 10 N·m: every residual is zero."""
    i_m = 10.0 / (joint.k_t * joint.gear_ratio)
    x = {"theta_l": 1.2, "theta_m": joint.gear_ratio * (1.2 + 10.0 / joint.k_eq),
         "dtheta_m": 0.0, "tau_sea": 10.0, "i_m": i_m, "v_m": joint.resistance * i_m}
    return {s: np.full(n, v) for s, v in x.items()}


@pytest.mark.parametrize("constraint", CONSTRAINTS)
def test_each_fault_response_is_what_the_residual_does_to_a_step_error(
        joint, monitor_config, constraint):
    j = measured(joint) if constraint == "motor_velocity" else joint
    for velocity in (("differentiate", "measured") if constraint == "electrical_motor"
                     else (j.velocity_source,)):
        j = dataclasses.replace(j, velocity_source=velocity)
        probe = GENERATORS[constraint](j, monitor_config.settings)
        for s in probe.inputs:
            n = 600
            x = at_rest(j, n)
            healthy = GENERATORS[constraint](j, monitor_config.settings).residual(x)
            size = {"theta_m": 1e-2, "theta_l": 1e-4}.get(s, 0.5)
            x[s] = x[s] + np.where(np.arange(n) >= 100, size, 0.0)
            moved = GENERATORS[constraint](j, monitor_config.settings).residual(x) - healthy
            num, den = probe.fault_response(s)
            b, a = sps.bilinear(num, den, fs=FS)
            step = np.where(np.arange(n) >= 100, size, 0.0)
            expected = sps.lfilter(b, a, step)
            scale = max(np.max(np.abs(expected)), 1e-9)
            assert np.max(np.abs(moved - expected)) < 1e-6 * scale, (constraint, s)


def test_the_signature_comes_from_the_inputs_and_tells_every_sensor_apart(
        joint, monitor_config):
    paper = JointMonitor(joint, monitor_config.settings)
    assert signature(paper.channels) == {
        "theta_m": ("torsional_spring", "electrical_motor"),
        "theta_l": ("torsional_spring", "joint_dynamics"),
        "tau_sea": ("torsional_spring", "joint_dynamics"),
        "i_m": ("joint_dynamics", "electrical_motor"),
        "v_m": ("electrical_motor",)}
    # The paper's three cannot tell theta_l from tau_sea by which residuals they move; with the
    # motor-side dynamics and the velocity check every one of the six has a signature of its own.
    full = JointMonitor(measured(joint, constraints=CONSTRAINTS, thresholds={
        **joint.thresholds, "motor_dynamics": 3.0, "motor_velocity": 1.0}),
        monitor_config.settings)
    sig = signature(full.channels)
    assert len(sig) == 6 and len(set(sig.values())) == 6
    assert sig["dtheta_m"] == ("electrical_motor", "motor_velocity")


def test_each_hypothesis_is_estimated_from_its_most_sensitive_invertible_residual(
        joint, monitor_config):
    # DC gains over thresholds: theta_m only moves the spring's residual at DC (the others
    # read its derivative); tau_sea moves the dynamics' 1 N·m per N·m against a 3 N·m
    # threshold, the spring's 1 against 12; i_m: the dynamics' response cannot be inverted
    # into the electrical one (improper), so the electrical residual stands for it.
    hyp = {h.signal: h for h in hypotheses(JointMonitor(joint, monitor_config.settings)
                                           .channels)}
    assert {s: h.estimator for s, h in hyp.items()} == {
        "theta_m": "torsional_spring", "theta_l": "torsional_spring",
        "tau_sea": "joint_dynamics", "i_m": "electrical_motor", "v_m": "electrical_motor"}
    # tau_sea from r2 = f: the spring residual is -f, a static -1.
    num, den = hyp["tau_sea"].predictions["torsional_spring"]
    assert num.tolist() == [-1.0] and den.tolist() == [1.0]
    assert set(hyp["v_m"].predictions) == set()  # v_m is read by r3 alone


def run(sim_config, monitor_config, fault, seconds=10.0, chunk=None):
    sim_joint = dataclasses.replace(sim_config.joints[0], fault=fault)
    data = Simulation(dataclasses.replace(sim_config, joints=(sim_joint,))).advance(
        round(seconds * FS))[sim_joint.name]
    monitor = JointMonitor(monitor_config.joints[0], monitor_config.settings)
    n = data.t.size
    step = chunk or n
    parts = []
    for a in range(0, n, step):
        monitor.process(data.t[a:a + step], {s: v[a:a + step] for s, v in data.measured.items()})
        parts.append(monitor.isolation.suspects)
    return monitor, data, np.concatenate(parts)


SCENARIOS = [("tau_sea", "bias", 5.0, 15.0), ("tau_sea", "stuck", 3.1, 0.0),
             ("theta_m", "stuck", 4.0, 0.0), ("theta_l", "stuck", 4.0, 0.0),
             ("i_m", "bias", 4.0, 1.0), ("v_m", "bias", 4.0, 0.5),
             ("theta_l", "bias", 4.0, 0.01), ("theta_m", "bias", 4.0, 0.5),
             ("i_m", "drift", 4.0, 1.0), ("v_m", "stuck", 4.0, 0.0)]


@pytest.mark.parametrize("sensor, kind, start_s, size", SCENARIOS)
def test_the_faulty_sensor_is_the_only_suspect(simulator_config, monitor_config, sensor,
                                               kind, start_s, size):
    monitor, data, suspects = run(simulator_config, monitor_config,
                                  FaultSpec(sensor, kind, start_s, size))
    iso = monitor.isolator
    assert monitor.fault and iso.suspects == (sensor,)
    assert not any(suspects[data.t < start_s])  # nothing named before the fault
    # Named alone within 0.6 s of the first fault raised, and from then on.
    first = np.flatnonzero(suspects)[0]
    alone = np.flatnonzero(suspects == 1 << iso.signals.index(sensor))
    assert alone.size and data.t[alone[0]] - data.t[first] < 0.6
    assert np.all(suspects[alone[0]:] == suspects[alone[0]])
    for s, ev in iso.evidence.items():
        assert ev.rejected == (s != sensor), (s, ev)


def test_a_sustained_mismatch_tells_a_load_angle_drift_from_a_motor_angle_one(
        simulator_config, monitor_config):
    # A slow error of either angle moves the spring's deflection, and r3 only by the ramp's
    # rate, far under its threshold. Under "theta_m", r3 is predicted to follow that rate
    # (K_e d/dt of the deflection): its mean staying at zero rejects theta_m.
    fault = FaultSpec("theta_l", "drift", 4.0, 0.01)
    monitor, _, _ = run(simulator_config, monitor_config, fault)
    assert monitor.isolator.suspects == ("theta_l",)
    assert monitor.isolator.evidence["theta_m"].by == "electrical_motor"
    # The other way it stays ambiguous: under "theta_l", r3 is predicted to stay at zero,
    # and a residual a hypothesis does not move is held to its threshold sample by sample
    # only (its healthy level follows the motion, which a fault changes in closed loop).
    fault = FaultSpec("theta_m", "drift", 4.0, 0.5)
    monitor, _, _ = run(simulator_config, monitor_config, fault)
    assert monitor.isolator.suspects == ("theta_m", "theta_l")


@pytest.mark.parametrize("chunk", [1, 7, 40, 400])
def test_the_sustained_mismatch_is_over_its_allowance_for_a_whole_window(chunk):
    rng = np.random.default_rng(5)
    tests = (("mean", 5), ("mean", 25), ("rms", 5), ("rms", 25), ("step", 5), ("step", 10))
    # The steps look for the onset: judged up to 300 samples since the restart only.
    pair = _Sustained(1, tuple((st, w, st == "step") for st, w in tests))
    healthy = rng.normal(0.0, 0.1, 100)
    pair.learn(healthy[None], np.zeros((1, 100)))
    pair.onset_until = 300

    def step(v, w):  # the mean of the last w means over w: a triangle 2 w - 1 long
        return abs(np.mean([v[e - w:e].mean() for e in range(len(v) - w + 1, len(v) + 1)]))
    stats = {"mean": lambda v, w: abs(v[-w:].mean()),
             "rms": lambda v, w: np.sqrt((v[-w:] ** 2).mean()), "step": step}
    span = {"mean": lambda w: w, "rms": lambda w: w, "step": lambda w: 2 * w - 1}
    for k, (stat, w) in enumerate(tests):  # the healthy peaks, per test
        assert pair.peaks[0, k] == pytest.approx(
            max(stats[stat](healthy[:e], w) for e in range(span[stat](w), 101)), rel=1e-12)
    m, pred, limit = rng.normal(0.6, 0.3, 400), rng.normal(1.0, 0.1, 400), np.full(400, 0.5)
    got = np.concatenate([pair.ratio(m[None, a:a + chunk], pred[None, a:a + chunk],
                                     limit[None, a:a + chunk], 0.25)[0]
                          for a in range(0, 400, chunk)])
    # Each statistic over its allowance, the windows continuing from the healthy buffer's
    # end; over 1 only once it has been over 1 for the window's length (the step: half).
    mm, pp = np.concatenate([healthy, m]), np.concatenate([np.zeros(100), pred])
    want = np.zeros(400)
    for k, (stat, w) in enumerate(tests):
        peak = pair.peaks[0, k]
        over = np.array([stats[stat](mm[:e], w) / (
            max(0.5 * peak / pair.peak[0], 2.0 * peak) + 0.25 * stats[stat](pp[:e], w))
            for e in range(101, 501)])
        stay = w // 2 if stat == "step" else w
        if stat == "step":
            over[200:] = 0.0  # (past sample 300 since the restart)
        lasting = [x if i >= stay - 1 and over[i - stay + 1:i + 1].min() > 1.0 else min(x, 1.0)
                   for i, x in enumerate(over)]
        want = np.maximum(want, lasting)
    assert (want > 1.0).any() and (want <= 1.0).any()  # (the test sees both)
    np.testing.assert_allclose(got, want, rtol=1e-9)
    # Chunks give one pass's answer to the last bit.
    again = _Sustained(1, tuple((st, w, st == "step") for st, w in tests))
    again.learn(healthy[None], np.zeros((1, 100)))
    again.onset_until = 300
    assert np.array_equal(got, again.ratio(m[None], pred[None], limit[None], 0.25)[0])


def test_a_sustained_statistic_must_be_known():
    with pytest.raises(ValueError, match="statistics must be mean, rms or step, got 'max'"):
        _Sustained(1, (("mean", 5, False), ("max", 5, False)))


def test_healthy_operation_names_no_suspect(simulator_config, monitor_config):
    monitor, _, suspects = run(simulator_config, monitor_config, FaultSpec())
    assert not monitor.fault and not suspects.any() and monitor.isolator.suspects == ()


def test_chunks_and_samples_give_the_answers_of_one_pass(simulator_config, monitor_config):
    fault = FaultSpec("tau_sea", "stuck", 3.1, 0.0)
    one, data, whole = run(simulator_config, monitor_config, fault, seconds=6.0)
    _, _, chunked = run(simulator_config, monitor_config, fault, seconds=6.0, chunk=13)
    assert np.array_equal(whole, chunked)
    streamed = JointMonitor(monitor_config.joints[0], monitor_config.settings)
    for k in range(data.t.size):
        streamed.step(float(data.t[k]), {s: float(v[k]) for s, v in data.measured.items()})
    streamed.isolator.flush()
    assert streamed.suspects == one.suspects == ("tau_sea",)
    # 2 s after the first fault (isolation.window_s) the bank stopped and the answer is kept.
    assert one.isolator.frozen and streamed.isolator.frozen
    assert {s: (e.rejected_s, e.by) for s, e in streamed.isolator.evidence.items()} == \
        {s: (e.rejected_s, e.by) for s, e in one.isolator.evidence.items()}


def test_a_long_alarm_judged_in_pieces_gives_the_answers_of_one_piece(
        simulator_config, monitor_config, monkeypatch):
    fault = FaultSpec("tau_sea", "stuck", 3.1, 0.0)
    one, _, whole = run(simulator_config, monitor_config, fault, seconds=6.0)
    monkeypatch.setattr(isolation, "JUDGE_BLOCK", 37)  # (the bank's span cut 50 times)
    cut, _, pieces = run(simulator_config, monitor_config, fault, seconds=6.0)
    assert np.array_equal(whole, pieces) and pieces.any()
    assert {s: (e.rejected_s, e.by) for s, e in cut.isolator.evidence.items()} == \
        {s: (e.rejected_s, e.by) for s, e in one.isolator.evidence.items()}


def lossy(data, lost, gap_at_s, gap):
    """Return the samples of ``data`` but ``lost`` single ones and ``gap`` from ``gap_at_s``."""
    keep = np.ones(data.t.size, dtype=bool)
    keep[lost] = False
    k = int(np.searchsorted(data.t, gap_at_s))
    keep[k:k + gap] = False
    return data.t[keep], {s: v[keep] for s, v in data.measured.items()}


def test_lost_samples_are_filled_in_linearly_and_the_given_ones_kept_exactly(monitor_config):
    iso = JointMonitor(monitor_config.joints[0], monitor_config.settings).isolator
    rng = np.random.default_rng(8)
    t = np.arange(3000) / FS
    keep = np.ones(t.size, dtype=bool)
    keep[[2100, 2500, 2501, 2502]] = False  # one and three lost, after the clock locked
    rows = np.vstack([t[keep], rng.normal(size=(len(iso._names), keep.sum()))])
    out, _, real = iso._filled(rows)
    assert out.shape[1] == t.size and np.array_equal(out[:, real], rows)
    np.testing.assert_allclose(out[0], t, atol=1e-12)
    k = int(np.flatnonzero(~real)[0])  # 2100: halfway between its neighbours
    np.testing.assert_allclose(out[1:, k], (out[1:, k - 1] + out[1:, k + 1]) / 2, rtol=1e-12)
    np.testing.assert_allclose(out[1:, 2501], out[1:, 2499] + (out[1:, 2503] - out[1:, 2499]) / 2,
                               rtol=1e-12)


@pytest.mark.parametrize("sensor, kind, size", [("tau_sea", "bias", 15.0),
                                                ("theta_l", "bias", 0.01),
                                                ("theta_m", "bias", 0.5)])
def test_lost_samples_are_filled_in_and_a_long_gap_ends_the_evidence(
        simulator_config, monitor_config, sensor, kind, size):
    sim_joint = dataclasses.replace(simulator_config.joints[0],
                                    fault=FaultSpec(sensor, kind, 3.0, size))
    data = Simulation(dataclasses.replace(simulator_config, joints=(sim_joint,))).advance(
        5000)[sim_joint.name]
    lost = np.random.default_rng(3).choice(np.arange(1000, 5000), 20, replace=False)
    # 20 single samples lost, bridged by the channels and filled in by the bank: the answer
    # of the samples all there. (Unfilled, the bank's filters took two periods for one, and a
    # theta_l bias was left with no suspect in 4 of 8 such runs.)
    full = JointMonitor(monitor_config.joints[0], monitor_config.settings)
    full.process(data.t, data.measured)
    assert full.isolator.suspects == (sensor,)
    some = JointMonitor(monitor_config.joints[0], monitor_config.settings)
    some.process(*lossy(data, lost, 9.0, 0))
    assert some.isolator.suspects == (sensor,)
    # A gap of 30 ms restarts the channels' filters just after the fault: the mismatches
    # after it (the restart's transient) are no evidence, the answer stays what it was.
    # (Before, the transient rejected the true sensor too: no suspect, for a theta_l or a
    # theta_m bias in 8 of 8 such runs.)
    gap = JointMonitor(monitor_config.joints[0], monitor_config.settings)
    gap.process(*lossy(data, lost, 3.15, 30))
    iso = gap.isolator
    assert sensor in iso.suspects and iso._gap_s == pytest.approx(3.149, abs=1e-3)
    assert all(e.rejected_s <= iso._gap_s for e in iso.evidence.values() if e.rejected)
    # In chunks, the same to the last sample, with and without the losses (a chunk with no
    # loss in it must give the answers of one with: the samples given are kept exactly).
    for drop in ((lost, 3.15, 30), (lost, 9.0, 0)):
        t, x = lossy(data, *drop)
        one = JointMonitor(monitor_config.joints[0], monitor_config.settings)
        whole = one.process(t, x) and one.isolation.suspects
        again = JointMonitor(monitor_config.joints[0], monitor_config.settings)
        parts = []
        for a in range(0, t.size, 333):
            again.process(t[a:a + 333], {s: v[a:a + 333] for s, v in x.items()})
            parts.append(again.isolation.suspects)
        assert np.array_equal(np.concatenate(parts), whole)
        assert {s: (e.rejected_s, e.by) for s, e in again.isolator.evidence.items()} == \
            {s: (e.rejected_s, e.by) for s, e in one.isolator.evidence.items()}


def test_an_invalid_reading_names_its_sensor_and_a_reset_forgets(joint, monitor_config):
    monitor = JointMonitor(joint, monitor_config.settings)
    x = at_rest(joint, 3000)
    t = np.arange(3000) / FS
    monitor.process(t, x)
    bad = {s: v[:10].copy() for s, v in x.items()}
    bad["tau_sea"][5] = math.nan
    monitor.process(3.0 + np.arange(10) / FS, bad)
    assert monitor.fault and monitor.suspects == ("tau_sea",)
    assert monitor.isolator.evidence["theta_l"].by == "invalid:tau_sea"
    monitor.process(3.01 + np.arange(3000) / FS, {s: v for s, v in x.items()})
    assert monitor.clear_faults()[0]
    assert monitor.suspects == () and not monitor.isolator.active


def test_two_faults_at_once_are_no_single_sensor(simulator_config, monitor_config):
    # A torque bias and a voltage bias together: r3 moves, which a torque fault cannot do,
    # and r1, r2 move, which a voltage fault cannot.
    sim_joint = dataclasses.replace(simulator_config.joints[0],
                                    fault=FaultSpec("tau_sea", "bias", 4.0, 15.0))
    data = Simulation(dataclasses.replace(simulator_config, joints=(sim_joint,))).advance(
        6000)[sim_joint.name]
    x = dict(data.measured)
    x["v_m"] = np.where(data.t >= 4.0, x["v_m"] + 0.5, x["v_m"])
    monitor = JointMonitor(monitor_config.joints[0], monitor_config.settings)
    monitor.process(data.t, x)
    assert monitor.fault and monitor.suspects == ()
    assert not monitor.isolator.explained and not monitor.isolation.explained[-1]


def test_an_isolator_without_alarms_only_buffers(joint, monitor_config):
    iso = Isolator(JointMonitor(joint, monitor_config.settings).channels,
                   monitor_config.settings)
    out = iso.process(np.arange(5) / FS, {c: np.zeros(5) for c in joint.constraints},
                      {c: np.full(5, 1.0) for c in joint.constraints},
                      {c: np.zeros(5, np.int8) for c in joint.constraints},
                      {c: np.zeros(5, bool) for c in joint.constraints}, {})
    assert not iso.active and not out.suspects.any() and out.explained.all()


def test_samples_missing_a_constraint_while_the_bank_runs_are_gaps(joint, monitor_config):
    # Streaming, a frame without v_m leaves the electrical constraint out of that sample: the
    # bank holds its last residual there, and the answer is the torque sensor's all the same.
    monitor = JointMonitor(joint, monitor_config.settings)
    x = {s: float(v[0]) for s, v in at_rest(joint, 1).items() if s != "dtheta_m"}
    for k in range(3000):
        monitor.step(k / FS, x)
    biased = dict(x, tau_sea=x["tau_sea"] + 50.0)
    for k in range(3000, 3800):
        values = biased if k % 3 else {s: v for s, v in biased.items() if s != "v_m"}
        monitor.step(k / FS, values)
    monitor.isolator.flush()
    assert monitor.fault and monitor.suspects == ("tau_sea",)


def test_isolation_off_names_nothing_and_costs_nothing(joint, monitor_config):
    settings = dataclasses.replace(monitor_config.settings, isolation_enabled=False)
    monitor = JointMonitor(joint, settings)
    x = at_rest(joint, 3000)
    x["tau_sea"] = np.where(np.arange(3000) >= 2500, x["tau_sea"] + 50.0, x["tau_sea"])
    monitor.process(np.arange(3000) / FS, x)
    assert monitor.fault and monitor.suspects == () and monitor.isolator.signals == ()
    assert not monitor.isolation.suspects.any() and not monitor.isolator.active


def _summary_by_index(t, mask, explained, signals):
    """
    Return the suspects at the last faulted sample, and since when, by indices.

    Since: the start of the run of that mask there, and not before the first faulted sample,
    over the whole record at once.
    """
    faulted = np.flatnonzero((mask != 0) | ~explained)
    if not faulted.size:
        return (), math.nan
    last = int(faulted[-1])
    final = int(mask[last])
    other = np.flatnonzero(mask[:last + 1] != final)
    since = max(int(other[-1]) + 1 if other.size else 0, int(faulted[0]))
    return tuple(s for k, s in enumerate(signals) if final >> k & 1), float(t[since])


@pytest.mark.parametrize("seed", range(6))
def test_the_summary_in_chunks_is_the_summary_of_the_whole(seed):
    rng = np.random.default_rng(seed)
    n = 3000
    # runs of random length and mask (many zeros, some unexplained faults), as isolation has
    values = rng.choice([0, 0, 1, 2, 4, 6, 16], size=60)
    mask = np.repeat(values, rng.integers(1, 100, size=60))[:n].astype(np.uint8)
    mask = np.concatenate([mask, np.zeros(n - mask.size, np.uint8)]) if mask.size < n else mask
    explained = rng.random(n) > 0.002
    t = 100.0 + np.arange(n) / 1000.0
    signals = ("theta_m", "theta_l", "tau_sea", "i_m", "v_m")
    want = _summary_by_index(t, mask, explained, signals)
    cuts = np.sort(rng.choice(np.arange(1, n), size=25, replace=False))
    summary = isolation.IsolationSummary(signals)
    for a, b in zip([0, *cuts], [*cuts, n]):
        summary.add(t[a:b], isolation.IsolationOutput(mask[a:b], explained[a:b]))
    summary.add(t[:0], isolation.IsolationOutput(mask[:0], explained[:0]))
    assert summary.result() == want
    assert isolation.summarise(t, isolation.IsolationOutput(mask, explained), signals) == want
    # nothing raised: nothing suspected
    none = isolation.IsolationSummary(signals).add(t, isolation.IsolationOutput(
        np.zeros(n, np.uint8), np.ones(n, bool)))
    assert none.result()[0] == () and math.isnan(none.result()[1])
