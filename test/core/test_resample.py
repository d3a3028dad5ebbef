"""
Irregular stamps onto the monitor's grid (core/resample.py), and telling them from a grid's.

The resampler's rule, which every test here is derived from: grid point ``k / rate`` between
consecutive samples ``a`` and ``b`` is ``x_a + (k / rate - t_a) / (t_b - t_a) (x_b - x_a)``
when ``t_b - t_a <= max_interval_s``, is ``x_a`` when it falls on ``t_a``, and is left out
otherwise.
"""
import numpy as np
import pytest

from sea_diagnostics.core.resample import Resampler, judge_timing, resample
from sea_diagnostics.sim.timing import irregular_stamps


def _irregular(seed=1, duration_s=20.0):
    rng = np.random.default_rng(seed)
    t = 1000.0 + irregular_stamps(duration_s, rng)
    x = np.stack([np.sin(2.0 * np.pi * 0.7 * t), rng.normal(size=t.size)])
    return t, x


def test_a_recording_on_the_grid_comes_out_as_it_went_in():
    t = 1000.0 + np.arange(5000) / 1000.0  # (not exactly k / 1000 in floating point)
    x = np.random.default_rng(2).normal(size=(3, t.size))
    tg, xg = resample(t, x, 1000.0, 0.02)
    assert np.array_equal(xg, x)
    assert np.allclose(tg, t, rtol=0.0, atol=1e-9)


def test_grid_points_are_the_linear_interpolation_of_their_neighbours():
    t, x = _irregular()
    inside = np.diff(t) <= 0.02
    tg, xg = resample(t, x, 1000.0, 0.02)
    k = np.searchsorted(t, tg, side="right") - 1
    assert inside[np.minimum(k, inside.size - 1)][tg < t[-1]].all()  # none in an outage
    for row in range(2):  # (the resampler works in periods: rounding to 1e-9)
        assert np.allclose(xg[row], np.interp(tg, t, x[row]), rtol=0.0, atol=1e-8)
    # every grid point is there but those strictly inside an outage
    u = t * 1000.0
    a, b = u[:-1][~inside], u[1:][~inside]
    dropped = np.maximum(np.ceil(b) - np.floor(a) - 1, 0).sum()
    assert tg.size == np.floor(u[-1]) - np.ceil(u[0]) + 1 - dropped
    assert np.all(np.abs(np.diff(tg) * 1000.0 - np.rint(np.diff(tg) * 1000.0)) < 1e-6)


def test_an_outage_is_left_out_and_its_ends_kept():
    t = np.array([0.0, 0.0015, 0.1005, 0.102])
    tg, xg = resample(t, np.array([[0.0, 1.5, 100.5, 102.0]]), 1000.0, 0.02)
    assert np.round(tg * 1000.0, 9).tolist() == [0.0, 1.0, 101.0, 102.0]
    assert np.round(xg[0], 9).tolist() == [0.0, 1.0, 101.0, 102.0]
    # an interval of exactly the bound is bridged
    tg, _ = resample(np.array([0.0, 0.02]), np.zeros((1, 2)), 1000.0, 0.02)
    assert tg.size == 21


def test_a_linear_relation_between_the_readings_holds_at_every_grid_point():
    # as the linear spring's: tau = c1 theta_m - k theta_l holds where the samples hold it
    t, x = _irregular(seed=3)
    tau = 54.6 * x[0] - 5730.0 * x[1]
    _, xg = resample(t, np.vstack([x, tau]), 1000.0, 0.02)
    assert np.allclose(xg[2], 54.6 * xg[0] - 5730.0 * xg[1], rtol=0.0, atol=1e-9)


@pytest.mark.parametrize("seed", [0, 1])
def test_chunks_of_any_size_give_what_one_pass_gives(seed):
    t, x = _irregular(seed=seed)
    whole = resample(t, x, 1000.0, 0.02)
    rng = np.random.default_rng(seed)
    cuts = np.sort(rng.choice(np.arange(1, t.size), size=40, replace=False))
    r = Resampler(1000.0, 0.02)
    parts = [r.process(t[a:b], x[:, a:b]) for a, b in zip([0, *cuts], [*cuts, t.size])]
    parts.append(r.process(t[:0], x[:, :0]))  # an empty chunk gives nothing
    assert np.array_equal(np.concatenate([p[0] for p in parts]), whole[0])
    assert np.array_equal(np.concatenate([p[1] for p in parts], axis=1), whole[1])


def test_an_invalid_reading_spoils_only_the_points_that_interpolate_it():
    t = np.array([0.0, 0.0025, 0.005, 0.0075])
    x = np.array([[0.0, np.nan, 5.0, 7.5]])
    tg, xg = resample(t, x, 1000.0, 0.02)
    assert np.round(tg * 1000.0, 9).tolist() == [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]
    assert np.isnan(xg[0, 1:5]).all()  # the points between 0 and 5 ms
    assert xg[0, 0] == 0.0 and xg[0, 5] == 5.0 and np.allclose(xg[0, 6:], [6.0, 7.0])


