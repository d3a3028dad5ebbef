"""
Sequential evaluation of a residual: a two-sided CUSUM on the whitened, normalised residual.

The paper's evaluation (:mod:`.evaluation`) low-passes the residual and compares it with a
threshold: a bias under the threshold is never seen, and one just over it waits for the
low-pass. The CUSUM (Page's test) sums the evidence of a shift of the mean instead; for
independent samples it detects a shift fastest among the tests with a given mean time between
false alarms (``docs/method.md``, Sequential evaluation). Per sample ``k``:

1. whitening, ``w_k = r_k - a_1 r_(k-1) - ... - a_p r_(k-p)`` (``cusum.whitening.<c>``, an
   autoregressive model of the healthy residual that ``calibrate`` fits): the residuals are
   coloured by the constraints' filters and the plant's modes, and the CUSUM's false-alarm rate
   counts on independent samples. A constant shift ``b`` of ``r`` shifts ``w`` by
   ``b (1 - a_1 - ... - a_p)``;
2. normalisation, ``z_k = (w_k - mean) / sigma`` (``cusum.mean.<c>``, ``cusum.sigma.<c>``);
3. ``g+_k = min(cap, max(0, g+_(k-1) + z_k - k_k))``, ``g-_k = min(cap, max(0, g-_(k-1) -
   z_k - k_k))``: the statistic is ``max(g+, g-)``, compared with ``h``
   (``cusum.threshold.<c>``). The allowance ``k_k = drift + (1 - sum a) gain LPF{|x|}_k /
   sigma`` grows with the constraint's excitation ``x`` as a scaled threshold does
   (``threshold_gain.<c>``, :mod:`.evaluation`): a relative error ``d`` of a gain-like
   parameter leaves ``d x`` in the residual, ``(1 - sum a) d x`` after whitening when ``x`` is
   slow, which ``gain >= |d|`` keeps out of the sums.

The cap, ``2 h``, bounds how long the statistic stays over ``h`` once a shift is gone (about
``h / drift`` samples), so that a fault that cleared can be reset; it changes nothing below
``h``, where the decisions are. At the start and after every restart the whitening's history
is the first residual (a steady state, as the filters start in) and the statistic is held at 0
for ``hold_samples``, the residual generator's settling, so that a start transient is not summed.

A chunk of samples is processed with the closed form of the reflected sum (``g_k = s_k -
min(-g_0, min_(j<=k) s_j)`` with ``s`` the running sum of the increments), sample by sample only
where the cap is reached; :meth:`CusumEvaluator.step` is the scalar recursion. Both carry one
state, so any chunking gives the same statistic to rounding.
"""
from __future__ import annotations

import numpy as np

from .evaluation import ResidualEvaluator
from .filters import SosFilter
from .params import CusumParams

__all__ = ["BesideEvaluator", "CAP", "CusumEvaluator", "reflected_sum"]

CAP = 2.0
"""The statistic's cap, in units of the threshold ``h``."""

_BLOCK = 4096
"""Samples the closed form takes at once (its sums stay accurate, its passes short)."""


def reflected_sum(x: np.ndarray, g: float, cap: float) -> tuple:
    """
    ``g_k = min(cap, max(0, g_(k-1) + x_k))`` for each sample, from ``g_(-1) = g``.

    Parameters
    ----------
    x : ndarray, shape (n,)
        Increments.
    g : float
        The statistic before the first sample, in ``[0, cap]``.
    cap : float
        Upper bound, > 0.

    Returns
    -------
    out : ndarray, shape (n,)
    g : float
        The last value (``g`` when ``n`` is 0).

    Examples
    --------
    >>> import numpy as np
    >>> out, last = reflected_sum(np.array([1.0, -3.0, 2.0, 5.0, -1.0]), 0.5, 4.0)
    >>> out.tolist(), last
    ([1.5, 0.0, 2.0, 4.0, 3.0], 3.0)

    """
    n = x.size
    out = np.empty(n)
    i = 0
    while i < n:
        j = min(n, i + _BLOCK)
        s = np.cumsum(x[i:j])
        gv = s - np.minimum(np.minimum.accumulate(s), -g)
        above = np.flatnonzero(gv > cap)
        if above.size == 0:
            out[i:j] = gv
            g = float(gv[-1])
            i = j
            continue
        m = i + int(above[0])
        out[i:m] = gv[:m - i]
        g = cap
        out[m] = cap
        i = m + 1
        # Sample by sample while the cap may act; the closed form holds again from 0.
        stop = min(n, i + _BLOCK)
        for v in x[i:stop].tolist():
            g = min(cap, max(0.0, g + v))
            out[i] = g
            i += 1
            if g == 0.0:
                break
    return out, g


