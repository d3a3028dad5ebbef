"""The compiled step (core/kernel.py) gives the objects' answers, sample for sample."""
import dataclasses
import math

import numpy as np
import pytest

from sea_diagnostics.core import kernel
from sea_diagnostics.core.frozen import FROZEN
from sea_diagnostics.core.monitor import JointMonitor
from sea_diagnostics.core.params import CusumParams
from sea_diagnostics.sim.faults import FaultSpec
from sea_diagnostics.sim.simulation import Simulation

pytestmark = pytest.mark.skipif(not kernel.available(), reason="numba switched off or missing")


@pytest.fixture(scope="module")
def frames(simulator_config):
    """
    Return 7 s of the paper's joint as ``(t, readings)`` frames, with what streams do.

    A driver 2 % slow with stamp jitter of 30 % of a period (so the filters' discretisation
    follows the rate); a tau_sea bias from 4.5 s (an alarm: isolation runs); 3 samples lost
    (bridged), then 200 (a restart); i_m invalid for 10 samples; v_m not given for 10; every
    third sample lost for 0.1 s (bridged again and again, as under overload); the stamps
    jumping back 2 s at 6 s (a publisher's restart); theta_l frozen for 40 samples, i_m for 30
    (the frozen-reading check).
    """
    sim = Simulation(simulator_config)
    js = sim.joints["sea_joint"]
    js.set_fault(FaultSpec("tau_sea", "bias", 4.5, 15.0))
    rec = js.advance(7000)
    rng = np.random.default_rng(3)
    t = rec.t * 1.02 + rng.uniform(-0.3, 0.3, rec.t.size) * 1.02e-3 + 1.0
    t[6000:] -= 2.0
    out = []
    for k in range(rec.t.size):
        if 2500 <= k < 2503 or 3500 <= k < 3700 or (4300 <= k < 4400 and k % 3 == 0):
            continue
        values = {s: float(v[k]) for s, v in rec.measured.items()}
        if 4000 <= k < 4010:
            values["i_m"] = math.nan
        if 4200 <= k < 4210:
            del values["v_m"]
        if 5500 <= k < 5540:
            values["theta_l"] = float(rec.measured["theta_l"][5500])
        if 5600 <= k < 5630:
            values["i_m"] = float(rec.measured["i_m"][5600])
        out.append((float(t[k]), values))
    return out


SETTINGS = {
    "paper": {},
    "filter_then_abs, no latch, min violation": dict(
        filter_mode="filter_then_abs", latch_faults=False, min_violation_s=0.01),
    "isolation off": dict(isolation_enabled=False),
}
JOINTS = {
    "paper": {},
    "play, ripple, friction": dict(backlash_rad=1e-4, ripple_cycles_per_rev=24.0,
                                   ripple_sin=0.3, ripple_cos=-0.2, coulomb_friction=0.3),
    "a spring characteristic of degree 4, with play": dict(
        backlash_rad=1e-4, spring_terms=(2.0e4, -3.0e6, 1.0e8)),
    "deflections beyond the calibrated range, either way": dict(
        spring_terms=(-2.0e5, 1.0e7), spring_range_rad=(0.002, 0.005)),
    "scaled thresholds, tracked resistance": dict(
        threshold_gain_torsional_spring=0.05, threshold_gain_joint_dynamics=0.05,
        threshold_gain_electrical_motor=0.1, resistance_tracking_s=2.0),
    "measured velocity, all five constraints": dict(
        velocity_source="measured", coulomb_friction=0.2, ripple_cycles_per_rev=6.0,
        ripple_sin=0.1, constraints=("torsional_spring", "joint_dynamics", "electrical_motor",
                                     "motor_dynamics", "motor_velocity")),
    "rigid": dict(transmission="rigid", k_sea=math.inf, k_eq=math.nan,
                  constraints=("joint_dynamics", "electrical_motor")),
    "frozen checks": dict(frozen_max_repeats_theta_m=5, frozen_max_repeats_theta_l=5,
                          frozen_max_repeats_tau_sea=2, frozen_max_repeats_i_m=9,
                          frozen_max_repeats_v_m=8, frozen_motion_theta_m=0.03,
                          frozen_motion_theta_l=5e-4),
    "frozen checks with tolerances": dict(
        frozen_max_repeats_theta_m=5, frozen_max_repeats_tau_sea=9, frozen_max_repeats_i_m=14,
        frozen_max_repeats_v_m=12, frozen_motion_theta_m=0.03, frozen_tolerance_tau_sea=0.03,
        frozen_tolerance_i_m=0.0075, frozen_tolerance_v_m=0.015),
    "cusum, whitened and not, scaled": dict(
        cusum={"torsional_spring": CusumParams(threshold=12.0, sigma=0.3, mean=0.01, drift=0.3),
               "joint_dynamics": CusumParams(threshold=15.0, sigma=0.05,
                                             whitening=(0.6, 0.2, -0.1)),
               "electrical_motor": CusumParams(threshold=20.0, sigma=0.01, mean=-0.002,
                                               whitening=(0.45,))},
        threshold_gain_torsional_spring=0.05, threshold_gain_electrical_motor=0.1),
    "both beside, one cusum alone, scaled": dict(
        cusum={"torsional_spring": CusumParams(threshold=12.0, sigma=0.3, beside=True),
               "joint_dynamics": CusumParams(threshold=15.0, sigma=0.05,
                                             whitening=(0.6, 0.2, -0.1), beside=True),
               "electrical_motor": CusumParams(threshold=20.0, sigma=0.01, whitening=(0.45,))},
        threshold_gain_torsional_spring=0.05, threshold_gain_electrical_motor=0.1),
    "rigid, frozen checks": dict(transmission="rigid", k_sea=math.inf, k_eq=math.nan,
                                 constraints=("joint_dynamics", "electrical_motor"),
                                 frozen_max_repeats_theta_m=5, frozen_motion_theta_m=0.03,
                                 frozen_max_repeats_i_m=9),
}


