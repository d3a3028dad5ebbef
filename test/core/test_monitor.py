"""The per-joint pipeline: streaming equals batch; invalid readings are sensor faults."""
import dataclasses

import numpy as np
import pytest

from sea_diagnostics.core.detector import Level
from sea_diagnostics.sim.faults import FaultSpec
from sea_diagnostics.core.monitor import ChannelOutput, JointMonitor
from sea_diagnostics.core.params import CusumParams
from sea_diagnostics.sim.simulation import Simulation
from rounding import assert_close as close


@pytest.fixture(scope="module")
def recording(simulator_config):
    """6 s of the paper's joint with a tau_sea bias at 3 s and a theta_l dropout at 4.5-4.6 s."""
    sim = Simulation(simulator_config)
    js = sim.joints["sea_joint"]
    js.set_fault(FaultSpec("tau_sea", "bias", 3.0, 15.0))
    first = js.advance(4500)
    js.set_fault(FaultSpec("theta_l", "dropout", 4.5, 0.0))
    gap = js.advance(100)
    js.set_fault(FaultSpec("none"))
    rest = js.advance(1400)
    from sea_diagnostics.sim.simulation import SimChunk
    return SimChunk.concatenate([first, gap, rest])


def run_chunks(monitor_config, rec, sizes):
    jm = JointMonitor(monitor_config.joints[0], monitor_config.settings)
    outs, k = [], 0
    for n in sizes:
        sl = slice(k, k + n)
        outs.append(jm.process(rec.t[sl], {s: v[sl] for s, v in rec.measured.items()}))
        k += n
    assert k == rec.t.size
    return {c: ChannelOutput.concatenate([o[c] for o in outs]) for c in outs[0]}


SCALED = dict(threshold_gain_torsional_spring=0.05, threshold_gain_joint_dynamics=0.05,
              threshold_gain_electrical_motor=0.1, resistance_tracking_s=2.0)
"""Thresholds scaled with the excitation and a (fast, for a test) tracked resistance."""
CUSUM = dict(cusum={
    "torsional_spring": CusumParams(threshold=12.0, sigma=0.3, mean=0.01, drift=0.3),
    "joint_dynamics": CusumParams(threshold=15.0, sigma=0.05, whitening=(0.6, 0.2, -0.1)),
    "electrical_motor": CusumParams(threshold=20.0, sigma=0.01, whitening=(0.45,))})
"""Every constraint evaluated by a CUSUM, two of them whitened; the bias reaches the cap."""
CUSUM_SCALED = dict(CUSUM, threshold_gain_torsional_spring=0.05,
                    threshold_gain_electrical_motor=0.1)
"""The same, two of the allowances growing with the excitation."""
BOTH = dict(CUSUM_SCALED, cusum={c: dataclasses.replace(p, beside=c != "joint_dynamics")
                                 for c, p in CUSUM["cusum"].items()})
"""The low-pass beside the CUSUM on two constraints (evaluation both), one CUSUM alone."""


@pytest.mark.parametrize("mode, latch, friction, extra", [
    ("abs_then_filter", True, 0.0, {}), ("filter_then_abs", True, 0.0, {}),
    ("abs_then_filter", False, 0.0, {}), ("filter_then_abs", True, 0.3, {}),
    ("abs_then_filter", True, 0.0, SCALED), ("abs_then_filter", False, 0.0, CUSUM),
    ("abs_then_filter", True, 0.3, CUSUM_SCALED), ("filter_then_abs", False, 0.0, BOTH)])
def test_sample_by_sample_random_chunks_and_one_pass_agree(monitor_config, recording, mode,
                                                           latch, friction, extra):
    cfg = dataclasses.replace(
        monitor_config, settings=dataclasses.replace(monitor_config.settings, filter_mode=mode,
                                                     min_violation_s=0.01, latch_faults=latch),
        joints=tuple(dataclasses.replace(j, coulomb_friction=friction, **extra)
                     for j in monitor_config.joints))
    recording = dataclasses.replace(recording, measured=dict(recording.measured))
    recording.measured["i_m"] = recording.measured["i_m"].copy()
    recording.measured["i_m"][:3] = np.nan  # invalid from the very first sample
    n = recording.t.size
    whole = run_chunks(cfg, recording, [n])
    # Sample by sample through the warm-up, the fault's onset (3 s) and the dropout (4.5-4.6 s),
    # in one chunk between them: the events are where a chunk's edge could matter.
    k0, k1, k2, k3, k4 = 1000, 2950, 3150, 4450, 4700
    single = run_chunks(cfg, recording, [1] * k0 + [k1 - k0] + [1] * (k2 - k1) + [k3 - k2]
                        + [1] * (k4 - k3) + [n - k4])
    rng = np.random.default_rng(3)
    sizes = []
    while sum(sizes) < n:
        sizes.append(int(min(rng.integers(1, 700), n - sum(sizes))))
    chunked = run_chunks(cfg, recording, sizes)
    for other in (single, chunked):
        for c in whole:
            a, b = whole[c], other[c]
            close(b.r, a.r)
            close(b.e, a.e)
            close(b.limit, a.limit)
            close(b.tracked, a.tracked)
            np.testing.assert_array_equal(b.level, a.level)
            np.testing.assert_array_equal(b.fault, a.fault)
            np.testing.assert_array_equal(b.invalid, a.invalid)


