"""
Recordings of SEA joints in memory.

Stamps and readings per joint, and the error a file that cannot be read raises. The formats
are :mod:`.csv_files` and :mod:`.mcap_files`; :mod:`.formats` picks one by the file's suffix.

Every reader hands a recording out as an iterator of blocks, each a :class:`Recording` of the
samples that follow the block before, so that a recording of any length is processed in
bounded memory; a joint's blocks, put end to end (:func:`concatenate`), are its whole record.
Reading it whole is that, done at once.
"""
from __future__ import annotations

import csv
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

__all__ = ["BLOCK_SAMPLES", "JointRecord", "Recording", "RecordingDamage", "RecordingError",
           "block_samples", "concatenate", "numbered_rows", "reading_text"]

BLOCK_SAMPLES = 1 << 16
"""Samples per joint the readers put in a block, about (a block's samples are kept at once)."""


def block_samples(samples: int | None = None) -> int:
    """Return ``samples``, or by default :data:`BLOCK_SAMPLES` (read when called)."""
    return samples or BLOCK_SAMPLES


class RecordingError(ValueError):
    """A recording that cannot be read: the message names the file and the problem."""


class RecordingDamage(RecordingError):
    """
    A recording that cannot be read past a point: a file truncated or corrupt part way.

    Raised by a reader after it has handed out the blocks before the damage; the message
    names the file and says how far it was read.
    """


@contextmanager
def reading_text(path):
    """
    Turn what reading the text file ``path`` may raise into a :class:`RecordingError`.

    A file that cannot be opened, one that is not UTF-8 text, and one the ``csv`` module
    cannot parse each get a message naming the file.
    """
    try:
        yield
    except OSError as exc:
        raise RecordingError(f"{path}: cannot read: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise RecordingError(f"{path}: not UTF-8 text, so not a CSV log") from None
    except csv.Error as exc:
        raise RecordingError(f"{path}: not a CSV file: {exc}") from None


def numbered_rows(path, reader):
    """
    Yield ``(line, row)`` of a ``csv`` reader, its error past the header a damage.

    A file that stops being UTF-8 text or CSV part way, or cannot be read on, raises
    :class:`RecordingDamage` naming the last line read (the rows before it have been yielded).
    """
    line = reader.line_num
    while True:
        try:
            row = next(reader)
        except StopIteration:
            return
        except UnicodeDecodeError:
            raise RecordingDamage(f"{path}: not UTF-8 text after line {line}") from None
        except csv.Error as exc:
            raise RecordingDamage(f"{path}:{line + 1}: not a CSV row: {exc}") from None
        except OSError as exc:
            raise RecordingDamage(f"{path}: cannot read past line {line}: "
                                  f"{exc.strerror}") from None
        line = reader.line_num
        yield line, row


@dataclass
class JointRecord:
    """One joint's samples: stamps ``t`` [s], shape (n,), and signal -> readings, shape (n,)."""

    t: np.ndarray
    signals: dict = field(default_factory=dict)

    @property
    def size(self) -> int:
        """Return the samples."""
        return int(self.t.size)

    def load(self, start: int = 0, stop: int | None = None) -> "JointRecord":
        """Return samples ``start`` to ``stop`` (views), as a stored part gives them."""
        sl = slice(start, stop)
        return JointRecord(self.t[sl], {k: v[sl] for k, v in self.signals.items()})

    def sub(self, start: int, stop: int) -> "JointRecord":
        """Return samples ``start`` to ``stop`` as a record of views (a part of this one)."""
        return self.load(start, stop)

    def column(self, name: str, samples: int | None = None):
        """Yield one signal (``t``: the stamps) in blocks of at most ``samples`` (views)."""
        x = self.t if name == "t" else self.signals[name]
        samples = block_samples(samples)
        for k in range(0, self.size, samples):
            yield x[k:k + samples]

    def blocks(self, samples: int | None = None):
        """Yield the record as records of at most ``samples`` samples (views), in order."""
        samples = block_samples(samples)
        for k in range(0, self.size, samples):
            yield self.load(k, k + samples)

    @classmethod
    def join(cls, records, signals=None) -> "JointRecord":
        """
        Put consecutive records of a joint end to end.

        Parameters
        ----------
        records : sequence of JointRecord
            In order.
        signals : sequence of str, optional
            The signals of the result (default: every one of ``records``). A record that
            lacks one gives NaN for it (a missing reading, as everywhere in the package).

        """
        names = dict.fromkeys(signals if signals is not None
                              else (s for r in records for s in r.signals))
        if not records:
            return cls(np.empty(0), {s: np.empty(0) for s in names})
        if len(records) == 1 and list(records[0].signals) == list(names):
            return records[0]
        return cls(np.concatenate([r.t for r in records]),
                   {s: np.concatenate([r.signals[s] if s in r.signals
                                       else np.full(r.t.size, np.nan) for r in records])
                    for s in names})


@dataclass
class Recording:
    """Joint name -> :class:`JointRecord`, in the order the joints first appear."""

    joints: dict = field(default_factory=dict)


def concatenate(blocks) -> Recording:
    """
    Put the blocks of a recording end to end, joint by joint.

    A signal that some of a joint's blocks lack is NaN there (a missing reading, as
    everywhere in the package).

    Parameters
    ----------
    blocks : iterable of Recording
        In order.

    """
    parts = {}  # joint -> list of JointRecord
    for block in blocks:
        for name, rec in block.joints.items():
            parts.setdefault(name, []).append(rec)
    return Recording({name: JointRecord.join(recs) for name, recs in parts.items()})
