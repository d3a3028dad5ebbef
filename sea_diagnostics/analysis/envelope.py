"""
A min/max envelope of traces per time column, kept in bounded memory over any length.

A figure of an hour at 1 kHz cannot show 3.6 million samples: at most one column of pixels per
sample column. :class:`Envelope` keeps, for each of a fixed number of time columns, the least
and the largest value of every trace in it, so that drawing the two as a band looks as drawing
every sample would (every peak is in it), whatever the recording's length. The length is not
known ahead (a recording is read block by block), so the columns start narrow and double in
width, merging pairwise, whenever the samples outrun them.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["Envelope"]


class Envelope:
    """
    Least and largest value of traces in each of ``columns`` to ``2 columns`` time columns.

    Parameters
    ----------
    columns : int
        The fewest columns the envelope keeps once the samples span more than their first
        width (it keeps up to twice as many). At least 1.
    names : sequence of str
        The traces.

    """

    def __init__(self, columns: int, names):
        if isinstance(columns, bool) or not isinstance(columns, int) or columns < 1:
            raise ValueError(f"columns must be an int >= 1, got {columns!r}")
        self.capacity = 2 * columns
        self.names = tuple(names)
        self.t0 = self.width = math.nan  # [s]
        self.used = 0  # columns holding samples, from the first
        self._lo = {n: np.full(self.capacity, np.nan) for n in self.names}
        self._hi = {n: np.full(self.capacity, np.nan) for n in self.names}

    def add(self, t, values) -> None:
        """
        Take a block of samples.

        Parameters
        ----------
        t : array_like, shape (n,)
            Stamps [s], increasing (a stamp before the first goes in the first column; one
            that is not finite is left out).
        values : Mapping[str, array_like]
            Each trace of :attr:`names`, shape (n,); NaN is no value.

        """
        t = np.asarray(t, dtype=float)
        finite = np.isfinite(t)
        if not finite.all():  # a stamp that is not finite has no column
            t = t[finite]
            values = {n: np.asarray(values[n], dtype=float)[finite] for n in self.names}
        if t.size == 0:
            return
        if math.isnan(self.t0):
            self.t0 = float(t[0])
            # the first block fills half the columns, so that a recording of one block is
            # drawn at full width
            self.width = max(float(t[-1]) - self.t0, 1e-9) * 2.0 / self.capacity
        while float(np.nanmax(t)) - self.t0 >= self.capacity * self.width:
            self._double()
        k = np.clip(((t - self.t0) / self.width).astype(np.int64), 0, self.capacity - 1)
        self.used = max(self.used, int(k.max()) + 1)
        if (np.diff(k) >= 0).all():  # the usual case: runs of one column, reduced at once
            starts = np.flatnonzero(np.diff(k, prepend=-1))
            at = k[starts]
            for n in self.names:
                v = np.asarray(values[n], dtype=float)
                self._lo[n][at] = np.fmin(self._lo[n][at], np.fmin.reduceat(v, starts))
                self._hi[n][at] = np.fmax(self._hi[n][at], np.fmax.reduceat(v, starts))
        else:
            for n in self.names:
                v = np.asarray(values[n], dtype=float)
                np.fmin.at(self._lo[n], k, v)
                np.fmax.at(self._hi[n], k, v)

    def _double(self) -> None:
        for d, f in ((self._lo, np.fmin), (self._hi, np.fmax)):
            for n, a in d.items():
                merged = f(a[0::2], a[1::2])
                a[:merged.size] = merged
                a[merged.size:] = np.nan
        self.width *= 2.0
        self.used = (self.used + 1) // 2

    def columns(self) -> tuple:
        """
        Return ``(t, lo, hi)``: each column's centre [s], shape (m,), and name -> (m,) arrays.

        ``m`` is the number of columns holding samples; a column without a value of a trace
        is NaN in it.
        """
        m = self.used
        t = self.t0 + (np.arange(m) + 0.5) * self.width if m else np.empty(0)
        return (t, {n: a[:m].copy() for n, a in self._lo.items()},
                {n: a[:m].copy() for n, a in self._hi.items()})