def test_nan_reading_faults_the_constraints_that_read_it(monitor_config, simulator_config):
    sim = Simulation(simulator_config)
    js = sim.joints["sea_joint"]
    js.set_fault(FaultSpec("theta_l", "dropout", 2.0, 0.0))
    rec = js.advance(2500)
    jm = JointMonitor(monitor_config.joints[0], monitor_config.settings)
    out = jm.process(rec.t, rec.measured)
    gap = rec.t >= 2.0
    for c in ("torsional_spring", "joint_dynamics"):  # both read theta_l
        assert out[c].invalid[gap].all() and not out[c].invalid[~gap].any()
        assert out[c].fault[gap].all() and not out[c].fault[~gap].any()
        assert np.isnan(out[c].r[gap]).all() and np.isnan(out[c].e[gap]).all()
        assert jm.channels[c].state.detection_s == pytest.approx(2.0)
    assert not out["electrical_motor"].fault.any()
    ok, why = jm.clear_faults()
    assert not ok
    assert "sea_joint/torsional_spring: inputs still invalid" in why
    assert "sea_joint/joint_dynamics: inputs still invalid" in why


def test_leading_invalid_samples_defer_the_start(monitor_config):
    jm = JointMonitor(monitor_config.joints[0], monitor_config.settings)
    n = 10
    j = monitor_config.joints[0]
    x = {"theta_m": np.full(n, 1.2 * j.gear_ratio), "theta_l": np.full(n, 1.2),
         "tau_sea": np.zeros(n), "i_m": np.zeros(n), "v_m": np.zeros(n)}
    x["tau_sea"][:3] = np.nan
    out = jm.process(np.arange(n) / 1000.0, x)["torsional_spring"]
    assert np.isnan(out.r[:3]).all()
    np.testing.assert_allclose(out.r[3:], 0.0, atol=1e-9)
    assert out.fault[:3].all()


def test_restart_clears_faults_and_warms_up_again(monitor_config, simulator_config):
    sim = Simulation(simulator_config)
    js = sim.joints["sea_joint"]
    js.set_fault(FaultSpec("tau_sea", "bias", 1.0, 15.0))
    jm = JointMonitor(monitor_config.joints[0], monitor_config.settings)
    rec = js.advance(2000)
    jm.process(rec.t, rec.measured)
    assert jm.fault
    jm.restart()
    assert not jm.fault
    rec = js.advance(10)
    out = jm.process(rec.t, rec.measured)
    assert (out["torsional_spring"].level == Level.WARMUP).all()


def test_inputs_are_the_union_of_the_enabled_constraints(monitor_config):
    j = dataclasses.replace(monitor_config.joints[0], constraints=("electrical_motor",))
    assert JointMonitor(j, monitor_config.settings).inputs == ("theta_m", "i_m", "v_m")


@pytest.mark.parametrize("mode, latch, extra", [
    ("abs_then_filter", True, {}), ("filter_then_abs", False, {}),
    ("filter_then_abs", True, SCALED), ("abs_then_filter", False, CUSUM),
    ("abs_then_filter", True, CUSUM_SCALED), ("filter_then_abs", True, BOTH)])
