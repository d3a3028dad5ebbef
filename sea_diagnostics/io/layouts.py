"""
Recordings in someone else's CSV layout: which column is which signal, in which unit.

A robot's logger writes its own columns (``Time``, ``Position 4``, ``Torque 4``, ``Cur 4``,
...), often one row per sample for all joints, in its own units. A *layout* file says how to
read it, so that ``analyze`` and ``calibrate`` take the log as it is::

    # config/kinova_gen3_layout.yaml
    time: {column: Time, scale: 0.001}       # the column holds ms: stamps = 0.001 x value [s]
    joints:
      joint_4:
        theta_l: {column: Position 4}         # already rad
        tau_sea: {column: Torque 4, scale: -1.0}
        i_m: {column: Cur 4}

Each signal is ``scale x value + offset`` of its column (scale 1 and offset 0 by default), in
the package's SI units (``docs/recordings.md``). Signals a joint's constraints do not read may
be left out. An empty cell is NaN (a failed reading, as everywhere in the package).
"""
from __future__ import annotations

import csv
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from ..core.signals import SIGNALS
from ..core.validation import ParameterError, require_joint_names
from .recording import (BLOCK_SAMPLES, JointRecord, Recording, RecordingDamage,
                        RecordingError, concatenate, numbered_rows, reading_text)

__all__ = ["Column", "Layout", "iter_with_layout", "load_layout", "read_with_layout"]


@dataclass(frozen=True)
class Column:
    """Where one signal is: ``scale x value + offset`` of column ``name``."""

    name: str
    scale: float = 1.0
    offset: float = 0.0

    @classmethod
    def from_mapping(cls, what: str, mapping) -> "Column":
        """Validate ``{column, scale, offset}``; ``what`` names it in messages."""
        if not isinstance(mapping, Mapping) or not isinstance(mapping.get("column"), str) \
                or not mapping["column"]:
            raise ParameterError(f"{what} must be a mapping with a column name "
                                 f"({{column: <name>, scale: 1.0, offset: 0.0}}); got "
                                 f"{mapping!r}")
        unknown = sorted(set(mapping) - {"column", "scale", "offset"})
        if unknown:
            raise ParameterError(f"{what}.{unknown[0]} is not a column setting; allowed: "
                                 f"column, scale, offset")
        values = {}
        for key, default in (("scale", 1.0), ("offset", 0.0)):
            v = mapping.get(key, default)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                    or (key == "scale" and v == 0):
                allowed = "a finite non-zero number" if key == "scale" else "a finite number"
                raise ParameterError(f"{what}.{key} must be {allowed}, got {v!r}")
            values[key] = float(v)
        return cls(mapping["column"], **values)

    def read(self, table: Mapping) -> np.ndarray:
        """Return the column of ``table`` (header -> array), scaled."""
        return self.scale * table[self.name] + self.offset


@dataclass(frozen=True)
class Layout:
    """How to read a CSV log: the time column and each joint's signal columns."""

    time: Column
    joints: Mapping  # joint -> {signal: Column}

    @property
    def columns(self) -> tuple:
        """Every column the layout reads, once each."""
        names = [self.time.name] + [c.name for j in self.joints.values() for c in j.values()]
        return tuple(dict.fromkeys(names))

    @classmethod
    def from_mapping(cls, mapping, source: str = "layout") -> "Layout":
        """
        Validate a layout (the YAML's content).

        Raises
        ------
        ParameterError
            Naming the bad entry and what is allowed.

        """
        if not isinstance(mapping, Mapping):
            raise ParameterError(f"{source} must be a mapping with time and joints, got "
                                 f"{type(mapping).__name__}")
        unknown = sorted(set(mapping) - {"time", "joints"})
        if unknown:
            raise ParameterError(f"{source}: {unknown[0]} is not a layout key; allowed: time, "
                                 f"joints")
        if "time" not in mapping or "joints" not in mapping:
            raise ParameterError(f"{source} must give time and joints")
        joints = mapping["joints"]
        if not isinstance(joints, Mapping) or not joints:
            raise ParameterError(f"{source}: joints must map joint names to their signals' "
                                 f"columns, got {joints!r}")
        require_joint_names(list(joints))
        out = {}
        for name, signals in joints.items():
            if not isinstance(signals, Mapping) or not signals:
                raise ParameterError(f"{source}: joints.{name} must map signals to columns, "
                                     f"got {signals!r}")
            for s in signals:
                if s not in SIGNALS:
                    raise ParameterError(f"{source}: joints.{name}.{s} is not a signal; "
                                         f"allowed: {', '.join(SIGNALS)}")
            out[name] = {s: Column.from_mapping(f"{source}: joints.{name}.{s}", c)
                         for s, c in signals.items()}
        return cls(Column.from_mapping(f"{source}: time", mapping["time"]), out)


