"""
Least squares with Newey-West intervals over data given block by block, in bounded memory.

``y ~ A c`` over n rows, given as consecutive blocks of rows, without ever holding the n rows
(an hour at 1 kHz is 3.6 million). Three passes over the blocks:

1. **The fit.** The triangular factor ``R`` of ``[A y]`` is updated block by block (the QR of
   ``R`` stacked on the block's rows), which gives the coefficients, the residual sum of
   squares and ``A^T A`` with the accuracy of a QR of the whole matrix. The columns are scaled
   to unit RMS first (from ``R``'s column norms, which are the columns' norms), as
   :func:`numpy.linalg.lstsq` on the scaled matrix would be given them.
2. **The residual's correlation.** The autocorrelation of the mean-removed residual, lags 0 to
   at most :data:`MAX_LAG`, carrying the last ``MAX_LAG`` residuals from block to block; the
   Newey-West lag is twice the lag where it first falls below 0.05.
3. **The long-run covariance.** With the Bartlett weights, Newey-West's
   ``S = sum_{|l| <= L} (1 - |l|/(L+1)) G(l)``, ``G(l) = sum_t u_{t+l} u_t^T``, equals
   ``(1/(L+1)) sum_t w_t w_t^T`` with ``w_t = u_{t-L} + ... + u_t`` the moving sums of the
   scores ``u = A e`` (the rows outside zero), exactly: one matrix product per block.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["Autocorrelation", "LongRunCovariance", "MAX_LAG", "RowQR", "correlation_lag",
           "fit_blocks"]

MAX_LAG = 1 << 14
"""The longest Newey-West lag [samples] (16 s at 1 kHz): the residual's correlation is
followed no further."""


class RowQR:
    """
    The triangular factor of ``[A y]``, shape (p + 1, p + 1), updated block by block.

    Parameters
    ----------
    p : int
        Columns of ``A``, >= 0.

    """

    def __init__(self, p: int):
        self.p = p
        self.n = 0
        self.r = np.zeros((0, p + 1))

    def add(self, a: np.ndarray, y: np.ndarray) -> None:
        """Take rows ``a`` (shape (k, p)) of ``A`` and ``y`` (shape (k,))."""
        if not y.size:
            return
        stacked = np.vstack([self.r, np.column_stack([a, y])])
        self.r = np.linalg.qr(stacked, mode="r")
        self.n += y.size

    def merge(self, other: "RowQR") -> None:
        """Take the rows ``other`` took (same columns)."""
        if other.n:
            self.r = np.linalg.qr(np.vstack([self.r, other.r]), mode="r")
            self.n += other.n

    def subset(self, columns) -> "RowQR":
        """Return the factor of ``[A[:, columns] y]``: the same rows, fewer columns."""
        out = RowQR(len(columns))
        if self.r.shape[0]:
            out.r = np.linalg.qr(self.r[:, [*columns, self.p]], mode="r")
        out.n = self.n
        return out

    def rss_of(self, coef: np.ndarray) -> float:
        """Return the residual sum of squares of ``y - A coef`` over the rows taken."""
        u = self.r @ np.concatenate([-np.asarray(coef, dtype=float), [1.0]])
        return float(np.dot(u, u))

    def solve(self) -> tuple:
        """
        Return ``(coef_s, scale, r_s, rss)`` of the scaled problem.

        ``scale`` (p,) is each column's RMS (1 for an all-zero column), ``coef_s`` the least
        squares coefficients of the scaled columns (the minimum-norm ones when they are
        rank deficient, as :func:`numpy.linalg.lstsq`), ``r_s`` (p, p) the scaled columns'
        triangular factor, ``rss`` the residual sum of squares.
        """
        p = self.p
        r = np.zeros((p + 1, p + 1))
        r[:self.r.shape[0]] = self.r  # fewer rows than columns: the rest are zero
        scale = np.linalg.norm(r[:, :p], axis=0) / math.sqrt(max(self.n, 1))
        scale[scale == 0.0] = 1.0  # an all-zero column: rank deficient, caught by the caller
        r_s = r[:p, :p] / scale
        # singular values cut off as lstsq of the whole matrix would (n rows, not p)
        rcond = np.finfo(float).eps * max(self.n, p)
        coef_s = np.linalg.lstsq(r_s, r[:p, p], rcond=rcond)[0] if p else np.empty(0)
        # the residual of the solution: what R leaves of y, less what the coefficients miss
        rss = float(r[p, p] ** 2 + np.sum((r[:p, p] - r_s @ coef_s) ** 2))
        return coef_s, scale, r_s, rss


class Autocorrelation:
    """
    Autocorrelation sums of a sequence given block by block, lags 0 to ``max_lag``.

    :meth:`result` gives ``sum_t (x_t - m)(x_{t+l} - m)`` over the pairs within the
    sequence, ``m`` its mean: what the FFT of the whole mean-removed sequence, zero-padded,
    gives.

    Parameters
    ----------
    max_lag : int
        The longest lag [samples], >= 0.

    """

    def __init__(self, max_lag: int):
        self.max_lag = max_lag
        self.n = 0
        self.total = 0.0
        self.sums = np.zeros(max_lag + 1)  # sum_t x_t x_{t+l}
        self.head = np.empty(0)  # the first max_lag samples
        self.tail = np.empty(0)  # the last max_lag samples

    def add(self, x: np.ndarray) -> None:
        """Take the next block, shape (k,)."""
        x = np.asarray(x, dtype=float)
        if not x.size:
            return
        z = np.concatenate([self.tail, x])  # the carried samples, then the block
        c = self.tail.size
        lags = min(self.max_lag, z.size - 1)
        # sum over the block's samples j of x_j z_{c + j - l}: a correlation, by FFT
        nfft = 1 << int(math.ceil(math.log2(z.size + lags + 1)))  # no wrap within the lags
        corr = np.fft.irfft(np.fft.rfft(np.concatenate([np.zeros(c), x]), nfft)
                            * np.conj(np.fft.rfft(z, nfft)), nfft)
        self.sums[:lags + 1] += corr[:lags + 1]
        self.n += x.size
        self.total += float(np.sum(x))
        if self.head.size < self.max_lag:
            self.head = np.concatenate([self.head, x[:self.max_lag - self.head.size]])
        self.tail = z[-self.max_lag:] if self.max_lag else np.empty(0)

    def result(self) -> np.ndarray:
        """Return the mean-removed sums, lags 0 to ``min(max_lag, n - 1)``."""
        n = self.n
        if not n:
            return np.zeros(1)
        lags = np.arange(min(self.max_lag, n - 1) + 1)
        m = self.total / n
        # sum_{t < n-l} x_t = total - (the last l); sum_{t >= l} x_t = total - (the first l)
        first = np.concatenate([[0.0], np.cumsum(self.head)])[lags]
        last = np.concatenate([[0.0], np.cumsum(self.tail[::-1])])[lags]
        return (self.sums[lags] - m * (2.0 * self.total - first - last)
                + (n - lags) * m * m)


def correlation_lag(acf: np.ndarray, limit: int) -> int:
    """
    Return twice the lag where the autocorrelation ``acf`` first falls below 0.05.

    At least 1, at most ``limit``: the Newey-West lag [samples]. ``acf`` holds lags 0 to at
    least ``limit`` (or all there are).
    """
    if acf[0] <= 0.0:
        return 1
    below = np.flatnonzero(acf[:limit + 1] / acf[0] < 0.05)
    return int(min(limit, max(1, 2 * below[0]) if below.size else limit))


class LongRunCovariance:
    """
    Newey-West's long-run covariance of scores given block by block (module notes).

    Parameters
    ----------
    lag : int
        The Bartlett window's lag L [samples], >= 0.
    p : int
        Scores per row.

    """

    def __init__(self, lag: int, p: int):
        self.lag = lag
        self.s = np.zeros((p, p))
        self.carry = np.zeros((0, p))  # the last L scores

    def add(self, u: np.ndarray) -> None:
        """Take the next block of scores, shape (k, p)."""
        if not u.shape[0]:
            return
        z = np.vstack([self.carry, u])
        c = self.carry.shape[0]
        cs = np.vstack([np.zeros((1, z.shape[1])), np.cumsum(z, axis=0)])
        rows = np.arange(c, z.shape[0])  # the block's rows in z
        w = cs[rows + 1] - cs[np.maximum(rows - self.lag, 0)]
        self.s += w.T @ w
        self.carry = z[max(z.shape[0] - self.lag, 0):] if self.lag else z[:0]

    def result(self) -> np.ndarray:
        """Return ``S``, shape (p, p): the windows past the last row too."""
        tail = self.carry
        if not tail.shape[0]:
            return self.s / (self.lag + 1.0)
        # w_t for the L stamps past the last row sums the last scores: the suffix sums of
        # the carried ones (the whole carry for the first L - c + 1, when it holds c < L)
        w = np.cumsum(tail[::-1], axis=0)[::-1]
        extra = self.lag - tail.shape[0]
        return (self.s + w.T @ w + extra * np.outer(w[0], w[0])) / (self.lag + 1.0)


def fit_blocks(blocks, p: int, limit=None) -> tuple:
    """
    Least squares ``y ~ A c`` with Newey-West covariance over blocks (module notes).

    Parameters
    ----------
    blocks : callable
        ``blocks()`` returns a fresh iterator over the rows in blocks ``(a, y)``, ``a`` shape
        (k, p), ``y`` shape (k,); it is called three times and must give the same rows.
    p : int
        Columns of ``A``.
    limit : int, optional
        The longest lag; default a quarter of the rows; at most :data:`MAX_LAG`.

    Returns
    -------
    coef : ndarray, shape (p,)
    cov : ndarray, shape (p, p)
        Covariance of the coefficients; infinite when the columns are rank deficient.
    rss : float
        Residual sum of squares.
    n : int
        Rows.
    lag : int
        The Newey-West lag (0 when rank deficient).

    """
    qr = RowQR(p)
    for a, y in blocks():
        qr.add(a, y)
    coef_s, scale, r_s, rss = qr.solve()
    n = qr.n
    gram = r_s.T @ r_s
    if np.linalg.matrix_rank(gram) < p:
        return coef_s / scale, np.full((p, p), np.inf), rss, n, 0
    limit = min(max(1, n // 4) if limit is None else limit, MAX_LAG)
    acf = Autocorrelation(limit)
    for a, y in blocks():
        acf.add(y - (a / scale) @ coef_s)
    lag = correlation_lag(acf.result(), limit)
    lrc = LongRunCovariance(lag, p)
    for a, y in blocks():
        a_s = a / scale
        lrc.add(a_s * (y - a_s @ coef_s)[:, None])
    inv = np.linalg.inv(gram)
    cov_s = inv @ lrc.result() @ inv
    return coef_s / scale, cov_s / np.outer(scale, scale), rss, n, lag
