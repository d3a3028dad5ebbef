"""The sample clock: jitter, rate offset and loss told apart (core/clock.py)."""
import math

import numpy as np
import pytest

from sea_diagnostics.core.clock import (JITTER_LIMIT, MAX_RATE_OFFSET, SampleClock, _schedule,
                                        estimate_rate_hz)


def stamps(rate_hz, n, jitter, seed, lost=(), loss_probability=0.0, ramp_per_s=0.0):
    """
    Stamps of a driver sampling at ``rate_hz`` with jitter (fraction of a period) and losses.

    Returns the kept stamps and the true number of samples from each to the next, which is what
    the clock must find. ``ramp_per_s`` changes the rate by that fraction per second.
    """
    rng = np.random.default_rng(seed)
    k = np.arange(n)
    grid = np.cumsum(1.0 / (rate_hz * (1.0 + ramp_per_s * k / rate_hz)))
    t = grid + rng.uniform(-jitter, jitter, n) / rate_hz
    keep = rng.random(n) >= loss_probability
    for a, b in lost:
        keep[a:b] = False
    idx = np.flatnonzero(keep)
    return t[idx], np.diff(idx)


@pytest.mark.parametrize("rate_hz", [980.0, 1000.0, 1020.0])
def test_jitter_of_45_percent_at_2_percent_off_rate_finds_exactly_the_lost_samples(rate_hz):
    # Uniform jitter of +-45 % of a period, 0.2 % of samples lost at random and two bursts (20
    # and 200 samples): every stamp's step is the true one, from the first to the last.
    t, true = stamps(rate_hz, 200_000, JITTER_LIMIT, seed=int(rate_hz),
                     lost=[(50_000, 50_020), (120_000, 120_200)], loss_probability=0.002)
    clock = SampleClock(1000.0)
    steps, ratio = clock.process(t)
    assert steps[0] == 0
    np.testing.assert_array_equal(steps[1:], true)
    assert clock.locked
    assert clock.rate_hz == pytest.approx(rate_hz, rel=1e-5)
    assert ratio[-1] == pytest.approx(1000.0 / rate_hz, rel=1e-5)


def test_a_slow_rate_change_is_followed():
    # 10 ppm per second for 10 minutes (the rate moves by 0.6 %), +-45 % jitter.
    t, true = stamps(1000.0, 600_000, JITTER_LIMIT, seed=4, ramp_per_s=10e-6)
    steps, _ = SampleClock(1000.0).process(t)
    np.testing.assert_array_equal(steps[1:], true)


def test_during_acquisition_a_lost_sample_may_be_missed_but_none_is_invented():
    # In the first samples the grid's phase is not yet known to better than the jitter, so
    # a single lost sample cannot be told from jitter: the clock takes the smaller step.
    t, true = stamps(1000.0, 3000, JITTER_LIMIT, seed=5, lost=[(3, 4), (10, 11), (2000, 2001)])
    steps, _ = SampleClock(1000.0).process(t)
    assert (steps[1:] <= true).all()
    assert steps[1:][np.flatnonzero(true > 1)[-1]] == 2  # after the first second it is found


@pytest.mark.parametrize("sizes", [[1] * 50 + [7, 300, 64, 5000], [10_000], [3, 9999, 1]])
def test_chunks_and_single_stamps_give_one_pass(sizes):
    t, _ = stamps(990.0, 20_000, 0.4, seed=6, lost=[(9000, 9030)], loss_probability=0.003)
    one = SampleClock(1000.0).process(t)
    clock = SampleClock(1000.0)
    parts, i = [], 0
    for size in sizes + [t.size]:
        parts.append(clock.process(t[i:i + size]))
        i += size
    np.testing.assert_array_equal(np.concatenate([p[0] for p in parts]), one[0])
    # The steady filter runs vectorised over blocks that depend on the chunks: the period
    # estimates agree to rounding.
    np.testing.assert_allclose(np.concatenate([p[1] for p in parts]), one[1], rtol=1e-10)
    stepped = SampleClock(1000.0)
    seq = [stepped.step(float(x)) for x in t]
    np.testing.assert_array_equal([s for s, _ in seq], one[0])
    np.testing.assert_allclose([r for _, r in seq], one[1], rtol=1e-10)