def states(jm):
    """Every state the monitor carries, as one float vector (NaN where none yet)."""
    frozen = [] if jm.frozen is None else \
        [jm.frozen._st] + [d.state.values for d in jm.frozen.detectors]
    return np.concatenate([jm.clock._st, jm.isolator._held, jm.isolator._ring.ordered().ravel()]
                          + [np.concatenate([ch._st, ch.state.values,
                                             getattr(ch.evaluator, "_st", [])])
                             for ch in jm.channels.values()] + frozen)


def assert_same(got, want, where):
    """
    Assert that two samples' outputs (constraint -> values) agree to 1e-9, NaN with NaN.

    Checked value by value in Python, and handed to numpy for the message only when they differ:
    per sample, ``assert_allclose`` would be half the test's time.
    """
    assert got.keys() == want.keys(), where
    for c, w in want.items():
        g = got[c]
        if len(g) != len(w) or not all(x == y or (x != x and y != y) or abs(x - y) <= 1e-9
                                       for x, y in zip(g, w)):
            np.testing.assert_allclose(g, w, rtol=0, atol=1e-9, equal_nan=True,
                                       err_msg=f"{where}, {c}")


@pytest.mark.parametrize("settings, joint", [(s, "paper") for s in SETTINGS]
                         + [("paper", j) for j in JOINTS if j != "paper"])
def test_compiled_and_object_steps_agree(monitor_config, frames, settings, joint):
    cfg = dataclasses.replace(monitor_config.settings, **SETTINGS[settings])
    j = monitor_config.joints[0]
    j = dataclasses.replace(j, thresholds=dict(j.thresholds, motor_dynamics=3.0,
                                               motor_velocity=5.0), **JOINTS[joint])
    compiled, objects = JointMonitor(j, cfg), JointMonitor(j, cfg)
    objects._packed = None  # the Python objects take every sample
    taken = 0
    outside = []
    for k, (t, values) in enumerate(frames):
        if k == 5200:  # a reset while the bias is still on, and one after
            assert compiled.clear_faults() == objects.clear_faults()
        a, b = compiled.step(t, values), objects.step(t, values)
        taken = compiled.compiled_steps
        assert_same(a, b, f"sample {k}")
        if "torsional_spring" in a:
            outside.append(a["torsional_spring"][5])
        for c in a:
            assert a[c][2] == b[c][2] and a[c][3] == b[c][3]
        assert compiled.suspects == objects.suspects, k
        assert compiled.fault == objects.fault, k
        if k % 500 == 0:
            np.testing.assert_allclose(states(compiled), states(objects), rtol=0, atol=1e-9,
                                       equal_nan=True, err_msg=f"sample {k}")
    assert compiled.clear_faults() == objects.clear_faults()
    if j.spring_range_rad:  # the deflection left the range both ways, and came back
        outside = np.array(outside)
        lo, hi = j.spring_range_rad
        assert (outside < lo).sum() > 100 and (outside > hi).sum() > 100
        assert np.isnan(outside).sum() > 100
    # The compiled step took all but the first stamp after each (re)start and the samples on
    # which the rate estimate re-discretised the filters (while the clock acquires a driver
    # 2 % slow): gaps bridged or restarted over and isolation's runs included.
    assert taken > 0.95 * len(frames)


