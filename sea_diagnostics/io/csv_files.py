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
from .recording import (BLOCK_SAMPLES, JointRecord, Recording, RecordingDamage,
                        RecordingError, concatenate, numbered_rows, reading_text)

__all__ = ["CSV_COLUMNS", "iter_csv", "read_csv", "write_csv"]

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
    Read a CSV recording whole (its blocks, :func:`iter_csv`, end to end).

    Raises
    ------
    RecordingError
        For a missing file, one that is not UTF-8 text, a wrong header, or a row that is not
        numbers.

    """
    return concatenate(iter_csv(path))


def iter_csv(path, block_rows: int = BLOCK_SAMPLES):
    """
    Read a CSV recording block by block, ``block_rows`` rows at a time.

    A block holds the rows of all joints; each joint's rows are in the file's order.

    Yields
    ------
    Recording
        The joints of the block's rows (a joint without rows in it is left out).

    Raises
    ------
    RecordingDamage
        For a row that is not numbers or has no finite stamp, naming its line (the blocks
        before it have been handed out).
    RecordingError
        For a missing file, one that is not UTF-8 text, a wrong header, or no rows.

    """
    path = Path(path)
    with reading_text(path), open(path, newline="", encoding="utf-8") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if header is None or tuple(header) != CSV_COLUMNS:
            raise RecordingError(f"{path}: the header must be {','.join(CSV_COLUMNS)}; "
                                 f"got {','.join(header or [])!r}")
        rows, count, any_rows = {}, 0, False
        damage = None
        try:
            for line, row in numbered_rows(path, reader):
                values = _parsed(path, line, row)
                rows.setdefault(row[1], []).append(values)
                count += 1
                if count == block_rows:
                    yield _block(rows)
                    rows, count, any_rows = {}, 0, True
        except RecordingDamage as exc:  # a bad row ends the blocks, after the rows before it
            damage = exc
        if rows:
            yield _block(rows)
        if damage is not None:
            raise damage
        if not rows and not any_rows:
            raise RecordingError(f"{path}: no samples")


def _parsed(path, line: int, row: list) -> list:
    """Return ``[t, readings...]`` of a row; raise :class:`RecordingDamage` for a bad one."""
    if len(row) != len(CSV_COLUMNS):
        raise RecordingDamage(f"{path}:{line}: {len(row)} columns, expected {len(CSV_COLUMNS)}")
    try:
        values = [float(v) if v != "" else math.nan for v in row[2:]]
        t = float(row[0])
    except ValueError:
        raise RecordingDamage(f"{path}:{line}: not a number in {row!r}") from None
    if not math.isfinite(t):
        raise RecordingDamage(f"{path}:{line}: the stamp t must be a finite number of "
                              f"seconds, got {row[0]!r}")
    return [t] + values


def _block(rows: dict) -> Recording:
    rec = Recording()
    for name, data in rows.items():
        a = np.array(data)
        signals = {s: a[:, 1 + k] for k, s in enumerate(SIGNALS)}
        if np.isnan(signals["dtheta_m"]).all():
            del signals["dtheta_m"]  # optional column left empty
        rec.joints[name] = JointRecord(t=a[:, 0], signals=signals)
    return rec
