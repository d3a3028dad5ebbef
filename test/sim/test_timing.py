"""The simulator's timing nuisances: jitter, lost cycles, a drifting topic clock."""
import numpy as np
import pytest

from sea_diagnostics.core.validation import ParameterError
from sea_diagnostics.sim.simulation import SimulationConfig
from sea_diagnostics.sim.timing import StampTiming, TimingParams, timing_seed

TOPICS = ("joint_states", "sea_torque")


def run(params, n=20_000, chunks=None, rate_hz=500.0, seed=3):
    timing = StampTiming(params, rate_hz, timing_seed(seed))
    sizes = chunks or [n]
    parts, start = [], 0
    for size in sizes:
        parts.append(timing.cycles(np.arange(start, start + size), TOPICS))
        start += size
    offsets = {t: np.concatenate([p[0][t] for p in parts]) for t in TOPICS}
    return offsets, np.concatenate([p[1] for p in parts])


def test_defaults_give_the_exact_grid():
    offsets, kept = run(TimingParams())
    np.testing.assert_array_equal(offsets["joint_states"], np.arange(20_000) * 2_000_000)
    np.testing.assert_array_equal(offsets["sea_torque"], offsets["joint_states"])
    assert kept.all()


def test_jitter_is_uniform_within_the_bound_and_common_to_the_topics():
    offsets, _ = run(TimingParams(jitter_periods=0.45))
    jitter = (offsets["joint_states"] - np.arange(20_000) * 2_000_000) / 2_000_000
    assert np.abs(jitter).max() <= 0.45 + 1e-6
    assert np.abs(jitter).max() > 0.44  # it reaches the bound
    assert abs(jitter.mean()) < 0.01 and jitter.std() == pytest.approx(0.45 / 3 ** 0.5, rel=0.02)
    np.testing.assert_array_equal(offsets["sea_torque"], offsets["joint_states"])


def test_the_drifting_topic_gains_drift_ppm_of_the_elapsed_time():
    offsets, _ = run(TimingParams(drift_ppm=-250.0, drift_topic="sea_torque"))
    elapsed_ns = np.arange(20_000) * 2_000_000
    np.testing.assert_allclose(offsets["sea_torque"] - offsets["joint_states"],
                               -250e-6 * elapsed_ns, atol=1.0)


def test_losses_come_in_bursts_of_the_given_length_at_the_given_rate():
    _, kept = run(TimingParams(loss_probability=0.01, loss_burst=4), n=200_000)
    edges = np.flatnonzero(np.diff(np.concatenate([[1], kept.astype(np.int8), [1]])))
    runs = edges[1::2] - edges[::2]
    assert (runs % 4 == 0).all()
    # A cycle outside a burst starts one with probability p: a fraction 4p / (1 + 4p) is lost.
    assert np.mean(~kept) == pytest.approx(0.04 / 1.04, rel=0.05)


def test_chunks_give_one_pass():
    params = TimingParams(jitter_periods=0.3, loss_probability=0.02, loss_burst=3,
                          drift_ppm=50.0, drift_topic="joint_states")
    one = run(params, n=5000)
    chunked = run(params, chunks=[1, 7, 100, 2, 4890])
    for t in TOPICS:
        np.testing.assert_array_equal(chunked[0][t], one[0][t])
    np.testing.assert_array_equal(chunked[1], one[1])


def test_timing_parameters_are_checked_with_the_simulator_parameters(simulator_params):
    config = SimulationConfig.from_mapping(dict(simulator_params, timing={
        "jitter_periods": 0.2, "drift_topic": "motor_current", "drift_ppm": 30.0}))
    assert config.timing == TimingParams(jitter_periods=0.2, drift_topic="motor_current",
                                         drift_ppm=30.0)
    with pytest.raises(ParameterError,
                       match=r"timing\.jitter_periods must be >= 0 and < 0\.5, got 0\.5"):
        SimulationConfig.from_mapping(dict(simulator_params, timing={"jitter_periods": 0.5}))
    with pytest.raises(ParameterError, match=r"timing\.drift_topic must be one of"):
        SimulationConfig.from_mapping(dict(simulator_params, timing={"drift_topic": "tf"}))
    with pytest.raises(ParameterError, match=r"timing\.jitter is not a simulator parameter"):
        SimulationConfig.from_mapping(dict(simulator_params, timing={"jitter": 0.1}))
