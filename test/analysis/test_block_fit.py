"""Least squares over blocks: the whole-matrix answers, by definition, in any blocks."""
import math

import numpy as np
import pytest

from sea_diagnostics.analysis.block_fit import (Autocorrelation, LongRunCovariance, RowQR,
                                                correlation_lag, fit_blocks)


def _newey_west(u, lag):
    """``G(0) + sum_l (1 - l/(lag+1)) (G(l) + G(l)^T)``, ``G(l) = sum_t u_{t+l} u_t^T``."""
    s = u.T @ u
    for k in range(1, lag + 1):
        g = u[k:].T @ u[:-k]
        s += (1.0 - k / (lag + 1.0)) * (g + g.T)
    return s


def _data(seed, n=3000, p=3):
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(n, p)) * [1.0, 30.0, 0.01][:p]  # scales apart: the scaling matters
    noise = np.convolve(rng.normal(size=n + 20), np.ones(20) / 20, "valid")[:n]  # correlated
    y = a @ np.array([2.0, -0.5, 40.0][:p]) + noise
    return a, y


def _chunks(x, sizes):
    out, at = [], 0
    for s in sizes:
        out.append(x[at:at + s])
        at += s
    return out + [x[at:]]


@pytest.mark.parametrize("sizes", [[], [1, 1, 1, 5], [700, 1, 999], [64] * 40])
def test_the_pieces_equal_their_definitions_in_any_blocks(sizes):
    a, y = _data(1)
    # the fit: the whole matrix's least squares on unit-RMS columns
    qr = RowQR(3)
    for ab, yb in zip(_chunks(a, sizes), _chunks(y, sizes)):
        qr.add(ab, yb)
    coef_s, scale, r_s, rss = qr.solve()
    np.testing.assert_allclose(scale, np.sqrt(np.mean(a * a, axis=0)), rtol=1e-12)
    want = np.linalg.lstsq(a / scale, y, rcond=None)[0]
    np.testing.assert_allclose(coef_s, want, rtol=1e-10)
    assert rss == pytest.approx(float(np.sum((y - (a / scale) @ want) ** 2)), rel=1e-9)
    np.testing.assert_allclose(r_s.T @ r_s, (a / scale).T @ (a / scale), rtol=1e-10)
    # the autocorrelation of the mean-removed sequence, pair by pair
    e = y - (a / scale) @ want
    acf = Autocorrelation(50)
    for eb in _chunks(e, sizes):
        acf.add(eb)
    c = e - e.mean()
    direct = np.array([np.dot(c[:c.size - k], c[k:]) for k in range(51)])
    np.testing.assert_allclose(acf.result(), direct, rtol=1e-9, atol=1e-9 * direct[0])
    # the long-run covariance, lag by lag
    u = (a / scale) * e[:, None]
    lrc = LongRunCovariance(37, 3)
    for ub in _chunks(u, sizes):
        lrc.add(ub)
    np.testing.assert_allclose(lrc.result(), _newey_west(u, 37), rtol=1e-9)


def test_the_fit_over_blocks_is_the_fit_of_the_whole():
    a, y = _data(2)
    parts = [(a[k:k + 512], y[k:k + 512]) for k in range(0, y.size, 512)]
    coef, cov, rss, n, lag = fit_blocks(lambda: iter(parts), 3)
    one = fit_blocks(lambda: iter([(a, y)]), 3)
    np.testing.assert_allclose(coef, one[0], rtol=1e-10)
    np.testing.assert_allclose(cov, one[1], rtol=1e-8)
    assert (n, lag) == (3000, one[4]) and rss == pytest.approx(one[2], rel=1e-10)
    # the lag: twice where the mean-removed residual's correlation first falls below 0.05
    scale = np.sqrt(np.mean(a * a, axis=0))
    e = y - (a / scale) @ (coef * scale)
    c = e - e.mean()
    r = np.array([np.dot(c[:c.size - k], c[k:]) for k in range(200)]) / np.dot(c, c)
    assert lag == 2 * int(np.flatnonzero(r < 0.05)[0]) and 20 <= lag <= 60
    inv = np.linalg.inv((a / scale).T @ (a / scale))
    want = inv @ _newey_west((a / scale) * e[:, None], lag) @ inv / np.outer(scale, scale)
    np.testing.assert_allclose(cov, want, rtol=1e-8)
    np.testing.assert_allclose(coef, [2.0, -0.5, 40.0], rtol=0.01)


def test_rank_deficient_columns_give_infinite_intervals_and_the_least_norm_fit():
    a, y = _data(3, p=2)
    a = np.column_stack([a, 2.0 * a[:, 0], np.zeros(y.size)])  # repeated and all-zero
    coef, cov, rss, n, lag = fit_blocks(lambda: iter([(a[:1000], y[:1000]),
                                                      (a[1000:], y[1000:])]), 4)
    assert np.isinf(cov).all() and lag == 0 and n == 3000
    scale = np.sqrt(np.mean(a * a, axis=0))
    scale[scale == 0.0] = 1.0
    want = np.linalg.lstsq(a / scale, y, rcond=None)[0] / scale
    np.testing.assert_allclose(coef, want, rtol=1e-9, atol=1e-12)
    assert rss == pytest.approx(float(np.sum((y - a @ want) ** 2)), rel=1e-9)


def test_the_lag_rules_and_short_sequences():
    assert correlation_lag(np.array([0.0, 0.0]), 10) == 1  # no variance
    assert correlation_lag(np.array([1.0, 0.5, 0.01, 0.0]), 10) == 4
    assert correlation_lag(np.array([1.0, 0.9, 0.8, 0.7]), 10) == 10  # no crossing: the limit
    assert correlation_lag(np.array([1.0, 0.9, 0.8, 0.01]), 2) == 2  # the limit
    acf = Autocorrelation(5)
    acf.add(np.array([1.0, 3.0]))
    np.testing.assert_allclose(acf.result(), [2.0, -1.0])  # lags up to n - 1
    assert Autocorrelation(3).result().tolist() == [0.0]
    # a lag longer than the scores: every window past the end holds them all
    u = np.arange(6.0).reshape(3, 2)
    lrc = LongRunCovariance(5, 2)
    lrc.add(u)
    np.testing.assert_allclose(lrc.result(), _newey_west(u, 5) * 1.0, rtol=1e-12)
    assert not LongRunCovariance(2, 2).result().any()
    assert math.isfinite(fit_blocks(lambda: iter([(u, np.ones(3))]), 2)[2])


def test_nearly_collinear_columns_are_cut_off_as_the_whole_matrix_would_be():
    rng = np.random.default_rng(4)
    n = 100_000
    a = rng.normal(size=n)
    cols = np.column_stack([a, a + 1e-12 * rng.normal(size=n)])
    y = a + 0.1 * rng.normal(size=n)
    coef, cov, _, _, _ = fit_blocks(lambda: iter([(cols[:n // 2], y[:n // 2]),
                                                  (cols[n // 2:], y[n // 2:])]), 2)
    scale = np.sqrt(np.mean(cols * cols, axis=0))
    want = np.linalg.lstsq(cols / scale, y, rcond=None)[0] / scale
    np.testing.assert_allclose(coef, want, rtol=1e-6)
    assert np.abs(coef).max() < 1.0 and np.isinf(cov).all()
