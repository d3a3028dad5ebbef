"""
Recordings of SEA joints in memory.

Stamps and readings per joint, and the error a file that cannot be read raises. The formats
are :mod:`.csv_files` and :mod:`.mcap_files`; :mod:`.formats` picks one by the file's suffix.
"""
from __future__ import annotations

import csv
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

__all__ = ["JointRecord", "Recording", "RecordingError", "reading_text"]


class RecordingError(ValueError):
    """A recording that cannot be read: the message names the file and the problem."""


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


@dataclass
class JointRecord:
    """One joint's samples: stamps ``t`` [s], shape (n,), and signal -> readings, shape (n,)."""

    t: np.ndarray
    signals: dict = field(default_factory=dict)


@dataclass
class Recording:
    """Joint name -> :class:`JointRecord`, in the order the joints first appear."""

    joints: dict = field(default_factory=dict)
