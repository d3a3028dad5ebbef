"""Reading and writing a recording by its file's suffix: ``.mcap`` or ``.csv``."""
from __future__ import annotations

from pathlib import Path

from .csv_files import iter_csv, read_csv, write_csv
from .mcap_files import iter_mcap, read_mcap, write_mcap
from .recording import Recording, RecordingError

__all__ = ["FORMATS", "iter_recording", "read_recording", "write_recording"]

FORMATS = {".mcap": (read_mcap, write_mcap, iter_mcap), ".csv": (read_csv, write_csv, iter_csv)}
"""Suffix -> (reader, writer, block reader)."""


def _format(path, suffix=None) -> tuple:
    suffix = (suffix or Path(path).suffix).lower()
    if suffix not in FORMATS:
        raise RecordingError(f"{path}: unknown recording format {suffix!r}; use .mcap or .csv")
    return FORMATS[suffix]


def read_recording(path) -> Recording:
    """
    Read an MCAP (``.mcap``) or CSV (``.csv``) recording.

    Examples
    --------
    >>> import numpy as np
    >>> from sea_diagnostics.io.recording import JointRecord
    >>> t = 1000.0 + np.arange(3) / 1000.0
    >>> signals = {s: np.array([0.1, 0.2, 0.3]) for s in
    ...            ("theta_m", "theta_l", "tau_sea", "i_m", "v_m")}
    >>> write_recording("two.csv", Recording({"elbow": JointRecord(t, signals)}))
    >>> back = read_recording("two.csv")
    >>> list(back.joints), back.joints["elbow"].t.tolist()
    (['elbow'], [1000.0, 1000.001, 1000.002])
    >>> read_recording("two.bag")
    Traceback (most recent call last):
    ...
    sea_diagnostics.io.recording.RecordingError: two.bag: unknown recording format '.bag'; ...

    Raises
    ------
    RecordingError
        Naming the file and the problem: unknown suffix, missing, truncated or corrupt file,
        a topic missing from it, a bad CSV row.

    """
    return _format(path)[0](path)


def iter_recording(path, notes=None):
    """
    Read an MCAP or CSV recording block by block (:mod:`.recording`), in bounded memory.

    Parameters
    ----------
    path : path-like
        A ``.mcap`` or ``.csv`` file.
    notes : list, optional
        Receives a line for anything the reader left out (MCAP messages that came too late
        to be joined with their stamps, :func:`~.mcap_files.iter_mcap`).

    Yields
    ------
    Recording
        The samples of each block.

    Raises
    ------
    RecordingError
        As :func:`read_recording`; damage met after the first blocks is raised once the
        blocks before it have been handed out.

    """
    read = _format(path)[2]
    return read(path, notes=notes) if read is iter_mcap else read(path)


def write_recording(path, recording: Recording, suffix: str | None = None) -> None:
    """
    Write ``recording`` as MCAP or CSV, chosen by ``suffix`` (default: that of ``path``).

    Raises
    ------
    RecordingError
        For a suffix that is neither.

    """
    _format(path, suffix)[1](path, recording)
