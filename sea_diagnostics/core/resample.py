"""
Irregularly sampled readings put on a regular grid, without inventing samples across outages.

A microcontroller logging over a serial or CAN bus samples when its loop gets round to it:
about 550 Hz on average, intervals from under a millisecond to tens, and the odd pause of
hundreds. Such stamps fit no grid: at any nominal rate the :class:`~.clock.SampleClock` finds
a large share of the grid's samples missing, or a rate outside the band it keeps to, and the
monitor's filters, which are discretised for one sample period, would take most samples for
gaps. Unlike a driver's jittered stamps, these stamps are the times the readings were taken.

Resampling was chosen over filters discretised afresh for each interval because every
consumer of a joint's samples (the low-pass and derivative filters, the CUSUM's whitening,
the frozen-reading runs, isolation, calibration's least squares) is built for one period;
one documented step in front of them keeps them exactly as tested. The method:

- The grid is ``k / rate_hz`` for integer ``k`` (absolute, so that a recording read in
  blocks gives the same grid).
- A grid point between two consecutive samples no more than ``max_interval_s`` apart is their
  linear interpolation (every signal at the same weight: the readings of a row share a
  stamp). A grid point on a sample (within 1e-6 period) is that sample.
- Grid points inside a longer interval are left out: the outage stays a gap, which the
  monitor bridges or restarts after by its own rule (``max_bridged_gap_s``, the same bound
  used here by default). Nothing is extrapolated past the first or last sample.
- A non-finite reading makes the grid points that interpolate it non-finite (an invalid
  reading), but not a grid point on its neighbour.

Linear interpolation is a low-pass: over an interval ``h`` it attenuates a sine of frequency
``f`` by at most about ``(pi f h)^2 / 2`` (0.5 % at 2 Hz over 16 ms); a constraint that is
linear in the readings (the linear spring, eq. (3)) holds exactly at every interpolated point.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .clock import MAX_RATE_OFFSET, place_on_grid

__all__ = ["IRREGULAR_MISSING_SHARE", "RESAMPLE_MODES", "Resampler", "Timing", "judge_timing",
           "resample"]

RESAMPLE_MODES = ("auto", "on", "off")
"""When a recording is resampled: when its stamps fit no grid (:func:`judge_timing`), always,
never."""

IRREGULAR_MISSING_SHARE = 0.25
"""Share of the grid's samples missing (within bridgeable gaps) above which stamps are
taken as irregular: a driver on a grid loses far fewer, or its recording is of no use."""

_ON_GRID = 1e-6
"""A stamp within this many periods of a grid point is on it."""

_NEAR, _FEW = 0.05, 0.01
"""Stamps whose intervals are all but a share ``_FEW`` within ``_NEAR`` of one period are on
the grid, as the clock would find them (rate within 5 %, under a quarter missing)."""


class Resampler:
    """
    Readings at irregular stamps, on the grid ``k / rate_hz``; chunks of any size.

    Parameters
    ----------
    rate_hz : float
        The grid's rate [Hz], > 0.
    max_interval_s : float
        Longest interval between two samples that is interpolated across [s], >= 0.

    Examples
    --------
    Samples at 0, 2.5 and 3 ms, and then after a 10 ms pause, onto a 1 kHz grid with
    intervals up to 5 ms interpolated:

    >>> import numpy as np
    >>> r = Resampler(1000.0, 0.005)
    >>> t, x = r.process(np.array([0.0, 0.0025, 0.003, 0.013]),
    ...                  np.array([[0.0, 2.5, 3.0, 13.0]]))
    >>> np.round(t * 1000, 6).tolist(), np.round(x, 6).tolist()
    ([0.0, 1.0, 2.0, 3.0, 13.0], [[0.0, 1.0, 2.0, 3.0, 13.0]])

    """

    def __init__(self, rate_hz: float, max_interval_s: float):
        if not (math.isfinite(rate_hz) and rate_hz > 0.0):
            raise ValueError(f"rate_hz must be > 0 Hz, got {rate_hz}")
        if not (math.isfinite(max_interval_s) and max_interval_s >= 0.0):
            raise ValueError(f"max_interval_s must be >= 0 s, got {max_interval_s}")
        self.rate_hz = float(rate_hz)
        self._max_periods = max_interval_s * self.rate_hz
        self._last = None  # (u, x) of the last sample seen, u in periods
        self._next_k = None  # first grid index not yet given

    def process(self, t, x) -> tuple[np.ndarray, np.ndarray]:
        """
        Resample the next chunk.

        Parameters
        ----------
        t : array_like, shape (n,)
            Stamps [s], increasing (a stamp not later than the one before is an error).
        x : array_like, shape (m, n)
            The readings of ``m`` signals at those stamps.

        Returns
        -------
        t_grid : ndarray, shape (p,)
            Grid stamps ``k / rate_hz`` [s] between the first sample and the last one of this
            chunk (the ones not given with an earlier chunk), outages left out.
        x_grid : ndarray, shape (m, p)

        Raises
        ------
        ValueError
            For stamps that are not finite or do not increase, or ``x`` of another length.

        """
        t = np.asarray(t, dtype=float)
        x = np.atleast_2d(np.asarray(x, dtype=float))
        if x.shape[1] != t.size:
            raise ValueError(f"x has {x.shape[1]} samples per signal, t {t.size} stamps")
        if t.size == 0:
            return np.empty(0), np.empty((x.shape[0], 0))
        u = t * self.rate_hz
        if self._last is not None:
            u = np.concatenate([[self._last[0]], u])
            x = np.concatenate([self._last[1][:, None], x], axis=1)
        if not np.isfinite(u).all():
            bad = int(np.flatnonzero(~np.isfinite(u))[0])
            raise ValueError(f"stamps must be finite, got {float(u[bad]) / self.rate_hz!r} s "
                             f"(at sample {bad - (self._last is not None)} of this chunk)")
        if not (np.diff(u) > 0.0).all():
            bad = int(np.flatnonzero(np.diff(u) <= 0.0)[0]) + 1
            raise ValueError(f"stamps must increase: {float(u[bad]) / self.rate_hz!r} s follows "
                             f"{float(u[bad - 1]) / self.rate_hz!r} s")
        # On the grid within 1e-6 period, or within the stamps' own rounding where it is
        # coarser (at 1.7e9 s and 1 kHz a float64 stamp resolves 2.4e-4 periods).
        tol = max(_ON_GRID, 4.0 * float(np.spacing(max(abs(u[0]), abs(u[-1])))))
        first = math.ceil(u[0] - tol) if self._next_k is None else self._next_k
        stop = math.floor(u[-1] + tol)  # last grid index this chunk can give
        self._last = (float(u[-1]), x[:, -1].copy())
        if stop < first:
            return np.empty(0), np.empty((x.shape[0], 0))
        self._next_k = stop + 1
        # Grid points only within runs of samples no outage breaks, so that a long pause
        # costs nothing (its grid points are never made).
        outage = np.flatnonzero(np.diff(u) > self._max_periods)
        lo = np.maximum(np.ceil(u[np.concatenate([[0], outage + 1])] - tol), first)
        hi = np.minimum(np.floor(u[np.concatenate([outage, [u.size - 1]])] + tol), stop)
        counts = np.maximum(hi - lo + 1, 0).astype(np.int64)
        total = int(counts.sum())
        k = np.arange(total, dtype=np.int64) + np.repeat(
            lo.astype(np.int64) - (np.cumsum(counts) - counts), counts)
        if k.size > 1:  # (two runs may share a grid point only when both are on it)
            k = k[np.concatenate([[True], np.diff(k) > 0])]
        # a: the last sample at or before grid point k (a sample within tol counts).
        a = np.searchsorted(u, k + tol, side="right") - 1
        a = np.clip(a, 0, u.size - 1)
        b = np.minimum(a + 1, u.size - 1)
        span = u[b] - u[a]
        w = np.zeros(k.size)
        inner = span > 0.0
        w[inner] = np.clip((k[inner] - u[a[inner]]) / span[inner], 0.0, 1.0)
        on_sample = np.abs(k - u[a]) <= tol
        keep = on_sample | (span <= self._max_periods)  # (all of them, by the runs)
        xa, xb = x[:, a], x[:, b]
        with np.errstate(invalid="ignore"):
            xg = np.where(on_sample, xa, xa + w * (xb - xa))
        return k[keep] / self.rate_hz, xg[:, keep]


def resample(t, x, rate_hz: float, max_interval_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(t_grid, x_grid)``: :meth:`Resampler.process` over one whole recording."""
    return Resampler(rate_hz, max_interval_s).process(t, x)