def test_a_stamp_not_later_than_the_last_restarts_the_clock():
    clock = SampleClock(1000.0)
    steps, _ = clock.process(np.array([1.0, 1.001, 1.002, 1.002, 0.5, 0.501, 0.502]))
    np.testing.assert_array_equal(steps, [0, 1, 1, 0, 0, 1, 1])


def test_a_long_gap_finds_the_phase_again():
    # 5 s lost at 1 kHz (more than the clock extrapolates): counted, then the grid is found
    # afresh, and the next small loss is still not invented.
    t = np.concatenate([np.arange(20_000), 25_000 + np.arange(20_000)]) / 1000.0
    steps, _ = SampleClock(1000.0).process(t)
    assert steps[20_000] == 5001
    assert (steps[20_001:] == 1).all()


@pytest.mark.parametrize("rate_hz", [800.0, 1250.0])
def test_the_period_estimate_stays_within_the_rate_bounds(rate_hz):
    # A source 20 % or 25 % off nominal is beyond what the clock follows: its estimate stops
    # at the bound (and the supervisor reports the rate as off).
    t = np.arange(20_000) / rate_hz
    _, ratio = SampleClock(1000.0).process(t)
    assert ratio.max() <= 1.0 + MAX_RATE_OFFSET
    assert ratio.min() >= 1.0 / (1.0 + MAX_RATE_OFFSET)
    assert ratio[-1] == pytest.approx(1.0 + MAX_RATE_OFFSET if rate_hz < 1000.0
                                      else 1.0 / (1.0 + MAX_RATE_OFFSET))


def test_the_gain_schedule_starts_from_the_prior_and_ends_at_lock():
    alphas, betas, widths, (alpha, beta) = _schedule()
    # First update: the Kalman gain of a stamp against a prediction whose phase is one stamp's
    # jitter (plus the period prior): p00 / (p00 + r) with p00 = r + 0.05², r = 0.45² / 3.
    r = JITTER_LIMIT ** 2 / 3.0
    assert alphas[0] == pytest.approx((r + 0.05 ** 2) / (2 * r + 0.05 ** 2), rel=1e-12)
    assert np.all(np.diff(widths) <= 0.0) and widths[-1] >= 0.5
    assert 900 < alphas.size < 1000  # locked within a second at 1 kHz
    # Steady: the Riccati solution, a critically damped alpha-beta filter
    # (beta = alpha² / (2 - alpha)) whose phase is known to 0.0077 periods, well inside the
    # margin of 0.05 that the jitter leaves.
    assert alpha < 0.001
    assert beta == pytest.approx(alpha ** 2 / (2 - alpha), rel=1e-3)
    assert math.sqrt(alpha * r) == pytest.approx(0.0077, abs=1e-4)


def test_estimate_rate_hz():
    t, _ = stamps(1015.0, 20_000, 0.2, seed=7)
    assert estimate_rate_hz(t, 1000.0) == pytest.approx(1015.0, rel=1e-5)
    assert estimate_rate_hz(t[:100], 1000.0) == 1000.0  # too short to know better
    assert math.isclose(estimate_rate_hz(np.arange(10_000) / 1000.0, 1000.0), 1000.0,
                        rel_tol=1e-9)


def test_the_clock_locks_within_a_thousand_samples():
    clock = SampleClock(1000.0)
    clock.process(np.arange(900) / 1000.0)
    assert not clock.locked
    clock.process((900 + np.arange(200)) / 1000.0)
    assert clock.locked


def test_a_long_run_keeps_the_vectorised_filter_with_the_sequential_one():
    # 1e6 stamps (17 min at 1 kHz): the vectorised filter works on the stamps' departure from
    # its own prediction, so its rounding does not grow with the grid time (filtering the grid
    # times themselves drifted to 2e-7 of the period after 4e6 samples).
    t, true = stamps(990.0, 1_000_000, JITTER_LIMIT, seed=8, loss_probability=1e-4)
    steps, ratio = SampleClock(1000.0).process(t)
    np.testing.assert_array_equal(steps[1:], true)
    stepped = SampleClock(1000.0)
    last = [stepped.step(float(x)) for x in t][-1]
    assert last[0] == steps[-1]
    assert last[1] == pytest.approx(ratio[-1], rel=1e-11)
