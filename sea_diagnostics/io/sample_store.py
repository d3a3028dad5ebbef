"""
Joints' samples spilled to disk block by block, and read back by range.

``calibrate`` reads each recording once, block by block, and puts every joint's samples
(placed on the monitor's grid) here, so that no recording is held in memory whole: each joint
is then calibrated from its own samples alone, read back when it is its turn. A joint's
columns (its stamps, then each signal) are files of native float64 in a folder of their own,
appended to as the blocks come; :class:`StoredPart` names a range of them, small enough to
pass to another process, which reads it from the same folder.
"""
from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .recording import JointRecord, block_samples

__all__ = ["SampleStore", "StoreError", "StoredPart", "scratch_folder"]

_ITEM = np.dtype(np.float64).itemsize


class StoreError(OSError):
    """Samples that cannot be written to the store's folder: the message says where and why."""


@contextmanager
def scratch_folder():
    """Yield a new temporary folder (under ``TMPDIR``), removed at the end."""
    try:
        folder = tempfile.TemporaryDirectory(prefix="sea-calibrate-")
    except OSError as exc:
        raise StoreError(f"cannot make a temporary folder for the samples in "
                         f"{tempfile.gettempdir()}: {exc.strerror or exc} (TMPDIR chooses "
                         f"where)") from None
    with folder as path:
        yield path


_STAMPS = "t"


@dataclass(frozen=True)
class StoredPart:
    """
    Samples ``start`` to ``stop`` of one joint in a :class:`SampleStore`'s folder.

    Attributes
    ----------
    folder : str
        The joint's folder.
    signals : tuple of str
        Its signals, in the order they were stored.
    start, stop : int
        The range of samples, ``stop`` excluded.

    """

    folder: str
    signals: tuple
    start: int
    stop: int

    @property
    def size(self) -> int:
        """Return the samples in the part."""
        return self.stop - self.start

    def load(self, start: int = 0, stop: int | None = None) -> JointRecord:
        """Read samples ``start`` to ``stop`` of the part (default: all of it)."""
        stop = self.size if stop is None else min(stop, self.size)
        start = min(max(start, 0), stop)
        return JointRecord(self._column(_STAMPS, start, stop),
                           {k: self._column(k, start, stop) for k in self.signals})

    def sub(self, start: int, stop: int) -> "StoredPart":
        """Return samples ``start`` to ``stop`` of the part, as a part."""
        stop = min(max(stop, 0), self.size)
        start = min(max(start, 0), stop)
        return StoredPart(self.folder, self.signals, self.start + start, self.start + stop)

    def column(self, name: str, samples: int | None = None):
        """Yield one signal of the part (``t``: the stamps) in blocks of at most ``samples``."""
        samples = block_samples(samples)
        for k in range(0, self.size, samples):
            yield self._column(name, k, min(k + samples, self.size))

    def blocks(self, samples: int | None = None):
        """Yield the part as records of at most ``samples`` samples, in order."""
        samples = block_samples(samples)
        for k in range(0, self.size, samples):
            yield self.load(k, k + samples)

    def _column(self, name: str, start: int, stop: int) -> np.ndarray:
        if stop <= start:
            return np.empty(0)
        with open(Path(self.folder) / f"{name}.f64", "rb") as f:
            f.seek((self.start + start) * _ITEM)
            return np.fromfile(f, dtype=np.float64, count=stop - start)


class SampleStore:
    """
    A folder of joints' samples, each appended block by block.

    Parameters
    ----------
    folder : path
        Where the joints' folders go (made if missing); a temporary one for a run, which
        the caller removes.

    """

    def __init__(self, folder):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self._sizes, self._signals = {}, {}

    def append(self, key: str, rec: JointRecord) -> None:
        """
        Add ``rec``'s samples at the end of joint ``key``'s.

        Raises
        ------
        ValueError
            When ``rec`` holds other signals than the blocks before it.

        """
        signals = self._signals.setdefault(key, tuple(rec.signals))
        if tuple(rec.signals) != signals:
            raise ValueError(f"{key}: a block with signals {', '.join(rec.signals)} after "
                             f"blocks with {', '.join(signals)}")
        where = self.folder / key
        # the first block of a key starts its files afresh: a folder used before holds none
        mode = "ab" if key in self._sizes else "wb"
        try:
            where.mkdir(exist_ok=True)
            for name, x in ((_STAMPS, rec.t), *rec.signals.items()):
                with open(where / f"{name}.f64", mode) as f:
                    np.ascontiguousarray(x, dtype=np.float64).tofile(f)
        except OSError as exc:
            raise StoreError(f"cannot keep samples in {self.folder}: "
                             f"{exc.strerror or exc} (about 8 bytes per sample and signal; "
                             f"TMPDIR chooses where)") from None
        self._sizes[key] = self._sizes.get(key, 0) + rec.t.size

    def size(self, key: str) -> int:
        """Return the samples stored for ``key`` (0 for none)."""
        return self._sizes.get(key, 0)

    def part(self, key: str, start: int = 0, stop: int | None = None) -> StoredPart:
        """Return samples ``start`` to ``stop`` (default: the end) of ``key``."""
        n = self.size(key)
        stop = n if stop is None else min(stop, n)
        return StoredPart(os.fspath(self.folder / key), self._signals.get(key, ()),
                          min(max(start, 0), stop), stop)