@dataclass(frozen=True)
class Timing:
    """
    How a joint's stamps sit on the grid of ``rate_hz``: whether they need resampling.

    Attributes
    ----------
    irregular : bool
        Whether the stamps fit no grid at that rate (see :func:`judge_timing`).
    missing_share : float
        Share of the grid's samples missing within gaps the monitor would bridge, in [0, 1];
        NaN when the intervals alone showed the stamps on the grid.
    rate_hz : float
        The clock's estimate of the stamps' rate [Hz] (kept within ``MAX_RATE_OFFSET``); NaN
        as ``missing_share``.
    nominal_rate_hz : float

    """

    irregular: bool
    missing_share: float
    rate_hz: float
    nominal_rate_hz: float

    def describe(self) -> str:
        """Return why the stamps were (or were not) judged irregular, in words."""
        if math.isnan(self.missing_share):
            return f"intervals of one {self.nominal_rate_hz:g} Hz period, but for a few"
        return (f"{self.missing_share:.0%} of the {self.nominal_rate_hz:g} Hz grid's samples "
                f"missing within bridgeable gaps, rate found {self.rate_hz:.4g} Hz")


def judge_timing(t, rate_hz: float, max_bridged_gap_s: float) -> Timing:
    """
    Tell stamps on a grid (jittered, with losses) from irregular ones.

    A driver's stamps, placed by the monitor's clock at its nominal rate ``rate_hz``, lose
    few samples and run within ``MAX_RATE_OFFSET`` of it. Stamps are irregular when more than
    :data:`IRREGULAR_MISSING_SHARE` of the grid's samples are missing within gaps of up to
    ``max_bridged_gap_s`` (outages beyond it do not count), or when the clock's rate sits at
    the edge of its band: no grid at that rate explains them.

    Parameters
    ----------
    t : array_like, shape (n,)
        Stamps [s].
    rate_hz : float
        The monitor's nominal rate [Hz].
    max_bridged_gap_s : float
        The monitor's longest bridged gap [s].

    """
    t = np.asarray(t, dtype=float)
    u = np.diff(t)
    u *= rate_hz  # (in place: a recording of an hour is millions of stamps)
    u -= 1.0
    np.abs(u, out=u)
    max_gap = round(max_bridged_gap_s * rate_hz)
    few = min(_FEW, IRREGULAR_MISSING_SHARE / max(max_gap, 1)) * u.size
    if u.size and np.count_nonzero(u > _NEAR) <= few:
        # Nearly every interval one period (within 5 %): on the grid, without the clock's
        # pass; the few others, were each a bridgeable gap, would miss less than the share.
        return Timing(False, math.nan, math.nan, rate_hz)
    steps, rate = place_on_grid(t, rate_hz)
    inner = steps[1:]
    inner = inner[(inner >= 1) & (inner <= max_gap + 1)]
    total = float(inner.sum())
    missing = (total - inner.size) / total if total else 0.0
    ratio = rate / rate_hz  # the clock keeps it within 1 / (1 + offset) and 1 + offset
    at_edge = max(ratio, 1.0 / ratio) >= (1.0 + MAX_RATE_OFFSET) * (1.0 - 1e-9)
    return Timing(missing > IRREGULAR_MISSING_SHARE or at_edge, missing, rate, rate_hz)