def test_scalar_step_equals_batch(monitor_config, recording, mode, latch, extra):
    # The streaming path (floats, plain Python) against the batch path (arrays, scipy).
    cfg = dataclasses.replace(
        monitor_config, settings=dataclasses.replace(monitor_config.settings, filter_mode=mode,
                                                     min_violation_s=0.01, latch_faults=latch),
        joints=tuple(dataclasses.replace(j, **extra) for j in monitor_config.joints))
    measured = dict(recording.measured)
    measured["i_m"] = measured["i_m"].copy()
    measured["i_m"][:3] = np.nan
    whole = run_chunks(cfg, dataclasses.replace(recording, measured=measured),
                       [recording.t.size])
    jm = JointMonitor(cfg.joints[0], cfg.settings)
    steps = [jm.step(float(t), {k: float(v[i]) for k, v in measured.items()})
             for i, t in enumerate(recording.t)]
    for c, ref in whole.items():
        r, e, level, fault, limit, tracked = (np.array(col)
                                              for col in zip(*(s[c] for s in steps)))
        close(r, ref.r)
        close(e, ref.e)
        close(limit, ref.limit)
        close(tracked, ref.tracked)
        np.testing.assert_array_equal(level, ref.level)
        np.testing.assert_array_equal(fault, ref.fault)
        assert jm.channels[c].state.detection_s == pytest.approx(
            ref_detection(ref, recording.t), nan_ok=True)


def ref_detection(out, t):
    idx = np.flatnonzero(out.fault)
    return float(t[idx[0]]) if idx.size else float("nan")


def test_step_evaluates_only_constraints_whose_inputs_are_there(monitor_config):
    jm = JointMonitor(monitor_config.joints[0], monitor_config.settings)
    out = jm.step(1.0, {"theta_m": 105.0, "theta_l": 1.0, "tau_sea": 0.0, "v_m": 0.0})
    assert set(out) == {"torsional_spring"}


def test_a_frame_without_a_constraints_inputs_is_a_sample_it_bridges(
        monitor_config, simulator_config):
    # Frames that lack tau_sea (a topic's message lost) still move the joint's clock on; the
    # constraints that read tau_sea bridge those samples when they next get one, as if lost;
    # the electrical constraint, which does not read it, sees every sample.
    rec = Simulation(simulator_config).joints["sea_joint"].advance(3000)
    jm = JointMonitor(monitor_config.joints[0], monitor_config.settings)
    lacking = set(range(1500, 3000, 100))
    for i, tk in enumerate(rec.t):
        values = {k: float(v[i]) for k, v in rec.measured.items()
                  if not (k == "tau_sea" and i in lacking)}
        jm.step(float(tk), values)
    ch = jm.channels
    assert ch["torsional_spring"].bridged_samples == len(lacking)
    assert ch["joint_dynamics"].bridged_samples == len(lacking)
    assert ch["electrical_motor"].bridged_samples == 0


def test_filters_restart_after_a_gap_so_its_end_raises_nothing(monitor_config, simulator_config):
    # Unlatched, so that what happens after the gap is visible: once readings are back the
    # filters restart in steady state with a new warm-up, instead of being fed a step.
    settings = dataclasses.replace(monitor_config.settings, latch_faults=False)
    sim = Simulation(simulator_config)
    js = sim.joints["sea_joint"]
    js.set_fault(FaultSpec("theta_l", "dropout", 4.0, 0.0))
    first = js.advance(4100)
    js.set_fault(FaultSpec("none"))
    rest = js.advance(4000)
    jm = JointMonitor(monitor_config.joints[0], settings)
    a = jm.process(first.t, first.measured)
    b = jm.process(rest.t, rest.measured)
    for c in ("torsional_spring", "joint_dynamics"):
        assert a[c].fault[first.t >= 4.0].all()
        assert not b[c].fault.any(), c
        warm = rest.t < rest.t[0] + jm.channels[c].warmup_s
        assert (b[c].level[warm] == Level.WARMUP).all()


def test_warmup_starts_at_the_first_valid_sample(monitor_config, simulator_config):
    settings = dataclasses.replace(monitor_config.settings, latch_faults=False)
    rec = Simulation(simulator_config).joints["sea_joint"].advance(6000)
    measured = dict(rec.measured)
    measured["tau_sea"] = np.where(rec.t < 2.5, np.nan, measured["tau_sea"])
    jm = JointMonitor(monitor_config.joints[0], settings)
    out = jm.process(rec.t, measured)
    ch = jm.channels["joint_dynamics"]
    assert ch.state.warmup_end_s == pytest.approx(2.5 + ch.warmup_s)
    valid = rec.t >= 2.5
    assert not out["joint_dynamics"].fault[valid].any()


def drop(rec, idx):
    keep = np.ones(rec.t.size, dtype=bool)
    keep[idx] = False
    return rec.t[keep], {k: v[keep] for k, v in rec.measured.items()}, keep