def test_a_restart_keeps_the_state_shared(monitor_config, frames):
    """After restart() the objects and the compiled step still work on one state."""
    jm = JointMonitor(monitor_config.joints[0], monitor_config.settings)
    ref = JointMonitor(monitor_config.joints[0], monitor_config.settings)
    ref._packed = None
    for k, (t, values) in enumerate(frames[:3000]):
        if k == 2000:
            jm.restart()
            ref.restart()
        assert_same(jm.step(t, values), ref.step(t, values), f"sample {k}")
    S = jm._packed[0]
    assert jm.clock._st.base is S and jm.channels["torsional_spring"].state.values.base is S


def test_filters_of_another_order_are_refused():
    from sea_diagnostics.core.filters import RateTrackingFilter
    f = RateTrackingFilter([1.0], [1.0, 2.0, 3.0, 4.0], 1000.0)
    with pytest.raises(ValueError, match="order 2, got 3"):
        kernel._filter(kernel._Packer(), f)


def test_a_bank_steps_each_joint_as_it_steps_alone(monitor_config, frames):
    """
    MonitorBank: every joint's answers those of its objects, whatever it is given.

    Joints of four kinds (one with two constraints, so rows of other widths) in one bank;
    each misses a sample now and then (bridged on its next), and one takes some samples
    through its own step, between the bank's, on the same state.
    """
    from sea_diagnostics.core.bank import MonitorBank
    base = monitor_config.joints[0]
    base = dataclasses.replace(base, thresholds=dict(base.thresholds, motor_dynamics=3.0,
                                                     motor_velocity=5.0))
    joints = [dataclasses.replace(base, name=f"j{k}", **JOINTS[kind])
              for k, kind in enumerate(("paper", "play, ripple, friction",
                                        "measured velocity, all five constraints", "rigid",
                                        "frozen checks"))]
    cfg = monitor_config.settings
    banked = [JointMonitor(j, cfg) for j in joints]
    alone = [JointMonitor(j, cfg) for j in joints]
    for m in alone:
        m._packed = None
    bank = MonitorBank(banked)
    rng = np.random.default_rng(5)
    for k, (t, values) in enumerate(frames):
        samples = [None if rng.random() < 0.01 else values for _ in joints]
        by_itself = k % 97 == 0 and samples[1] is not None
        got = bank.step(t, [None if by_itself and j == 1 else v
                            for j, v in enumerate(samples)])
        if by_itself:
            got[1] = banked[1].step(t, values)
        for j, v in enumerate(samples):
            if v is None:
                assert got[j] is None
                continue
            want = alone[j].step(t, v)
            assert banked[j].fault == alone[j].fault, (k, j)
            assert_same(got[j], want, f"sample {k}, j{j}")
        if k % 700 == 0:
            for a, b in zip(banked, alone):
                assert a.suspects == b.suspects
                np.testing.assert_allclose(states(a), states(b), rtol=0, atol=1e-9,
                                           equal_nan=True)
    assert min(m.compiled_steps for m in banked) > 0.9 * len(frames)


