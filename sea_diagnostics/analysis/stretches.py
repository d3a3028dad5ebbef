"""
Stretches of finite, gap-free samples, found block by block.

The least squares of calibration take the samples a relation needs where every one is finite
and none is missing (:func:`finite_stretches`); a :class:`Stretch` is such a range of a part
(a record in memory, or samples on disk), read block by block. :func:`scan_part` finds a
part's stretches, for several sets of signals at once, in one pass over its blocks, with the
grid's clock (:func:`~sea_diagnostics.core.clock.place_on_grid`) carried from block to block.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.clock import SampleClock
from ..io.recording import JointRecord, block_samples

__all__ = ["Stretch", "StretchFinder", "as_stretch", "finite_stretches", "scan_part"]


@dataclass(frozen=True)
class Stretch:
    """
    Samples ``start`` to ``stop`` of a part: finite and gap-free in the signals it is for.

    Attributes
    ----------
    part : JointRecord or StoredPart
        Where the samples are (anything with ``load(start, stop)`` giving a
        :class:`~sea_diagnostics.io.recording.JointRecord`).
    start, stop : int
        The range, ``stop`` excluded.

    """

    part: object
    start: int
    stop: int

    @property
    def size(self) -> int:
        """Return the samples of the stretch."""
        return self.stop - self.start

    def blocks(self, samples: int | None = None):
        """Yield the stretch's signals, a dict of arrays per block of at most ``samples``."""
        samples = block_samples(samples)
        for k in range(self.start, self.stop, samples):
            yield self.part.load(k, min(k + samples, self.stop)).signals


def as_stretch(stretch) -> Stretch:
    """Return ``stretch`` as a :class:`Stretch`; a dict of arrays is one whole (in memory)."""
    if isinstance(stretch, Stretch):
        return stretch
    n = next(iter(stretch.values())).size if stretch else 0
    return Stretch(JointRecord(np.zeros(n), dict(stretch)), 0, n)


def finite_stretches(steps: np.ndarray, x: np.ndarray, min_samples: int) -> list:
    """
    Slices of stretches with every row of ``x`` finite and no missing sample.

    Parameters
    ----------
    steps : ndarray of int, shape (n,)
        The stamps' steps on their grid (:func:`~sea_diagnostics.core.clock.place_on_grid`,
        as the monitor finds them): a step other than 1 (missing samples, or a stamp not
        later than the one before) breaks a stretch.
    x : ndarray, shape (k, n)
        Signals needed.
    min_samples : int
        Shorter stretches are left out.

    """
    ok = np.isfinite(x).all(axis=0)
    gap = steps[1:] != 1  # between sample k and k + 1
    first = ok & np.concatenate([[True], ~ok[:-1] | gap])
    last = ok & np.concatenate([~ok[1:] | gap, [True]])
    return [slice(int(a), int(b)) for a, b in zip(np.flatnonzero(first),
                                                  np.flatnonzero(last) + 1)
            if b - a >= min_samples]


class StretchFinder:
    """
    The stretches :func:`finite_stretches` finds, found block by block.

    :meth:`add` takes each block's steps and whether its samples are finite; :meth:`finish`
    returns every stretch of at least 2 samples, as ``(start, stop)`` from the first block's
    first sample.
    """

    def __init__(self):
        self._found = []
        self._open = None  # the start of the stretch the last block ended in
        self._n = 0
        self._prev_ok = False

    def add(self, steps: np.ndarray, ok: np.ndarray) -> None:
        """Take the next block's ``steps`` (as :func:`finite_stretches`) and ``ok``, shape (k,)."""
        if not ok.size:
            return
        prev = np.concatenate([[self._prev_ok], ok[:-1]])
        gap = steps != 1
        if not self._n:
            gap = gap.copy()
            gap[0] = False  # (the first sample's step is from no sample)
        starts = list(np.flatnonzero(ok & (~prev | gap)) + self._n)
        ends = list(np.flatnonzero(prev & (~ok | gap)) + self._n)
        if self._open is not None:
            starts.insert(0, self._open)
        self._found += [(int(a), int(b)) for a, b in zip(starts, ends) if b - a >= 2]
        self._open = starts[-1] if len(starts) > len(ends) else None
        self._n += ok.size
        self._prev_ok = bool(ok[-1])

    def finish(self) -> list:
        """Return the stretches, ``(start, stop)`` pairs in order."""
        if self._open is not None and self._n - self._open >= 2:
            self._found.append((int(self._open), self._n))
        self._open = None
        return self._found


def scan_part(part, nominal_rate_hz: float, input_sets) -> tuple:
    """
    One pass over a part: its rate, and its finite, gap-free stretches per set of signals.

    Parameters
    ----------
    part : JointRecord or StoredPart
        The samples, read block by block.
    nominal_rate_hz : float
        The rate the stamps are placed on a grid at
        (:func:`~sea_diagnostics.core.clock.place_on_grid`, as the monitor places them).
    input_sets : iterable of tuple of str
        The signals each set of stretches needs finite.

    Returns
    -------
    rate_hz : float
        The clock's rate after the part (the nominal one for stamps too few to lock on).
    stretches : dict
        Set -> ``(start, stop)`` pairs of at least 2 samples.

    """
    clock = SampleClock(nominal_rate_hz)
    finders = {tuple(key): StretchFinder() for key in input_sets}
    for b in part.blocks():
        steps, _ = clock.process(b.t)
        for key, finder in finders.items():
            ok = np.ones(b.size, dtype=bool)
            for k in key:
                ok &= np.isfinite(b.signals[k])
            finder.add(steps, ok)
    rate = clock.rate_hz if clock.locked else float(nominal_rate_hz)
    return rate, {key: f.finish() for key, f in finders.items()}