def test_dropped_samples_are_bridged_and_raise_nothing(monitor_config, simulator_config):
    rec = Simulation(simulator_config).joints["sea_joint"].advance(6000)
    rng = np.random.default_rng(5)
    # 3 % of the samples lost, singly and in bursts of up to 15 ms, as best-effort DDS does.
    idx = np.unique(np.concatenate([rng.choice(np.arange(100, 5900), 150, replace=False),
                                    np.arange(3000, 3015), np.arange(4500, 4503)]))
    t, measured, keep = drop(rec, idx)
    full = JointMonitor(monitor_config.joints[0], monitor_config.settings).process(
        rec.t, rec.measured)
    jm = JointMonitor(monitor_config.joints[0], monitor_config.settings)
    gappy = jm.process(t, measured)
    for c in full:
        assert not gappy[c].fault.any(), c
        # Interpolating the lost samples keeps e within 10 % of the threshold of the full run
        # (interpolated samples carry no noise, which the rectifying |r| otherwise averages).
        warm = t >= jm.channels[c].warmup_s
        diff = np.abs(gappy[c].e[warm] - full[c].e[keep][warm])
        assert diff.max() < 0.1 * jm.channels[c].threshold, c
        assert jm.channels[c].bridged_samples == idx.size
        assert jm.channels[c].gap_restarts == 0
    # The streaming path bridges in the same way.
    js = JointMonitor(monitor_config.joints[0], monitor_config.settings)
    steps = [js.step(float(tk), {k: float(v[i]) for k, v in measured.items()})
             for i, tk in enumerate(t)]
    for c in full:
        e = np.array([s[c][1] for s in steps])
        close(e, gappy[c].e)


def test_a_long_gap_restarts_the_filters_with_a_warmup(monitor_config, simulator_config):
    rec = Simulation(simulator_config).joints["sea_joint"].advance(6000)
    t, measured, _ = drop(rec, np.arange(3000, 3100))  # 100 ms lost
    jm = JointMonitor(monitor_config.joints[0], monitor_config.settings)
    out = jm.process(t, measured)
    for c, ch in jm.channels.items():
        assert ch.gap_restarts == 1 and ch.bridged_samples == 0
        assert ch.state.warmup_end_s == pytest.approx(3.1 + ch.warmup_s)
        after = (t >= 3.1) & (t < 3.1 + ch.warmup_s)
        assert (out[c].level[after] == Level.WARMUP).all()
        assert not out[c].fault.any()


@pytest.mark.parametrize("rate_hz", [980.0, 1020.0])
def test_jitter_of_45_percent_off_a_driver_2_percent_off_rate_raises_nothing(
        monitor_config, simulator_config, rate_hz):
    # A "1 kHz" driver at 980 or 1020 Hz whose stamps jitter by +-45 % of a period, with 0.5 %
    # of its samples lost and a burst of 20: the clock finds exactly the lost samples, and the
    # derivatives, scaled to the real rate, leave the residuals where they are without jitter at
    # the nominal rate (before this, +-30 % latched electrical_motor within a second).
    sim = dataclasses.replace(simulator_config, rate_hz=rate_hz, internal_rate_hz=5 * rate_hz)
    rec = Simulation(sim).joints["sea_joint"].advance(8000)
    rng = np.random.default_rng(9)
    jittered = rec.t + rng.uniform(-0.45, 0.45, rec.t.size) / rate_hz
    idx = np.unique(np.concatenate([rng.choice(np.arange(2000, 7900), 30, replace=False),
                                    np.arange(5000, 5020)]))
    t, measured, keep = drop(dataclasses.replace(rec, t=jittered), idx)
    jm = JointMonitor(monitor_config.joints[0], monitor_config.settings)
    out = jm.process(t, measured)
    # What a monitor told the true rate makes of the same samples with their true stamps.
    exact = dataclasses.replace(monitor_config.settings, sample_rate_hz=rate_hz)
    reference = JointMonitor(monitor_config.joints[0], exact).process(rec.t[keep], measured)
    js = JointMonitor(monitor_config.joints[0], monitor_config.settings)
    steps = [js.step(float(tk), {k: float(v[i]) for k, v in measured.items()})
             for i, tk in enumerate(t)]
    for c, ch in jm.channels.items():
        assert not out[c].fault.any(), c
        assert ch.bridged_samples == idx.size and ch.gap_restarts == 0  # only the lost ones
        warm = t >= 3.0  # past every warm-up and the clock's acquisition
        diff = np.abs(out[c].e[warm] - reference[c].e[warm])
        assert diff.max() < 0.01 * ch.threshold, c
        close(np.array([s[c][1] for s in steps]), out[c].e)
