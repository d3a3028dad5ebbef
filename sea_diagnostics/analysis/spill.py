"""
A recording read once, block by block, into a sample store: each joint's samples on the grid.

``calibrate`` needs each joint's samples several times over (a pass per fit, per threshold),
and one joint at a time, while a recording holds every joint's interleaved. So each
recording is read once (:func:`spill`): every joint's samples go onto the monitor's grid as
analyze puts them (:class:`~.analyze.OnGrid`, the timing judged on the first blocks) and are
appended to the joint's columns on disk (:class:`~sea_diagnostics.io.sample_store.SampleStore`);
what is kept in memory is a block. :class:`Spilled` says where each joint's samples are, small
enough to hand to another process.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..core.monitor import JointMonitor
from ..core.params import MonitorConfig
from ..io.recording import RecordingError
from ..io.sample_store import SampleStore, StoredPart
from .analyze import RESAMPLE_MODES, OnGrid, block_joints, check_every_joint

__all__ = ["Spilled", "spill"]


@dataclass(frozen=True)
class Spilled:
    """
    Where one recording's joints are in a store.

    Attributes
    ----------
    source : str
        The recording's name, for messages.
    parts : dict
        Joint name -> :class:`~sea_diagnostics.io.sample_store.StoredPart` of its samples.
    notes : dict
        Joint name -> the line that says it was resampled onto the grid ("" for none).

    """

    source: str
    parts: dict
    notes: dict


def spill(source: str, blocks, config: MonitorConfig, folder, key: str,
          resample: str = "auto") -> Spilled:
    """
    Read a recording's blocks into the store in ``folder``, each joint on its grid.

    Parameters
    ----------
    source : str
        The recording's name, for messages.
    blocks : iterable of Recording
        The recording's blocks, in order (``io.formats.iter_recording``).
    config : MonitorConfig
        The joints to take, and the settings their grid and resampling use.
    folder : path
        The store's folder; joint ``k`` of ``config`` goes into ``<key>-j<k>`` there (a
        joint's name may hold any character).
    key : str
        Names this recording's columns, distinct from the other recordings' in ``folder``.
    resample : str
        One of :data:`~.analyze.RESAMPLE_MODES` (:func:`~.analyze.on_grid`).

    Raises
    ------
    RecordingError
        When the recording cannot be read (a damaged one: with how far it was read), holds
        joints the parameters do not describe, lacks a configured joint, or a joint lacks a
        signal its constraints read.

    """
    if resample not in RESAMPLE_MODES:
        raise ValueError(f"resample must be one of {', '.join(RESAMPLE_MODES)}, got "
                         f"{resample!r}")
    store = SampleStore(folder)
    names = [j.name for j in config.joints]
    keys = {name: f"{key}-j{k}" for k, name in enumerate(names)}
    grids = {j.name: OnGrid(config.settings, resample, f"{source}: joint {j.name}",
                            JointMonitor(j, config.settings).inputs) for j in config.joints}
    seen = {}

    def put(name, ready):
        for rec in ready:
            store.append(keys[name], rec)
    for block in blocks:
        for name, rec in block_joints(block, names, source, seen):
            put(name, grids[name].feed(rec))
    check_every_joint(names, seen, source)
    for name, grid in grids.items():
        put(name, grid.finish())
        if grid.missing:
            raise RecordingError(f"{source}: joint {name} has no {', '.join(grid.missing)}")
    parts = {name: store.part(keys[name]) if store.size(keys[name])
             else StoredPart(str(store.folder / keys[name]), grids[name].signals, 0, 0)
             for name in names}
    return Spilled(source, parts, {name: g.note for name, g in grids.items()})
