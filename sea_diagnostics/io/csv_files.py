"""
CSV recordings: one row per joint and sample.

The header row names the columns ``t,joint,theta_m,dtheta_m,theta_l,tau_sea,i_m,v_m``: ``t`` the
stamp [s], then the readings in SI units (rad, rad/s, rad, N·m, A, V); ``dtheta_m`` may be
empty.
"""
from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from ..core.signals import SIGNALS
from .recording import JointRecord, Recording, RecordingError, reading_text

__all__ = ["CSV_COLUMNS", "read_csv", "write_csv"]

CSV_COLUMNS = ("t", "joint") + SIGNALS


def write_csv(path, recording: Recording) -> None:
    """Write ``recording`` as CSV (columns :data:`CSV_COLUMNS`)."""
    with open(path, "w", newline="", encoding="utf-8") as f:
        out = csv.writer(f)
        out.writerow(CSV_COLUMNS)
        for name, rec in recording.joints.items():
            cols = [rec.signals.get(s) for s in SIGNALS]
            for k, t in enumerate(rec.t):
                out.writerow([repr(float(t)), name] + [
                    "" if c is None else repr(float(c[k])) for c in cols])


def read_csv(path) -> Recording:
    """
    Read a CSV recording.

    Raises
    ------
    RecordingError
        For a missing file, one that is not UTF-8 text, a wrong header, or a row that is not
        numbers.

    """
    path = Path(path)
    rows = {}
    with reading_text(path), open(path, newline="", encoding="utf-8") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if header is None or tuple(header) != CSV_COLUMNS:
            raise RecordingError(f"{path}: the header must be {','.join(CSV_COLUMNS)}; "
                                 f"got {','.join(header or [])!r}")
        for line, row in enumerate(reader, start=2):
            if len(row) != len(CSV_COLUMNS):
                raise RecordingError(f"{path}:{line}: {len(row)} columns, expected "
                                     f"{len(CSV_COLUMNS)}")
            try:
                values = [float(v) if v != "" else math.nan for v in row[2:]]
                t = float(row[0])
            except ValueError:
                raise RecordingError(f"{path}:{line}: not a number in {row!r}") from None
            rows.setdefault(row[1], []).append([t] + values)
    if not rows:
        raise RecordingError(f"{path}: no samples")
    rec = Recording()
    for name, data in rows.items():
        a = np.array(data)
        signals = {s: a[:, 1 + k] for k, s in enumerate(SIGNALS)}
        if np.isnan(signals["dtheta_m"]).all():
            del signals["dtheta_m"]  # optional column left empty
        rec.joints[name] = JointRecord(t=a[:, 0], signals=signals)
    return rec
