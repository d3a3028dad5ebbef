"""Reading and writing a recording by its file's suffix: ``.mcap`` or ``.csv``."""
from __future__ import annotations

from pathlib import Path

from .csv_files import read_csv, write_csv
from .mcap_files import read_mcap, write_mcap
from .recording import Recording, RecordingError

__all__ = ["FORMATS", "read_recording", "write_recording"]

FORMATS = {".mcap": (read_mcap, write_mcap), ".csv": (read_csv, write_csv)}
"""Suffix -> (reader, writer)."""


def _format(path, suffix=None) -> tuple:
    suffix = (suffix or Path(path).suffix).lower()
    if suffix not in FORMATS:
        raise RecordingError(f"{path}: unknown recording format {suffix!r}; use .mcap or .csv")
    return FORMATS[suffix]


def read_recording(path) -> Recording:
    """
    Read an MCAP (``.mcap``) or CSV (``.csv``) recording.

    Raises
    ------
    RecordingError
        Naming the file and the problem: unknown suffix, missing, truncated or corrupt file,
        a topic missing from it, a bad CSV row.

    """
    return _format(path)[0](path)


def write_recording(path, recording: Recording, suffix: str | None = None) -> None:
    """
    Write ``recording`` as MCAP or CSV, chosen by ``suffix`` (default: that of ``path``).

    Raises
    ------
    RecordingError
        For a suffix that is neither.

    """
    _format(path, suffix)[1](path, recording)
