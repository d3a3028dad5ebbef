"""
Recordings of SEA joints in memory.

Stamps and readings per joint, and the error a file that cannot be read raises. The formats
are :mod:`.csv_files` and :mod:`.mcap_files`; :mod:`.formats` picks one by the file's suffix.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["JointRecord", "Recording", "RecordingError"]


class RecordingError(ValueError):
    """A recording that cannot be read: the message names the file and the problem."""


@dataclass
class JointRecord:
    """One joint's samples: stamps ``t`` [s], shape (n,), and signal -> readings, shape (n,)."""

    t: np.ndarray
    signals: dict = field(default_factory=dict)


@dataclass
class Recording:
    """Joint name -> :class:`JointRecord`, in the order the joints first appear."""

    joints: dict = field(default_factory=dict)
