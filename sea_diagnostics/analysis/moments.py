"""
Statistics of long signals from their blocks, in bounded memory.

Calibration reads healthy data that may be hours long, so each statistic it takes is
accumulated block by block instead of over the whole array:

* :class:`Moments`: count, mean and variance, blocks merged by Chan's formula, which gives the
  two-pass result to rounding;
* :class:`ProcessMoments`: those of a process given as segments, with the mean square of its
  differences within each segment (Rice's formula needs it) and its peak;
* :func:`select`: the k-th smallest value exactly, by narrowing a histogram over passes;
* segments that are not arrays: :class:`Lazy` (a size and a function giving the blocks).

A segment is an array, or a :class:`Lazy` whose blocks are read again on each pass;
:func:`blocks_of` gives either one's blocks.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Lazy", "Moments", "ProcessMoments", "blocks_of", "select", "size_of", "window"]


@dataclass(frozen=True)
class Lazy:
    """
    A segment read block by block.

    Attributes
    ----------
    size : int
        Its samples.
    blocks : callable
        ``blocks()`` returns a fresh iterator over its samples as arrays, in order.

    """

    size: int
    blocks: object


def blocks_of(seg):
    """Return an iterator over the blocks of segment ``seg`` (an array is one block)."""
    return iter((seg,)) if isinstance(seg, np.ndarray) else iter(seg.blocks())


def size_of(seg) -> int:
    """Return the samples of segment ``seg``."""
    return int(seg.size)


def window(seg, start: int, stop: int):
    """
    Return samples ``start`` to ``stop`` of segment ``seg``: a slice, or a :class:`Lazy`.

    A lazy window reads ``seg``'s blocks from its start, so that a segment whose blocks
    carry a state (a filter run over it) gives the same samples as whole.
    """
    if isinstance(seg, np.ndarray):
        return seg[start:stop]

    def blocks():
        at = 0
        for x in seg.blocks():
            lo, hi = max(start - at, 0), min(stop - at, x.size)
            if lo < hi:
                yield x[lo:hi]
            at += x.size
            if at >= stop:
                return
    return Lazy(max(0, min(stop, seg.size) - start), blocks)


class Moments:
    """
    Count, mean and variance of values given block by block.

    Each block's own mean and sum of squared deviations are merged into the total's (Chan,
    Golub and LeVeque), so that the result is the two-pass one to rounding.
    """

    def __init__(self):
        self.n = 0
        self.mean = 0.0
        self.m2 = 0.0  # sum of squared deviations from the mean

    def add(self, x: np.ndarray) -> None:
        """Take the values ``x``, shape (k,)."""
        k = x.size
        if not k:
            return
        mean = float(np.mean(x))
        m2 = float(np.sum((x - mean) ** 2))
        self.merge_counts(k, mean, m2)

    def merge(self, other: "Moments") -> None:
        """Take the values ``other`` took."""
        self.merge_counts(other.n, other.mean, other.m2)

    def merge_counts(self, k: int, mean: float, m2: float) -> None:
        """Take ``k`` values of mean ``mean`` and sum of squared deviations ``m2``."""
        if not k:
            return
        n = self.n + k
        delta = mean - self.mean
        self.mean += delta * k / n
        self.m2 += m2 + delta * delta * self.n * k / n
        self.n = n

    @property
    def var(self) -> float:
        """Return the variance (``ddof`` 0); NaN for no values."""
        return self.m2 / self.n if self.n else math.nan

    @property
    def std(self) -> float:
        """Return the standard deviation (``ddof`` 0); NaN for no values."""
        return math.sqrt(max(self.var, 0.0)) if self.n else math.nan


class ProcessMoments:
    """
    The moments of a process given as segments, block by block, and its peak.

    The differences are taken within a segment only: a block that ``continues`` the one
    before (the same segment) is differenced across their boundary, one that does not
    begins a new segment.
    """

    def __init__(self):
        self.values = Moments()
        self.dz2 = 0.0  # sum of squared differences within segments
        self.dn = 0  # their count
        self.peak = -math.inf
        self._last = math.nan  # the last value, NaN at a segment's start

    def add(self, z: np.ndarray, continues: bool = False) -> None:
        """Take the block ``z``, shape (k,); ``continues``: it extends the last segment."""
        if not z.size:
            return
        self.values.add(z)
        self.peak = max(self.peak, float(np.max(z)))
        if continues and not math.isnan(self._last):
            d = np.diff(z, prepend=self._last)
        else:
            d = np.diff(z)
        self.dz2 += float(np.dot(d, d))
        self.dn += d.size
        self._last = float(z[-1])

    def add_segment(self, seg) -> None:
        """Take a whole segment (an array or a :class:`Lazy`)."""
        first = True
        for z in blocks_of(seg):
            self.add(z, continues=not first)
            first = False

    def merge(self, other: "ProcessMoments") -> None:
        """Take the segments ``other`` took (as segments of their own)."""
        self.values.merge(other.values)
        self.dz2 += other.dz2
        self.dn += other.dn
        self.peak = max(self.peak, other.peak)
        self._last = math.nan

    @property
    def n(self) -> int:
        """Return the samples taken."""
        return self.values.n

    def statistics(self, fs: float) -> tuple:
        """
        Return ``(m, s, nu0)``: mean, standard deviation and Rice's rate at the mean [1/h].

        ``nu0 = s_dot / (2 pi s)``, ``s_dot`` the RMS of the differences times ``fs`` [Hz].
        """
        m, s = self.values.mean, self.values.std
        s_dot = math.sqrt(self.dz2 / self.dn) * fs if self.dn else 0.0
        nu0 = s_dot / (2.0 * math.pi * s) * 3600.0 if s > 0 else 0.0
        return float(m), float(s), nu0


_BINS = 1 << 12
_GATHER = 1 << 16  # values few enough to sort at once


def select(blocks, k: int) -> float:
    """
    Return the ``k``-th smallest (from 0) of the values ``blocks()`` gives, exactly.

    Each pass over ``blocks()`` (a fresh iterator over arrays, the same values each time)
    counts the values in the range that holds the ``k``-th into :data:`_BINS` bins and
    narrows the range to that value's bin, until the range holds few enough values to sort
    (or values all equal): a handful of passes for any data. NaN is not a value.

    Raises
    ------
    ValueError
        When ``k`` is not below the number of values.

    """
    n, lo, hi = 0, math.inf, -math.inf
    for x in blocks():
        x = x[~np.isnan(x)]
        if x.size:
            n += x.size
            lo, hi = min(lo, float(np.min(x))), max(hi, float(np.max(x)))
    if not 0 <= k < n:
        raise ValueError(f"cannot take value {k} (from 0) of {n}")
    below = 0  # values under lo, which are left behind
    closed = True  # whether the range holds hi itself
    while True:
        if lo == hi:
            return lo
        if np.nextafter(lo, math.inf) >= hi:  # two adjacent floats: count the lower one
            at_lo = sum(int(np.count_nonzero(x == lo)) for x in blocks())
            return lo if k - below < at_lo else hi
        edges = np.linspace(lo, hi, _BINS + 1)
        counts = np.zeros(_BINS, dtype=np.int64)
        gathered, total = [], 0
        for x in blocks():
            x = x[(x >= lo) & ((x <= hi) if closed else (x < hi))]
            total += x.size
            if total <= _GATHER:
                gathered.append(x)
            # bin j holds edges[j] <= x < edges[j + 1]; hi itself, in the last when closed
            j = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, _BINS - 1)
            counts += np.bincount(j, minlength=_BINS)
        if total <= _GATHER:
            return float(np.sort(np.concatenate(gathered))[k - below])
        cum = np.cumsum(counts)
        j = int(np.searchsorted(cum, k - below, side="right"))
        below += int(cum[j - 1]) if j else 0
        closed = closed and j == _BINS - 1
        lo, hi = float(edges[j]), float(edges[j + 1])
