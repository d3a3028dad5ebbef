"""
The sample grid behind jittered stamps: which stamps have samples missing between them.

A driver samples its sensors on a regular grid (a bus cycle, a timer) but stamps the messages
from a software loop, so a stamp is the grid time of its sample plus jitter, and the grid's
period is off nominal by the driver's clock error (a "1 kHz" driver at 980 Hz). Comparing
consecutive stamps with the nominal period cannot tell jitter from loss once the jitter passes
a quarter period: stamps 1.6 periods apart may be two neighbours or one lost sample.

:class:`SampleClock` recovers the grid instead. In units of the nominal period it tracks the
grid time ``tau`` of the latest sample and the period ``b`` with a two-state Kalman filter
(stamp = grid time + white jitter, uniform within :data:`JITTER_LIMIT`; the period a slow random
walk). A stamp ``u`` estimated periods after the last sample is ``d`` samples on, with ``d - 1``
missing, for the smallest ``d`` that the jitter and the filter's own uncertainty allow
(``|u - d| <= JITTER_LIMIT + 3 sigma``); while the grid is uncertain (the first second) that
is the cautious choice, so that a sample is never taken for lost when it was not. Once the
phase is known well enough to tell every lost sample from jitter (``JITTER_LIMIT + 3 sigma <
0.5``: the clock is *locked*), the clock runs the filter's steady gains as a fixed-gain
(alpha-beta) filter, vectorised with :func:`scipy.signal.lfilter` between gaps; one pass and
chunks of any size give the same steps, and the same estimates up to rounding.

The estimated period also tells the derivative filters how long a sample really is
(``docs/method.md``, Timing).
"""
from __future__ import annotations

import functools
import math

import numpy as np
from scipy import linalg, signal

__all__ = ["JITTER_LIMIT", "MAX_RATE_OFFSET", "SampleClock", "estimate_rate_hz",
           "place_on_grid"]

JITTER_LIMIT = 0.45
"""Largest stamp jitter the clock is built for, as a fraction of the period (either way)."""

MAX_RATE_OFFSET = 0.1
"""The estimated rate is kept within this fraction of nominal: outside it, losses are losses."""

_PERIOD_PRIOR = 0.05
"""Prior standard deviation of the true period, as a fraction of nominal."""

_PERIOD_WALK = 1e-14
"""Variance a sample adds to the period [period²]: sets how fast the clock follows drift."""

_REACQUIRE_STEPS = 1000
"""After a gap of more periods than this the grid's phase is found afresh."""

_MIN_BLOCK = 64


@functools.lru_cache(maxsize=1)
def _schedule() -> tuple:
    """
    Kalman gains of the acquisition, and the steady gains after it.

    In units of the nominal period, with every step one sample. They depend on no data, so they
    are computed once.

    Returns
    -------
    alphas, betas : ndarray, shape (lock,)
        Gains for the ``n``-th sample after the first, until the clock locks.
    widths : ndarray, shape (lock,)
        ``JITTER_LIMIT + 3 sigma`` for those samples, ``sigma`` the predicted phase standard
        deviation; the clock locks at the first sample where the width falls below 0.5.
    steady : tuple of float
        ``(alpha, beta)`` of the steady-state filter (the discrete Riccati equation's solution).

    """
    r = JITTER_LIMIT ** 2 / 3.0  # variance of uniform jitter within the limit
    p00, p01, p11 = r, 0.0, _PERIOD_PRIOR ** 2
    alphas, betas, widths = [], [], []
    while True:
        # Predict one period on: tau += b, the period walks.
        p00, p01, p11 = p00 + 2.0 * p01 + p11, p01 + p11, p11 + _PERIOD_WALK
        width = JITTER_LIMIT + 3.0 * math.sqrt(p00)
        if width < 0.5:
            break
        s = p00 + r
        alpha, beta = p00 / s, p01 / s
        alphas.append(alpha)
        betas.append(beta)
        widths.append(width)
        p00, p01, p11 = (1.0 - alpha) * p00, (1.0 - alpha) * p01, p11 - beta * p01
    f = np.array([[1.0, 1.0], [0.0, 1.0]])
    p = linalg.solve_discrete_are(f.T, np.array([[1.0], [0.0]]),
                                  np.diag([0.0, _PERIOD_WALK]), np.array([[r]]))
    steady = (p[0, 0] / (p[0, 0] + r), p[1, 0] / (p[0, 0] + r))
    return np.array(alphas), np.array(betas), np.array(widths), steady


