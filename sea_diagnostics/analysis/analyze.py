"""
``analyze``: the monitor's pipeline over a recording, in batch, in bounded memory.

The same :class:`~sea_diagnostics.core.monitor.JointMonitor` the node runs sample by sample
processes each joint's recording a block at a time (streaming and batch are one algorithm,
tested equal over any chunking). What is kept is what the report needs, tallied block by
block, and for figures a min/max envelope (:mod:`.envelope`): memory does not grow with the
recording's length.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.detector import Level
from ..core.isolation import IsolationSummary, describe_suspects
from ..core.monitor import ChannelOutput, JointMonitor
from ..core.params import EXCITATION, RESIDUAL_UNITS, MonitorConfig
from ..core.resample import RESAMPLE_MODES, Resampler, judge_timing
from ..io.recording import (BLOCK_SAMPLES, JointRecord, Recording, RecordingDamage,
                            RecordingError)
from .envelope import Envelope

__all__ = ["Analysis", "ConstraintReport", "OnGrid", "RESAMPLE_MODES", "TIMING_SAMPLES", "analyze",
           "analyze_blocks", "block_joints", "check_every_joint", "format_reports",
           "on_grid"]


@dataclass
class ConstraintReport:
    """
    What one constraint of one joint did over a recording.

    Attributes
    ----------
    threshold : float
        In the residual's unit; the fixed part when it scales with the excitation. With a
        CUSUM (``sequential``), its ``h`` [SDs], and ``peak`` is the statistic's.
    gain : float
        How the threshold grows with the excitation (``threshold_gain``); 0: fixed.
    detection_s : float
        Stamp of the first sample with a fault raised [s]; NaN when none.
    first_violation_s : float
        Stamp where the violation that raised it began [s]; NaN when none.
    over_s : float
        Total time the filtered residual was over threshold or the inputs invalid, after
        warm-up [s].
    peak : float
        Largest filtered residual after warm-up.
    peak_ratio : float
        Largest filtered residual over the threshold it was compared with, after warm-up.
    suspects : tuple of str
        The joint's isolation at the end of the recording (the same on each of its rows):
        the signals whose fault explains its raised faults; empty with no fault raised, or
        when no single signal explains them (:mod:`~sea_diagnostics.core.isolation`).
    isolated_s : float
        Stamp from which the joint's suspects were those [s]; NaN without a fault.
    sequential : bool
        Whether the constraint is evaluated by a CUSUM (:mod:`~..core.sequential`).
    beside : bool
        Whether the low-pass runs beside it (``both``): ``threshold`` is then 1 and ``peak``
        the larger ratio of the two to its limit.
    range_rad : tuple of float
        The spring's calibrated deflection range (``spring.range_rad``); empty: none.
    outside_s, first_outside_s : float
        Time the deflection spent outside that range [s], and the stamp it first was [s]
        (NaN when never).

    """

    joint: str
    constraint: str
    threshold: float
    detection_s: float
    first_violation_s: float
    over_s: float
    peak: float
    gain: float = 0.0
    peak_ratio: float = math.nan
    suspects: tuple = ()
    isolated_s: float = math.nan
    sequential: bool = False
    beside: bool = False
    range_rad: tuple = ()
    outside_s: float = 0.0
    first_outside_s: float = math.nan

    @property
    def fault(self) -> bool:
        return not math.isnan(self.detection_s)


def on_grid(record: JointRecord, settings, mode: str, label: str) -> tuple:
    """
    Return ``(record, note)``: the record on the monitor's grid, and what was done, or "".

    ``mode`` ``auto`` resamples stamps that fit no grid at ``settings.sample_rate_hz``
    (:func:`~sea_diagnostics.core.resample.judge_timing`), ``on`` every record, ``off``
    none. Resampling (:mod:`~sea_diagnostics.core.resample`) is onto that rate, interpolating
    within intervals of up to ``settings.max_bridged_gap_s``; longer ones stay gaps. A record
    whose stamps do not increase is left as it is, for the monitor to report.
    """
    grid = OnGrid(settings, mode, label, record.signals)  # the record as one block
    (out,) = grid.feed(record) + grid.finish()
    return out, grid.note


def _why_resample(t, settings, mode: str) -> str:
    """Why stamps ``t`` are resampled, as :func:`on_grid` decides; "" when they are not."""
    if mode not in RESAMPLE_MODES:
        raise ValueError(f"resample must be one of {', '.join(RESAMPLE_MODES)}, got {mode!r}")
    fs = settings.sample_rate_hz
    if mode == "off" or t.size < 2 or not (np.diff(t) > 0.0).all():
        return ""
    timing = judge_timing(t, fs, settings.max_bridged_gap_s)
    if mode == "auto" and not timing.irregular:
        return ""
    return f"stamps fit no {fs:g} Hz grid ({timing.describe()})" if timing.irregular else \
        "resampling asked for"


def _resample_note(label: str, why: str, settings, before: int, after: int,
                   outages: int) -> str:
    fs, gap_s = settings.sample_rate_hz, settings.max_bridged_gap_s
    note = (f"{label}: {why}: resampled onto {fs:g} Hz, {before} samples -> {after}, "
            f"linear within intervals up to {gap_s:g} s; {outages} longer "
            f"interval{'s' if outages != 1 else ''} left as gaps")
    if settings.filter_mode == "abs_then_filter":
        note += ("; filter.mode filter_then_abs would filter out the interpolation's fast, "
                 "zero-mean errors, which abs_then_filter rectifies (docs/recordings.md)")
    return note


def analyze(recording: Recording, config: MonitorConfig, source: str = "recording",
            resample: str = "auto", notes=None, keep_outputs: bool = True) -> tuple:
    """
    Run every configured joint of ``recording`` through the monitor's pipeline.

    :func:`analyze_blocks` over the recording as one block. A joint whose stamps fit no grid
    at the monitor's rate is resampled onto it first (``resample``, :func:`on_grid`);
    ``notes`` (a list) receives a line for each.

    Examples
    --------
    Ten simulated seconds of the paper's joint with a +15 N·m torque bias from 5 s:

    >>> import dataclasses
    >>> import sea_diagnostics as sd
    >>> sim = sd.load_simulation_config(sd.config_dir() / "paper_simulator.yaml")
    >>> fault = sd.FaultSpec(sensor="tau_sea", kind="bias", start_s=5.0, magnitude=15.0)
    >>> joints = tuple(sd.JointSimConfig(j.name, j.plant, j.trajectory, j.sensors, fault)
    ...                for j in sim.joints)
    >>> chunks = sd.Simulation(dataclasses.replace(sim, joints=joints)).run(10.0)
    >>> recording = sd.Recording({n: sd.JointRecord(c.t, c.measured) for n, c in chunks.items()})
    >>> config = sd.load_monitor_config(sd.config_dir() / "paper_monitor.yaml")
    >>> reports, _ = analyze(recording, config)
    >>> for r in reports:
    ...     print(r.constraint, r.fault, round(r.detection_s, 3))
    torsional_spring True 5.031
    joint_dynamics True 5.021
    electrical_motor False nan

    Returns
    -------
    reports : list of ConstraintReport
    outputs : dict
        joint -> (t, {constraint: ChannelOutput}) for plotting; empty unless
        ``keep_outputs`` (each joint's whole outputs are many times its record).

    Raises
    ------
    RecordingError
        When a configured joint is not in the recording, or the recording holds joints the
        parameters do not describe.

    """
    done = analyze_blocks([recording], config, source, resample, keep_outputs=keep_outputs)
    if notes is not None:
        notes += done.notes
    return done.reports, done.outputs


@dataclass
class Analysis:
    """
    What :func:`analyze_blocks` found.

    Attributes
    ----------
    reports : list of ConstraintReport
        One per joint and constraint, in the parameters' order.
    notes : list of str
        A line for each joint resampled, and for anything the reader left out.
    envelopes : dict
        joint -> :class:`~.envelope.Envelope` of each constraint's ``e:<constraint>`` and
        ``limit:<constraint>``; empty unless asked for.
    outputs : dict
        joint -> (t, {constraint: ChannelOutput}); empty unless asked for.
    incomplete : str
        Why the recording was not read to its end (the reader's error, naming how far it
        read); "" when it was. The reports are then of the samples before.
    analysed : dict
        joint -> (samples, first stamp [s], last stamp [s]) run through its monitor.

    """

    reports: list
    notes: list
    envelopes: dict
    outputs: dict
    incomplete: str = ""
    analysed: dict = None


def analyze_blocks(blocks, config: MonitorConfig, source: str = "recording",
                   resample: str = "auto", columns: int = 0, keep_outputs: bool = False,
                   notes=None) -> Analysis:
    """
    Run every configured joint of a recording, block by block, through the monitor.

    Each joint's samples go through its :class:`JointMonitor` in blocks of at most
    :data:`~sea_diagnostics.io.recording.BLOCK_SAMPLES`, carrying its state over; what is
    kept is the report's tallies, and when asked for an envelope or the outputs, so that
    memory does not grow with the recording's length unless ``keep_outputs``.

    ``resample`` ``auto`` judges a joint's timing (:func:`on_grid`) on its first blocks,
    held until they hold :data:`TIMING_SAMPLES`: a recording of at most that many is judged
    whole, as :func:`on_grid` judges it.

    Parameters
    ----------
    blocks : iterable of Recording
        The recording's blocks, in order (``io.formats.iter_recording``).
    config : MonitorConfig
        The joints to take and the monitors' settings.
    source : str
        The recording's name, for messages.
    resample : str
        One of :data:`RESAMPLE_MODES`.
    columns : int
        Time columns of the envelopes to keep per joint (:mod:`.envelope`); 0: none.
    keep_outputs : bool
        Whether to keep every sample's outputs (memory grows with the recording).
    notes : list, optional
        The reader's notes (lines of what it left out), for :attr:`Analysis.notes`; the same
        list object may be the one the reader appends to, read at the end.

    Raises
    ------
    RecordingError
        When a configured joint is not in the recording, the recording holds joints the
        parameters do not describe, or a joint lacks a signal its constraints read in its
        first blocks (those its timing is judged on); or when the reader fails before any
        sample was analysed. Damage met after that (the reader's
        :class:`~sea_diagnostics.io.recording.RecordingDamage`) ends the analysis:
        :attr:`Analysis.incomplete`.

    """
    if resample not in RESAMPLE_MODES:
        raise ValueError(f"resample must be one of {', '.join(RESAMPLE_MODES)}, got "
                         f"{resample!r}")
    names = [j.name for j in config.joints]
    runs = {j.name: _JointRun(j, config.settings, resample, f"{source}: joint {j.name}",
                              columns, keep_outputs) for j in config.joints}
    seen = {}  # every joint of the recording, in order
    incomplete = ""
    it = iter(blocks)
    while True:
        try:
            block = next(it, None)
        except RecordingDamage as exc:
            if not any(r.fed for r in runs.values()):
                raise
            incomplete = str(exc)
            break
        if block is None:
            break
        for name, rec in block_joints(block, names, source, seen):
            runs[name].feed(rec)
    if not incomplete:
        check_every_joint(names, seen, source)
    result = Analysis([], [], {}, {}, incomplete, {})
    for name, run in runs.items():
        run.finish()
        if run.note:
            result.notes.append(run.note)
        result.reports += run.reports()
        if run.envelope is not None:
            result.envelopes[name] = run.envelope
        if run.parts is not None:
            result.outputs[name] = run.outputs()
        result.analysed[name] = (run.count, run.first_s, run.last_s)
    result.notes += notes or []
    return result


def block_joints(block: Recording, names, source: str, seen: dict):
    """
    Return the joints of a recording's block, ``(name, record)``, each one of ``names``.

    ``seen`` gathers every joint met, in order of first appearance.

    Raises
    ------
    RecordingError
        For a joint the parameters (``names``) do not describe.

    """
    unknown = [n for n in block.joints if n not in names]
    if unknown:
        raise RecordingError(f"{source}: joints {', '.join(unknown)} are not in the "
                             f"parameters (joints: {', '.join(names)})")
    for name in block.joints:
        seen.setdefault(name, None)
    return block.joints.items()


def check_every_joint(names, seen, source: str) -> None:
    """Raise :class:`RecordingError` for a joint of ``names`` the recording did not hold."""
    for name in names:
        if name not in seen:
            raise RecordingError(f"{source}: joint {name} of the parameters is not in the "
                                 f"recording (has: {', '.join(seen)})")


TIMING_SAMPLES = 1 << 16
"""The least samples of a joint on which its timing is judged block by block (65 s at
1 kHz)."""


class OnGrid:
    """
    A joint's records, block by block, onto the monitor's grid as :func:`on_grid` puts one.

    The first blocks are held until they hold :data:`TIMING_SAMPLES` (or the recording ends),
    and the timing judged on them decides for the whole recording; from then on each block
    goes through one :class:`~sea_diagnostics.core.resample.Resampler` (chunks give the
    one-pass grid) or as it is.

    Parameters
    ----------
    settings : MonitorSettings
        The rate and the longest bridged gap.
    mode : str
        One of :data:`RESAMPLE_MODES`.
    label : str
        Names the joint in the note and in errors.
    signals : sequence of str
        The signals to hand on, in this order; a block that lacks one gives NaN for it.

    """

    def __init__(self, settings, mode: str, label: str, signals):
        if mode not in RESAMPLE_MODES:
            raise ValueError(f"resample must be one of {', '.join(RESAMPLE_MODES)}, got "
                             f"{mode!r}")
        self.settings, self.mode, self.label = settings, mode, label
        self.signals = tuple(signals)
        self.held = []  # blocks held until the timing (and the signals) are judged
        self.decided = False
        self.resampler = None
        self.why = ""
        self.before = self.after = self.outages = 0  # samples in and out, gaps left
        self.dropped = 0  # samples left out of the resampling: stamps that did not increase
        self.last_in = -math.inf  # the last stamp resampled [s]
        self.seen = set()  # the signals the blocks held

    def feed(self, rec: JointRecord) -> list:
        """Take the next block; return the records ready for the monitor (maybe none)."""
        self.seen.update(rec.signals)
        rec = JointRecord.join([rec], self.signals)
        if self.decided:
            return [self._onto(rec)]
        self.held.append(rec)
        return self._decide() if sum(r.t.size for r in self.held) >= TIMING_SAMPLES else []

    @property
    def missing(self) -> list:
        """Return the signals of :attr:`signals` no block held so far."""
        return [s for s in self.signals if s not in self.seen]

    def finish(self) -> list:
        """Return what is still held: the recording has ended."""
        return self._decide() if not self.decided else []

    @property
    def note(self) -> str:
        """Return what was done, as :func:`on_grid` says it; "" when nothing was."""
        if self.resampler is None:
            return ""
        note = _resample_note(self.label, self.why, self.settings, self.before, self.after,
                              self.outages)
        if self.dropped:
            note += (f"; {self.dropped} sample{'s' if self.dropped != 1 else ''} whose stamps "
                     f"did not increase left out")
        return note

    def _decide(self) -> list:
        self.decided = True
        if not self.held:
            return []
        rec = JointRecord.join(self.held, self.signals)
        self.held = []
        self.why = _why_resample(rec.t, self.settings, self.mode)
        if self.why:
            self.resampler = Resampler(self.settings.sample_rate_hz,
                                       self.settings.max_bridged_gap_s)
        return [self._onto(rec)]

    def _onto(self, rec: JointRecord) -> JointRecord:
        if self.resampler is None:
            return rec
        t = rec.t
        self.before += t.size
        # A stamp not later than the last one taken cannot be interpolated: left out (the
        # whole record judged so would not have been resampled; the first blocks were fine).
        later = t > np.fmax.accumulate(np.concatenate([[self.last_in], t]))[:-1]
        x = np.stack([rec.signals[k] for k in self.signals])
        if not later.all():
            self.dropped += int(t.size - np.count_nonzero(later))
            t, x = t[later], x[:, later]
        gaps = np.diff(t, prepend=self.last_in) > self.settings.max_bridged_gap_s
        self.outages += int(np.count_nonzero(gaps[1:] if self.last_in == -math.inf else gaps))
        self.last_in = float(t[-1]) if t.size else self.last_in
        try:
            t, x = self.resampler.process(t, x)
        except ValueError as exc:  # a stamp that is not finite
            raise RecordingError(f"{self.label}: cannot resample: {exc}") from None
        self.after += t.size
        return JointRecord(t, dict(zip(self.signals, x)))


class _JointRun:
    """One joint's monitor over its blocks, and what its report and figure keep."""

    def __init__(self, joint, settings, resample: str, label: str, columns: int, keep: bool):
        self.joint, self.settings, self.label = joint, settings, label
        self.resample = resample
        self.jm = JointMonitor(joint, settings)
        self.tally = {c: _Tally() for c in self.jm.channels}
        self.isolation = IsolationSummary(self.jm.isolator.signals)
        self.grid = OnGrid(settings, resample, label, self.jm.inputs)
        self.note = ""
        self.fed = self.count = 0  # samples given, and run through the monitor
        self.first_s = self.last_s = math.nan
        self.envelope = Envelope(columns, [f"{k}:{c}" for c in self.jm.channels
                                           for k in ("e", "limit")]) if columns else None
        self.parts = [] if keep else None

    def feed(self, rec: JointRecord) -> None:
        self.fed += rec.t.size
        self._run(self.grid.feed(rec))

    def finish(self) -> None:
        if self.fed:
            self._run(self.grid.finish())
        self.note = self.grid.note

    def _run(self, ready: list) -> None:
        if ready and self.grid.missing:  # judged on the first blocks, as the timing is
            raise RecordingError(f"{self.label} has no {', '.join(self.grid.missing)}")
        for rec in ready:
            self._monitor(rec)

    def _monitor(self, rec: JointRecord) -> None:
        t, signals = rec.t, rec.signals
        # In blocks, so that what is held beyond the record is one block's outputs (the
        # monitor gives the same answers over any chunking).
        for a in range(0, t.size, BLOCK_SAMPLES):
            tb = t[a:a + BLOCK_SAMPLES]
            out = self.jm.process(tb, {k: v[a:a + BLOCK_SAMPLES] for k, v in signals.items()})
            self.isolation.add(tb, self.jm.isolation)
            for c, o in out.items():
                self.tally[c].add(tb, o, self.jm.channels[c].watches_range)
            if self.envelope is not None:
                self.envelope.add(tb, {f"{k}:{c}": getattr(o, k) for c, o in out.items()
                                       for k in ("e", "limit")})
            if self.parts is not None:
                self.parts.append((tb, out))
        if t.size:
            self.count += t.size
            self.first_s = float(t[0]) if math.isnan(self.first_s) else self.first_s
            self.last_s = float(t[-1])

    def outputs(self) -> tuple:
        if not self.parts:  # no samples: every constraint's outputs, empty
            empty = np.empty(0)
            self.parts.append((empty, self.jm.process(empty, {k: empty for k in self.jm.inputs})))
        t = np.concatenate([p[0] for p in self.parts])
        return t, {c: ChannelOutput.concatenate([p[1][c] for p in self.parts])
                   for c in self.jm.channels}

    def reports(self) -> list:
        dt = 1.0 / self.settings.sample_rate_hz
        suspects, isolated_s = self.isolation.result()
        out = []
        for c, ch in self.jm.channels.items():
            st, n = ch.state, self.tally[c]
            out.append(ConstraintReport(
                joint=self.joint.name, constraint=c, threshold=ch.limit,
                detection_s=st.detection_s, first_violation_s=st.first_violation_s,
                over_s=n.over * dt, peak=n.peak, gain=0.0 if ch.sequential else ch.gain,
                peak_ratio=st.peak_ratio, suspects=suspects,
                isolated_s=isolated_s, sequential=ch.sequential is not None,
                beside=ch.sequential is not None and ch.sequential.beside,
                range_rad=ch.generator.range_rad if ch.watches_range else (),
                outside_s=n.outside * dt, first_outside_s=n.first_outside_s))
        return out


class _Tally:
    """What a constraint's report needs of its outputs, block by block."""

    def __init__(self):
        self.over = self.outside = 0  # samples
        self.peak = math.nan  # the largest e after warm-up
        self.first_outside_s = math.nan

    def add(self, t, o, watched: bool) -> None:
        counted = (o.level != Level.WARMUP) & ~o.invalid
        with np.errstate(invalid="ignore"):
            self.over += int(np.count_nonzero(o.invalid | (counted & (o.e > o.limit))))
        if counted.any():
            self.peak = float(np.nanmax([self.peak, np.nanmax(o.e[counted])]))
        if watched:
            outside = np.isfinite(o.tracked)
            if outside.any() and math.isnan(self.first_outside_s):
                self.first_outside_s = float(t[np.argmax(outside)])
            self.outside += int(np.count_nonzero(outside))


def format_reports(reports) -> str:
    """Return a markdown table of the reports, one row per joint and constraint."""
    lines = ["| joint | constraint | fault | first violation [s] | detection [s] | "
             "time over [s] | peak e | threshold | peak e / threshold |", "|" + "---|" * 9]
    for r in reports:
        unit = "" if r.beside else ("SD" if r.sequential else RESIDUAL_UNITS[r.constraint])
        fmt = (lambda x: "-" if math.isnan(x) else f"{x:.3f}")
        limit = (f"ratio {r.threshold:g} (low-pass or CUSUM)" if r.beside else
                 f"{'CUSUM h ' if r.sequential else ''}{r.threshold:g} {unit}")
        if r.gain:
            limit += f" + {r.gain:g} x LPF abs({EXCITATION[r.constraint]})"
        lines.append(f"| {r.joint} | {r.constraint} | {'FAULT' if r.fault else 'ok'} | "
                     f"{fmt(r.first_violation_s)} | {fmt(r.detection_s)} | {r.over_s:.3f} | "
                     f"{fmt(r.peak)} {unit} | {limit} | {fmt(r.peak_ratio)} |")
    beyond = [r for r in reports if r.outside_s > 0.0]
    if beyond:
        lines.append("")
        lines += [f"WARN: {r.joint} {r.constraint}: the deflection was outside the calibrated "
                  f"range {r.range_rad[0]:g} to {r.range_rad[1]:g} rad for {r.outside_s:.3f} s "
                  f"(first at {r.first_outside_s:.3f} s); there the characteristic is "
                  f"extrapolated and the residual evaluated less the extrapolation's band"
                  for r in beyond]
    faulty = {r.joint: r for r in reports if r.fault}
    if faulty:
        lines += ["", "| joint | suspects | since [s] |", "|---|---|---|"]
        lines += [f"| {j} | {describe_suspects(r.suspects)} | "
                  f"{'-' if math.isnan(r.isolated_s) else f'{r.isolated_s:.3f}'} |"
                  for j, r in faulty.items()]
    return "\n".join(lines)