def load_layout(path) -> Layout:
    """
    Read a layout file (YAML).

    Raises
    ------
    ParameterError
        For a missing or malformed file, or a bad entry.

    """
    try:
        with open(path, encoding="utf-8") as f:
            content = yaml.safe_load(f)
    except OSError as exc:
        raise ParameterError(f"{path}: cannot read the layout: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise ParameterError(f"{path}: not UTF-8 text, so not a layout file") from None
    except yaml.YAMLError as exc:
        raise ParameterError(f"{path}: not YAML: {exc}") from None
    return Layout.from_mapping(content, str(path))


def read_with_layout(path, layout: Layout) -> Recording:
    """
    Read a CSV log with a header row whole, as ``layout`` says (:func:`iter_with_layout`).

    Raises
    ------
    RecordingError
        For a missing file, a column the layout names and the header lacks, a cell that is not
        a number, or stamps that are not increasing.

    """
    return concatenate(iter_with_layout(path, layout))


def iter_with_layout(path, layout: Layout, block_rows: int = BLOCK_SAMPLES):
    """
    Read a CSV log with a header row as ``layout`` says, ``block_rows`` rows at a time.

    Yields
    ------
    Recording
        Every joint of the layout over the block's rows.

    Raises
    ------
    RecordingDamage
        For a cell that is not a number, a row without a stamp, or stamps that do not
        increase, naming the line (the blocks before it have been handed out).
    RecordingError
        For a missing file, a column the layout names and the header lacks, or no rows.

    """
    path = Path(path)
    with reading_text(path), open(path, newline="", encoding="utf-8") as f:
        reader = csv.reader(f)
        header = [h.strip() for h in next(reader, [])]
        missing = [c for c in layout.columns if c not in header]
        if missing:
            more = " ..." if len(header) > 12 else ""
            raise RecordingError(f"{path}: no column {missing[0]!r} (the layout reads "
                                 f"{', '.join(layout.columns)}); the header has "
                                 f"{', '.join(header[:12])}{more}")
        index = [header.index(c) for c in layout.columns]
        rows, lines, last, any_rows = [], [], -math.inf, False
        damage = None
        try:
            for line, row in numbered_rows(path, reader):
                if not row:
                    continue
                try:
                    rows.append([float(row[k]) if row[k].strip() else math.nan
                                 for k in index])
                except (ValueError, IndexError):
                    raise RecordingDamage(f"{path}:{line}: a cell of "
                                          f"{', '.join(layout.columns)} is not a number") from None
                lines.append(line)
                if len(rows) == block_rows:
                    block, last, damage = _layout_block(path, layout, rows, lines, last)
                    if block is not None:
                        yield block
                    if damage is not None:
                        raise damage
                    rows, lines, any_rows = [], [], True
        except RecordingDamage as exc:  # a bad row ends the blocks, after the rows before it
            damage = exc
        if rows or (not any_rows and damage is None):  # (no rows at all: the error says so)
            block, _, bad = _layout_block(path, layout, rows, lines, last)
            if block is not None:
                yield block
            damage = damage or bad
        if damage is not None:
            raise damage


def _layout_block(path, layout: Layout, rows: list, lines: list, last: float) -> tuple:
    """
    Return ``(block, its last stamp, damage)`` of ``rows``, their stamps checked.

    ``last`` is the stamp before them. The block holds the rows before the first bad stamp
    (None when there are none), ``damage`` the :class:`RecordingDamage` it is (None when all
    are good).
    """
    data = np.array(rows, dtype=float).reshape(-1, len(layout.columns))
    table = dict(zip(layout.columns, data.T))
    t = layout.time.read(table)
    if t.size == 0:
        raise RecordingError(f"{path}: column {layout.time.name!r} must hold a stamp in every "
                             f"row; there are no rows")
    bad = ~np.isfinite(t)
    back = np.diff(t, prepend=last) <= 0.0
    damage = None
    if (bad | back).any():
        k = int(np.argmax(bad | back))
        damage = RecordingDamage(
            f"{path}:{lines[k]}: column {layout.time.name!r} must hold a stamp in every row"
            if bad[k] else f"{path}:{lines[k]}: stamps must increase; this row's is not later "
                           f"than the row before")
        t, table = t[:k], {c: v[:k] for c, v in table.items()}
    if not t.size:
        return None, last, damage
    block = Recording({name: JointRecord(t.copy(), {s: c.read(table) for s, c in sig.items()})
                       for name, sig in layout.joints.items()})
    return block, float(t[-1]), damage