class SampleClock:
    """
    Recovers the sample grid from stamps; tells how many samples each stamp moves on.

    Parameters
    ----------
    nominal_rate_hz : float
        The rate the driver is meant to run at [Hz].

    Examples
    --------
    Stamps at a "1 kHz" driver that runs at 980 Hz, jittered by up to 45 % of a period, with
    samples 1000 to 1002 lost: only those three are found missing.

    >>> import numpy as np
    >>> rng = np.random.default_rng(1)
    >>> t = np.arange(6000) / 980.0 + rng.uniform(-0.45, 0.45, 6000) / 980.0
    >>> t = np.delete(t, [1000, 1001, 1002])
    >>> clock = SampleClock(1000.0)
    >>> steps, _ = clock.process(t)
    >>> int(steps[0]), np.flatnonzero(steps > 1).tolist(), int(steps[1000])
    (0, [1000], 4)
    >>> round(clock.rate_hz, 1)
    980.0

    """

    def __init__(self, nominal_rate_hz: float):
        self.nominal_rate_hz = float(nominal_rate_hz)
        alphas, betas, widths, (self._alpha, self._beta) = _schedule()
        # The Kalman gains run until the clock locks (every stamp's step then told apart from
        # jitter), the steady ones after.
        self._alphas, self._betas, self._widths = alphas.tolist(), betas.tolist(), widths.tolist()
        self._lock = len(self._alphas)
        self._b_low, self._b_high = 1.0 / (1.0 + MAX_RATE_OFFSET), 1.0 + MAX_RATE_OFFSET
        a, b = self._alpha, self._beta
        # The steady filter, x = (tau, b): x_k = F x_{k-1} + G y_k with
        # F = [[1 - a, 1 - a], [-b, 1 - b]] and G = (a, b), as two transfer functions.
        self._den = np.array([1.0, -(2.0 - a - b), 1.0 - a])
        self._num_tau = np.array([a, b - a, 0.0])
        self._num_b = np.array([b, -b, 0.0])
        self._block = _MIN_BLOCK
        self.restart()

    # The state is one float array, shared with the compiled step (:mod:`~.kernel`):
    # [samples since the acquisition began, last stamp [s], stamp of the first sample [s]
    # (y = (t - anchor) * fs), grid time of the latest sample [nominal periods], period
    # [nominal periods]].
    _n = property(lambda self: int(self._st[0]),
                  lambda self, v: self._st.__setitem__(0, v))
    _last_t = property(lambda self: float(self._st[1]),
                       lambda self, v: self._st.__setitem__(1, v))
    _anchor = property(lambda self: float(self._st[2]),
                       lambda self, v: self._st.__setitem__(2, v))
    _tau = property(lambda self: float(self._st[3]),
                    lambda self, v: self._st.__setitem__(3, v))
    _b = property(lambda self: float(self._st[4]),
                  lambda self, v: self._st.__setitem__(4, v))

    def constants(self) -> np.ndarray:
        """
        Return what the compiled step needs.

        ``[fs, alpha, beta, b_low, b_high]``, then the acquisition's gains ``alpha``,
        ``beta`` and widths, ``lock`` each.
        """
        return np.concatenate([[self.nominal_rate_hz, self._alpha, self._beta, self._b_low,
                                self._b_high], self._alphas, self._betas, self._widths])

    def restart(self) -> None:
        """Forget the grid: the next stamp starts a new acquisition at the nominal period."""
        if not hasattr(self, "_st"):
            self._st = np.zeros(5)
        self._st[:] = (0.0, -math.inf, 0.0, 0.0, 1.0)

    @property
    def period_ratio(self) -> float:
        """Return the estimated period over the nominal one (1.02 for a 1 kHz driver at 980 Hz)."""
        return self._b

    @property
    def rate_hz(self) -> float:
        """Return the estimated sample rate [Hz]."""
        return self.nominal_rate_hz / self._b

    @property
    def locked(self) -> bool:
        """Whether the grid is known well enough to tell every lost sample from jitter."""
        return self._n > self._lock

    def step(self, t: float) -> tuple[int, float]:
        """
        Place one stamp on the grid.

        Parameters
        ----------
        t : float
            Stamp [s], later than the previous one.

        Returns
        -------
        steps : int
            Samples on from the previous stamp: 1 for the next sample, ``1 + missing`` after
            missing ones, 0 for the first stamp since :meth:`restart` or since a stamp that
            was not later than the one before (which restarts the clock).
        period_ratio : float
            Estimated period over the nominal one, after this stamp.

        """
        st = self._st
        if t <= st[1]:
            self.restart()
        n, _, anchor, tau, b = st.tolist()
        n = int(n)
        st[1] = t
        if n == 0:
            st[0], st[2], st[3] = 1.0, t, 0.0
            return 0, b
        y = (t - anchor) * self.nominal_rate_hz
        u = (y - tau) / b
        if n > self._lock:
            # Locked: the jitter's band and the phase's uncertainty leave one step.
            alpha, beta = self._alpha, self._beta
            d = max(1, math.floor(u + 0.5))
        else:
            alpha, beta = self._alphas[n - 1], self._betas[n - 1]
            # The smallest step the jitter allows; the nearest when none does.
            d = max(1, min(math.floor(u + 0.5), math.ceil(u - self._widths[n - 1])))
        if d > _REACQUIRE_STEPS:  # the phase may have wandered: find it again
            st[3], st[0] = y, 1.0
            return d, b
        e = y - tau - d * b
        st[3] = tau + d * b + alpha * e
        b += beta * e / d
        st[4] = b = self._b_high if b > self._b_high else self._b_low if b < self._b_low else b
        st[0] = n + 1
        return d, b

    def process(self, t) -> tuple[np.ndarray, np.ndarray]:
        """
        Place a chunk of stamps on the grid: :meth:`step` for each, vectorised where it can be.

        Parameters
        ----------
        t : array_like, shape (n,)
            Stamps [s], increasing.

        Returns
        -------
        steps : ndarray of int64, shape (n,)
        period_ratio : ndarray, shape (n,)

        """
        t = np.asarray(t, dtype=float)
        n = t.size
        steps = np.empty(n, dtype=np.int64)
        ratio = np.empty(n)
        i = 0
        while i < n:
            if not self.locked:
                steps[i], ratio[i] = self.step(float(t[i]))
                i += 1
                continue
            stop = min(n, i + self._block)
            k = self._run_steady(t[i:stop], ratio[i:stop])
            steps[i:i + k] = 1
            i += k
            # Grow the block while runs are long, shrink it when gaps are frequent, so that
            # the work per gap stays bounded.
            self._block = max(_MIN_BLOCK, min(1 << 16, 2 * k))
            if i < stop:
                steps[i], ratio[i] = self.step(float(t[i]))
                i += 1
        return steps, ratio

    def _run_steady(self, t: np.ndarray, ratio_out: np.ndarray) -> int:
        """
        Run the steady filter over ``t`` while every stamp is the next sample.

        Writes the period ratios into ``ratio_out`` and returns how many stamps were taken;
        the state is left after the last of them.
        """
        y = (t - self._anchor) * self.nominal_rate_hz
        # The filter is linear and follows its own prediction, the line tau + b k, exactly:
        # filter only the stamps' departure from that line, from a zero state, and add the
        # line back. The departure is jitter-sized, so rounding stays that of a few periods
        # however long the run, where filtering y itself (grid times of millions of periods,
        # through poles at 1 - alpha) would lose digits.
        line = self._tau + self._b * np.arange(1, t.size + 1)
        departure = y - line
        tau = line + signal.lfilter(self._num_tau, self._den, departure)
        b = self._b + signal.lfilter(self._num_b, self._den, departure)
        u = (y - np.concatenate([[self._tau], tau[:-1]])) / np.concatenate([[self._b], b[:-1]])
        bad = (u >= 1.5) | (b < 1.0 / (1.0 + MAX_RATE_OFFSET)) | (b > 1.0 + MAX_RATE_OFFSET)
        bad |= np.diff(t, prepend=self._last_t) <= 0.0
        k = int(np.argmax(bad)) if bad.any() else t.size
        if k:
            self._tau, self._b = float(tau[k - 1]), float(b[k - 1])
            self._last_t = float(t[k - 1])
            ratio_out[:k] = b[:k]
            self._n += k
        return k


def place_on_grid(t, nominal_rate_hz: float) -> tuple[np.ndarray, float]:
    """
    Place stamps ``t`` (shape (n,), [s]) on their grid with a fresh clock.

    Returns
    -------
    steps : ndarray of int64, shape (n,)
        As :meth:`SampleClock.process` gives them.
    rate_hz : float
        The clock's rate estimate after the last stamp, or ``nominal_rate_hz`` for stamps too
        few for the clock to lock (their rate is not known better than the nominal one).

    """
    clock = SampleClock(nominal_rate_hz)
    steps, _ = clock.process(t)
    return steps, clock.rate_hz if clock.locked else float(nominal_rate_hz)


def estimate_rate_hz(t, nominal_rate_hz: float) -> float:
    """Return the sample rate [Hz] that stamps ``t`` were taken at (see :func:`place_on_grid`)."""
    return place_on_grid(t, nominal_rate_hz)[1]