class CusumEvaluator:
    """
    The two-sided CUSUM of one constraint's residual, with explicit state.

    It stands where a :class:`~.evaluation.ResidualEvaluator` does: :meth:`process` returns
    ``(e, limit)``, here the statistic [SDs] and ``h``.

    Parameters
    ----------
    params : CusumParams
    sample_rate_hz : float
        Nominal sample rate [Hz], for :attr:`settling_time_s`.
    hold_samples : int
        Samples after each restart during which the statistic is held at 0, >= 0.
    gain : float
        Growth of the allowance with the excitation [residual unit per excitation unit], >= 0.
    excitation_sos : ndarray, shape (n_sections, 6), optional
        The low-pass the excitation's magnitude passes through; without it (and with a
        ``gain``), :meth:`sums` is given the filtered excitation instead.

    """

    def __init__(self, params: CusumParams, sample_rate_hz: float, hold_samples: int = 0,
                 gain: float = 0.0, excitation_sos=None):
        self.params = params
        self.threshold = float(params.threshold)
        self.cap = CAP * self.threshold
        self._a = [float(v) for v in params.whitening]
        self._p = len(self._a)
        self._mean, self._sigma, self._drift = params.mean, params.sigma, params.drift
        self.gain = float(gain)
        # SDs of allowance per unit of the filtered excitation.
        self._slope = (1.0 - sum(self._a)) * self.gain / self._sigma
        self._excitation = SosFilter(excitation_sos) if self.gain > 0.0 and \
            excitation_sos is not None else None
        self.hold_samples = int(hold_samples)
        self.settling_time_s = self._p / sample_rate_hz
        # [samples since the restart (0: not started), g+, g-, r_(k-1) ... r_(k-p)]: one float
        # array, shared with the compiled step (kernel._cusum).
        self._st = np.zeros(3 + self._p)

    @property
    def statistics(self) -> tuple:
        """Return ``(g+, g-)`` after the last sample [SDs]."""
        return float(self._st[1]), float(self._st[2])

    def restart(self) -> None:
        """Forget the state; the next sample starts the whitening in steady state, g at 0."""
        self._st[0] = 0.0
        if self._excitation is not None:
            self._excitation.restart()

    def constants(self) -> np.ndarray:
        """
        Return what the compiled step needs.

        ``[p, mean, sigma, drift, cap, hold, slope, a ...]``, ``slope`` the allowance's growth
        [SDs per excitation unit].
        """
        return np.array([self._p, self._mean, self._sigma, self._drift, self.cap,
                         self.hold_samples, self._slope] + self._a, dtype=float)

    def process(self, r, x=0.0):
        """
        Return ``(e, limit)``: the statistic of residuals ``r`` and ``h``.

        ``r`` is an array of shape (n,) (``e`` then too) or a float; ``x``, the excitation the
        allowance grows with, is of the same form (read only when ``gain`` > 0).
        """
        a = self._excitation(abs(x)) if self._excitation is not None else 0.0
        return self.sums(r, a), self.threshold

    def sums(self, r, a=0.0):
        """
        Return the statistic of residuals ``r`` whose filtered excitation is ``a`` [SDs].

        ``a`` is ``LPF{|x|}`` (a float, or shaped as ``r``); the allowance is ``drift + slope
        a``. ``r`` is an array of shape (n,) or a float.
        """
        k = self._drift + self._slope * a if self.gain > 0.0 else self._drift
        if isinstance(r, float):
            return self.step(r, float(k))
        return self._chunk(np.asarray(r, dtype=float), k)

    def _chunk(self, r: np.ndarray, k) -> np.ndarray:
        st, p, n = self._st, self._p, r.size
        if n == 0:
            return np.zeros(0)
        count = float(st[0])
        started = count > 0.0
        hist = st[3:][::-1] if started else np.full(p, r[0])  # oldest first
        ext = np.concatenate([hist, r])
        w = r.copy()
        for i, a in enumerate(self._a, start=1):
            w -= a * ext[p - i:p - i + n]
        z = (w - self._mean) / self._sigma
        held = int(min(n, max(0.0, self.hold_samples - count)))
        gp, gn = (float(st[1]), float(st[2])) if started else (0.0, 0.0)
        if held:
            gp = gn = 0.0
        e = np.zeros(n)
        if held < n:
            k = k[held:] if isinstance(k, np.ndarray) else k
            up, gp = reflected_sum(z[held:] - k, gp, self.cap)
            down, gn = reflected_sum(-z[held:] - k, gn, self.cap)
            e[held:] = np.maximum(up, down)
        st[0] = count + n
        st[1], st[2] = gp, gn
        if p:
            st[3:] = ext[-p:][::-1]
        return e

    def step(self, r: float, k: float) -> float:
        """Return the statistic after one residual ``r`` with allowance ``k`` [SDs]."""
        st = self._st
        count = st[0]
        if count > 0.0:
            hist, gp, gn = st[3:].tolist(), st[1], st[2]
        else:
            hist, gp, gn = [r] * self._p, 0.0, 0.0
        w = r
        for a, v in zip(self._a, hist):
            w -= a * v
        z = (w - self._mean) / self._sigma
        count += 1.0
        if count <= self.hold_samples:
            gp = gn = 0.0
        else:
            cap = self.cap
            gp = min(cap, max(0.0, gp + (z - k)))
            gn = min(cap, max(0.0, gn + (-z - k)))
        st[0] = count
        st[1] = gp
        st[2] = gn
        if self._p:
            st[3:] = [r] + hist[:-1]
        return gp if gp > gn else gn


class BesideEvaluator:
    """
    The low-pass evaluation and the CUSUM side by side (``evaluation.<c>: both``).

    ``e = max(e_lp / limit_lp, g / h)`` against a limit of 1: a fault when either is over its
    own limit. The CUSUM's allowance takes the low-pass limit's filtered excitation.

    Parameters
    ----------
    lowpass : ResidualEvaluator
    cusum : CusumEvaluator
        Made without an excitation filter of its own.

    """

    threshold = 1.0
    """The limit of the ratio."""

    def __init__(self, lowpass: ResidualEvaluator, cusum: CusumEvaluator):
        self.lowpass, self.cusum = lowpass, cusum
        self.gain = lowpass.gain
        self.settling_time_s = max(lowpass.settling_time_s, cusum.settling_time_s)

    def restart(self) -> None:
        """Forget both states."""
        self.lowpass.restart()
        self.cusum.restart()

    def process(self, r, x=0.0):
        """Return ``(e, 1.0)``: the larger ratio to its limit, of residuals ``r`` at ``x``."""
        e, limit, a = self.lowpass.evaluate(r, x)
        g = self.cusum.sums(r, a)
        return np.maximum(e / limit, g / self.cusum.threshold), self.threshold