@pytest.mark.parametrize("compiled", [True, False])
def test_a_banks_frame_is_each_joints_step_and_names_whose_faults_moved(
        monitor_config, frames, compiled):
    """
    MonitorBank.step_frame: a frame of readings by signal gives each joint its own step.

    Joints of one set of inputs but other kinds (frozen checks, a CUSUM beside, scaled
    thresholds) in one bank; now and then a joint is left out of the frame. Besides each
    joint's outputs, what the frame keeps (the latest evaluated rows, the samples counted)
    and what it says (the joints whose latched faults moved, which must include every joint
    whose fault changed; the compiled step names only those, those whose isolator took the
    sample and those refused) are checked against the joints stepped alone. Also with the
    objects taking every frame (no compiled step).
    """
    from sea_diagnostics.core.bank import MonitorBank
    base = monitor_config.joints[0]
    kinds = ("paper", "frozen checks", "both beside, one cusum alone, scaled",
             "scaled thresholds, tracked resistance")
    joints = [dataclasses.replace(base, name=f"j{k}", **JOINTS[kind])
              for k, kind in enumerate(kinds)]
    cfg = monitor_config.settings
    banked = [JointMonitor(j, cfg) for j in joints]
    alone = [JointMonitor(j, cfg) for j in joints]
    assert len({m.inputs for m in banked}) == 1
    for m in alone:
        m._packed = None
    bank = MonitorBank(banked)
    if not compiled:
        bank._packed = None
    rng = np.random.default_rng(8)
    n = len(joints)
    latest = [{} for _ in joints]
    counted = [0] * n
    moved = quiet = 0  # quiet: joint-samples the compiled step took without a look
    for k, (t, values) in enumerate(frames):
        slots = [j for j in range(n) if rng.random() >= 0.02]
        columns = {s: [v if j in slots else rng.normal() for j in range(n)]
                   for s, v in values.items()}
        faults = [m.fault for m in alone]
        latched = [{c for c, ch in m.channels.items() if ch.state.latched}
                   | ({FROZEN} if m.frozen is not None and m.frozen.fault else set())
                   for m in alone]
        changed = bank.step_frame(t, columns, slots, len(slots) == n)
        assert changed == sorted(changed) and set(changed) <= set(slots)

        for j in slots:
            want = alone[j].step(t, values)
            assert_same(bank.outputs(j), want, f"sample {k}, j{j}")
            assert banked[j].fault == alone[j].fault, (k, j)
            m = alone[j]
            now = {c for c, ch in m.channels.items() if ch.state.latched} \
                | ({FROZEN} if m.frozen is not None and m.frozen.fault else set())
            if now != latched[j] or m.fault != faults[j]:
                assert j in changed, (k, j)
                assert set(bank.was_latched(j)) == latched[j], (k, j)
                moved += 1
            elif compiled and bank._codes[j] == 0:
                assert j not in changed, (k, j)
                quiet += 1
            latest[j].update(want)
            counted[j] += 1
            rows = bank.latest[j]
            for c, (name, o) in enumerate(zip(banked[j].channels, rows.tolist())):
                if name in latest[j]:
                    assert_same({name: tuple(o[:6])}, {name: latest[j][name]}, (k, j))
    assert bank.windows[:, 2].tolist() == counted
    assert moved > 0  # the bias latched faults, the frozen readings too
    # (the paper's fixed thresholds WARN often on this stream: isolation looks then)
    assert quiet > 2000 if compiled else quiet == 0


def test_a_chunk_through_the_compiled_loop_is_the_steps_to_the_last_bit():
    # The isolator's filters take blocks of tens of samples: the compiled loop runs the
    # recursion of SosFilter.step (same order of operations), sharing its state.
    from sea_diagnostics.core import filters
    from sea_diagnostics.core.filters import SosFilter, butter_lowpass_sos, tustin_sos

    assert kernel.compiled() is not None and filters._compiled_chunk is not None
    sos = np.vstack([tustin_sos([1.0, 0.0], [0.01, 1.0], 1000.0), butter_lowpass_sos(5.0, 1e3)])
    x = np.random.default_rng(12).normal(size=300)
    stepped = SosFilter(sos)
    want = [stepped.step(v) for v in x.tolist()]
    chunked = SosFilter(sos)
    got = np.concatenate([chunked(x[:1]), chunked(x[1:50]), [chunked(float(x[50]))],
                          chunked(np.repeat(x[51:], 2)[::2])])  # (strided: made contiguous)
    np.testing.assert_array_equal(got, want)
    np.testing.assert_array_equal(chunked.zi, stepped.zi)