@pytest.mark.parametrize("args, match", [
    ((0.0, 0.02), "rate_hz must be > 0 Hz, got 0.0"),
    ((float("nan"), 0.02), "rate_hz must be > 0 Hz"),
    ((1000.0, -1.0), r"max_interval_s must be >= 0 s, got -1.0"),
])
def test_bad_settings_are_refused(args, match):
    with pytest.raises(ValueError, match=match):
        Resampler(*args)


def test_bad_stamps_are_refused():
    r = Resampler(1000.0, 0.02)
    with pytest.raises(ValueError, match=r"stamps must increase: 0.001 s follows 0.002 s"):
        r.process([0.0, 0.002, 0.001], np.zeros((1, 3)))
    with pytest.raises(ValueError, match="stamps must be finite"):
        Resampler(1000.0, 0.02).process([0.0, np.inf], np.zeros((1, 2)))
    with pytest.raises(ValueError, match="x has 2 samples per signal, t 3 stamps"):
        Resampler(1000.0, 0.02).process([0.0, 1.0, 2.0], np.zeros((1, 2)))
    r = Resampler(1000.0, 0.02)
    r.process([0.0, 0.001], np.zeros((1, 2)))
    with pytest.raises(ValueError, match="stamps must increase"):  # across chunks too
        r.process([0.001], np.zeros((1, 1)))


@pytest.mark.parametrize("fs, jitter, loss", [
    (1000.0, 0.0, 0.0), (1000.0, 0.45, 0.1), (980.0, 0.2, 0.1), (1020.0, 0.45, 0.0)])
def test_a_driver_on_a_grid_is_not_taken_for_irregular(fs, jitter, loss):
    rng = np.random.default_rng(4)
    k = np.arange(20000)
    t = 1000.0 + (k + rng.uniform(-jitter, jitter, k.size)) / fs
    t = t[rng.random(k.size) >= loss]
    timing = judge_timing(t, 1000.0, 0.02)
    assert not timing.irregular, timing.describe()
    if jitter == 0.0 and loss == 0.0:  # told from the intervals alone, without the clock
        assert np.isnan(timing.missing_share)
        assert timing.describe() == "intervals of one 1000 Hz period, but for a few"
    else:
        assert timing.missing_share == pytest.approx(loss, abs=0.03)


def test_a_clean_grid_at_another_rate_is_not_taken_for_the_monitors():
    # 1,300 Hz stamps for a 1 kHz monitor: outside the clock's band, so resampled
    t = 1000.0 + np.arange(13000) / 1300.0
    assert judge_timing(t, 1000.0, 0.02).irregular
    assert not judge_timing(t, 1300.0, 0.02).irregular


@pytest.mark.parametrize("nominal_hz", [1000.0, 550.0, 500.0, 250.0])
def test_an_irregular_logger_fits_no_grid(nominal_hz):
    t = 1000.0 + irregular_stamps(30.0, np.random.default_rng(5))
    timing = judge_timing(t, nominal_hz, 0.02)
    assert timing.irregular, timing.describe()
    assert "grid's samples missing" in timing.describe()


def test_the_simulated_logger_has_the_intervals_asked_for():
    t = irregular_stamps(600.0, np.random.default_rng(6))
    dt = np.diff(t)
    ordinary = dt[dt < 0.1]
    assert 1.0 / ordinary.mean() == pytest.approx(550.0, rel=0.01)
    assert ordinary.min() >= 0.7e-3 and ordinary.max() <= 16e-3
    assert np.mean(ordinary > 2e-3) == pytest.approx(0.07, abs=0.01)
    assert 15 <= np.count_nonzero(dt > 0.1) <= 50  # 30 pauses expected
    assert t[0] == 0.0 and t[-1] < 600.0
    with pytest.raises(ValueError, match="cannot average 1 / 5000.0 Hz"):
        irregular_stamps(1.0, np.random.default_rng(0), mean_rate_hz=5000.0)


def test_a_long_outage_costs_nothing_and_epoch_stamps_stay_on_their_grid():
    # A pause of 54 years at 1 kHz would be 1.7e12 grid points were they made and dropped.
    t = np.array([0.0, 0.001, 1.7e9, 1.7e9 + 0.001])
    tg, xg = resample(t, np.array([[1.0, 2.0, 3.0, 4.0]]), 1000.0, 0.02)
    assert xg[0].tolist() == [1.0, 2.0, 3.0, 4.0] and tg.size == 4
    # Stamps from integer nanoseconds at 1.7e9 s, exactly on the 1 kHz grid: float64 holds
    # them to 2.4e-4 periods, and each is still taken for the sample on its grid point.
    ns = 1_700_000_000_003_000_000 + np.arange(7) * 1_000_000
    t = ns / 1e9
    x = np.array([[0.0, 1.0, 2.0, np.nan, 4.0, 5.0, 6.0]])
    tg, xg = resample(t, x, 1000.0, 0.02)
    assert tg.size == 7
    np.testing.assert_array_equal(xg, x)  # the invalid reading spoils no neighbour
