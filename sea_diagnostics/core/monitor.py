"""
The per-joint pipeline: residual generator, evaluation and detector for each constraint.

:class:`JointMonitor` is the one algorithm that both the ROS node (one sample at a time) and the
offline tools (whole recordings) run. Invalid readings (NaN or inf) are a failed sensor: every
enabled constraint that reads that signal is *over* on that sample and raises its fault (latched
when ``latch_faults``), and its residual is NaN there. Its filters skip invalid samples and
restart in steady state at the next valid one, with a new warm-up, so a gap never rings them.
Which stamps have samples missing between them, and how long a sample really is, come from the
joint's :class:`~sea_diagnostics.core.clock.SampleClock`, so that stamp jitter and a rate off
nominal are neither taken for lost samples nor for a faster or slower joint.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .constraints import GENERATORS
from .detector import STATE_INDEX, Detector, DetectorState
from .evaluation import ResidualEvaluator
from .filters import butter_lowpass_sos
from .sequential import BesideEvaluator, CusumEvaluator
from .frozen import FROZEN, FrozenReadings
from .signals import SIGNALS
from .clock import SampleClock
from .isolation import IsolationOutput, Isolator
from . import kernel
from .params import EXCITATION, JointParams, MonitorSettings

__all__ = ["ChannelOutput", "ConstraintChannel", "JointMonitor"]

_LATCHED = STATE_INDEX["latched"]


@dataclass
class ChannelOutput:
    """
    Per-sample output of one constraint for a chunk, arrays of shape (n,).

    Attributes
    ----------
    r : ndarray
        Residual, NaN where the inputs were invalid or before the first valid sample.
    e : ndarray
        Filtered residual magnitude, NaN where ``r`` is.
    level : ndarray of int8
        :class:`~sea_diagnostics.core.detector.Level` of each sample.
    fault : ndarray of bool
        Whether a fault is raised (latched or current) at each sample.
    invalid : ndarray of bool
        Whether some input of the constraint was not finite.
    limit : ndarray
        The threshold ``e`` was compared with at each sample (fixed, or scaled with the
        excitation).
    tracked : ndarray
        The tracked model parameter (the winding resistance [Ω]) at each sample; NaN without
        tracking or where ``r`` is. For the torsional spring with a calibrated range, the
        deflection [rad] at each sample outside that range, NaN inside it.

    """

    r: np.ndarray
    e: np.ndarray
    level: np.ndarray
    fault: np.ndarray
    invalid: np.ndarray
    limit: np.ndarray
    tracked: np.ndarray

    @classmethod
    def concatenate(cls, parts: list["ChannelOutput"]) -> "ChannelOutput":
        """Join the outputs of consecutive chunks."""
        return cls(*(np.concatenate([getattr(p, f.name) for p in parts])
                     for f in dataclasses.fields(cls)))


class ConstraintChannel:
    """One constraint of one joint: generator, evaluator and detector in series."""

    def __init__(self, name: str, joint: JointParams, settings: MonitorSettings):
        self.name = name
        self.threshold = joint.thresholds[name]
        self.generator = GENERATORS[name](joint, settings)
        self.sequential = joint.cusum.get(name)
        """The CUSUM's parameters (:mod:`~.sequential`), None for the paper's low-pass."""
        fs = settings.sample_rate_hz
        if self.sequential is None:
            self.gain = joint.threshold_gains[name]
            self.evaluator = ResidualEvaluator(settings, self.threshold, self.gain)
        else:
            self.gain = joint.threshold_gains[name]
            hold = math.ceil(self.generator.settling_time_s * fs)
            if self.sequential.beside:
                self.evaluator = BesideEvaluator(
                    ResidualEvaluator(settings, self.threshold, self.gain),
                    CusumEvaluator(self.sequential, fs, hold, self.gain))
            else:
                self.evaluator = CusumEvaluator(self.sequential, fs, hold, self.gain,
                                                butter_lowpass_sos(settings.filter_cutoff_hz, fs))
        self.limit = self.evaluator.threshold
        """What the evaluation's output is held to: the threshold, the CUSUM's h, or 1 (both)."""
        self.inputs = tuple(self.generator.inputs)
        self.input_set = frozenset(self.inputs)  # for the per-sample check that all are given
        self._excitation = self.inputs.index(EXCITATION[name])
        # The spring's deflection outside its calibrated range goes out as ``tracked``.
        self.watches_range = getattr(self.generator, "watches_range", False)
        self.warmup_s = self.generator.settling_time_s + self.evaluator.settling_time_s
        # The CUSUM is its own persistence: a minimum violation time would only delay it.
        # Beside the low-pass (both), the low-pass half keeps it, and so the ratio does.
        alone = self.sequential is not None and not self.sequential.beside
        min_violation_s = 0.0 if alone else settings.min_violation_s
        self.detector = Detector(self.limit, settings.warn_fraction, min_violation_s,
                                 settings.latch_faults, self.warmup_s, settings.reset_hold_s)
        if self.sequential is not None:
            self.detector.what = ("larger ratio of the filtered residual and the CUSUM to "
                                  "their limits" if self.sequential.beside else
                                  "CUSUM statistic")
        self._max_gap = round(settings.max_bridged_gap_s * settings.sample_rate_hz)
        # [last sample valid, samples the clock counted that this channel was not given,
        # samples bridged, gap restarts, inputs of the last valid sample]: one float array,
        # shared with the compiled step (kernel.CH_*).
        self._st = np.zeros(4 + len(self.inputs))

    @property
    def bridged_samples(self) -> int:
        """Return the samples lost and bridged by interpolation since the start."""
        return int(self._st[2])

    @bridged_samples.setter
    def bridged_samples(self, n: int) -> None:
        self._st[2] = n

    @property
    def gap_restarts(self) -> int:
        """Return the gaps over ``max_bridged_gap_s`` that restarted the filters."""
        return int(self._st[3])

    @gap_restarts.setter
    def gap_restarts(self, n: int) -> None:
        self._st[3] = n

    @property
    def _last_x(self):
        """Return the inputs of the last sample if it was valid (a list), else None."""
        return self._st[4:].tolist() if self._st[0] else None

    @_last_x.setter
    def _last_x(self, x) -> None:
        if x is None:
            self._st[0] = 0.0
        else:
            self._st[4:] = x
            self._st[0] = 1.0

    @property
    def _unseen(self) -> int:
        return int(self._st[1])

    @_unseen.setter
    def _unseen(self, steps: int) -> None:
        self._st[1] = steps

    @property
    def state(self) -> DetectorState:
        """Return the detector's state: latched, first violation, peak, ..."""
        return self.detector.state

    def restart(self) -> None:
        """Start afresh at the next sample: filters in steady state, warm-up, no fault."""
        self.restart_filters()
        self.detector.restart()
        if self.generator.tracker is not None:
            self.generator.tracker.forget()

    def restart_filters(self) -> None:
        """
        Start filters and warm-up afresh at the next sample, keeping a latched fault.

        This is for stamps that jump back when a publisher restarts.
        """
        self.generator.restart()
        self.evaluator.restart()
        self.detector.restart_warmup()
        self._last_x = None
        self._unseen = 0

    def skip(self, steps: int) -> None:
        """Count ``steps`` samples this channel is not given (a frame without its inputs)."""
        self._unseen += steps

    def _join(self, t: float, x: np.ndarray, missing: int, rate_scale: float) -> None:
        """
        Prepare the filters for the valid sample ``x`` (shape (len(inputs),)) at ``t`` [s].

        After an invalid sample, or at the start, the filters restart in steady state and a
        warm-up begins. After ``missing`` samples (found by the joint's clock), up to
        ``max_bridged_gap_s`` of them are bridged by feeding the filters the linear
        interpolation between the samples either side, so that a dropped message does not look
        like a step; a longer gap restarts the filters.
        """
        if self._last_x is not None:
            if missing < 1:
                return
            if missing <= self._max_gap:
                frac = np.arange(1, missing + 1) / (missing + 1)
                last, x = np.asarray(self._last_x), np.asarray(x)
                xs = last[:, None] + (x - last)[:, None] * frac
                self.evaluator.process(self.generator.residual(dict(zip(self.inputs, xs)),
                                                               rate_scale), xs[self._excitation])
                self.bridged_samples += missing
                return
            self.gap_restarts += 1
        self.generator.restart()
        self.evaluator.restart()
        self.detector.start_warmup(t)

    def process(self, t: np.ndarray, signals: Mapping[str, np.ndarray], steps: np.ndarray,
                rate_scale: np.ndarray) -> ChannelOutput:
        """
        Process a chunk of samples.

        Parameters
        ----------
        t : ndarray, shape (n,)
            Stamps [s].
        signals : Mapping[str, ndarray]
            At least :attr:`inputs`, each shape (n,).
        steps : ndarray of int, shape (n,)
            Samples on from the previous stamp, from the joint's
            :meth:`~sea_diagnostics.core.clock.SampleClock.process`.
        rate_scale : ndarray, shape (n,)
            Estimated rate over nominal; the derivative filters' outputs are multiplied by it.

        """
        x = np.stack([np.atleast_1d(np.asarray(signals[k], dtype=float)) for k in self.inputs])
        n = t.size
        valid = np.isfinite(x).all(axis=0)
        r = np.full(n, np.nan)
        e = np.full(n, np.nan)
        limit = np.full(n, self.limit)
        tracked = np.full(n, np.nan)
        forced = np.zeros(n, dtype=bool)
        level = np.empty(n, dtype=np.int8)
        fault = np.empty(n, dtype=bool)
        out = ChannelOutput(r=r, e=e, level=level, fault=fault, invalid=~valid, limit=limit,
                            tracked=tracked)
        if n == 0:
            return out
        # Segments start where _join may act: the chunk's start, a valid sample after an
        # invalid one, and a valid sample after missing ones.
        gap = steps[1:] > 1
        starts = valid[1:] & (~valid[:-1] | (gap & valid[:-1]))
        bounds = np.concatenate([[0], 1 + np.flatnonzero(starts), [n]])
        for a, b in zip(bounds[:-1], bounds[1:]):
            stop = b if valid[a:b].all() else a + int(np.argmin(valid[a:b]))
            if stop > a:
                self._join(float(t[a]), x[:, a], int(steps[a]) - 1, float(rate_scale[a]))
                r[a:stop] = self.generator.residual(dict(zip(self.inputs, x[:, a:stop])),
                                                    rate_scale[a:stop])
                if self.generator.tracker is not None:
                    tracked[a:stop] = self.generator.tracked
                    forced[a:stop] = self.generator.out_of_range
                elif self.watches_range:
                    tracked[a:stop] = self.generator.outside
                e[a:stop], limit[a:stop] = self.evaluator.process(r[a:stop],
                                                                  x[self._excitation, a:stop])
                self._last_x = x[:, stop - 1].copy()
            if stop < b:
                self._last_x = None
            d = self.detector.process(t[a:b], e[a:b], ~valid[a:b], limit[a:b], forced[a:b])
            level[a:b], fault[a:b] = d.level, d.fault
        return out

    def step(self, t: float, values: Mapping[str, float], steps: int,
             rate_scale: float) -> tuple:
        """
        Process one sample: the rules of :meth:`process` in scalar form, for streaming.

        Parameters
        ----------
        t : float
            Stamp [s].
        values : Mapping[str, float]
            At least :attr:`inputs`.
        steps : int
            Samples on from the previous stamp, from the joint's
            :meth:`~sea_diagnostics.core.clock.SampleClock.step`.
        rate_scale : float
            Estimated rate over nominal.

        Returns
        -------
        r, e : float
            Residual and filtered magnitude, NaN when invalid.
        level : int
        fault : bool
        limit : float
            The threshold ``e`` was compared with.
        tracked : float
            The tracked parameter, NaN without tracking or when invalid.

        """
        # Samples skipped since the last call are missing to this channel's filters.
        steps, self._unseen = steps + self._unseen, 0
        xs = [values[k] for k in self.inputs]
        valid = all(map(math.isfinite, xs))
        limit, tracked, forced = self.limit, math.nan, False
        if valid:
            if self._last_x is None or steps > 1:
                self._join(t, xs, steps - 1, rate_scale)
            r = float(self.generator.residual(values, rate_scale))
            if self.generator.tracker is not None:
                tracked = float(self.generator.tracked)
                forced = bool(self.generator.out_of_range)
            elif self.watches_range:
                tracked = float(self.generator.outside)
            e, limit = map(float, self.evaluator.process(r, xs[self._excitation]))
            self._last_x = xs
        else:
            r = e = math.nan
            self._last_x = None
        level, fault = self.detector.step(t, e, not valid, limit, forced)
        return r, e, level, fault, limit, tracked


class JointMonitor:
    """
    All enabled constraints of one joint.

    Parameters
    ----------
    joint : JointParams
    settings : MonitorSettings

    Examples
    --------
    A joint at rest holding 10 N·m, whose readings satisfy all three constraints exactly, then a
    +15 N·m bias on its torque sensor from 3 s on, sample by sample at 1 kHz:

    >>> from sea_diagnostics import Level, config_dir, load_monitor_config
    >>> config = load_monitor_config(config_dir() / "paper_monitor.yaml")
    >>> joint = config.joints[0]
    >>> monitor = JointMonitor(joint, config.settings)
    >>> tau, theta_l = 10.0, 1.2
    >>> i_m = tau / (joint.k_t * joint.gear_ratio)
    >>> theta_m = joint.gear_ratio * (theta_l + tau / joint.k_eq)
    >>> at_rest = {"theta_l": theta_l, "theta_m": theta_m, "tau_sea": tau, "i_m": i_m,
    ...            "v_m": joint.resistance * i_m}
    >>> for k in range(3000):  # 3 s: past every constraint's warm-up
    ...     out = monitor.step(k / 1000.0, at_rest)
    >>> {c: Level(level).name for c, (r, e, level, *_) in out.items()}
    {'torsional_spring': 'OK', 'joint_dynamics': 'OK', 'electrical_motor': 'OK'}
    >>> for k in range(3000, 3200):
    ...     out = monitor.step(k / 1000.0, dict(at_rest, tau_sea=tau + 15.0))
    >>> monitor.fault, {c: round(ch.state.detection_s - 3.0, 3)
    ...                 for c, ch in monitor.channels.items() if ch.state.latched}
    (True, {'torsional_spring': 0.072, 'joint_dynamics': 0.024})

    The electrical constraint does not read ``tau_sea``, so it stays quiet. :meth:`process`
    gives the same answers for arrays of samples.

    """

    def __init__(self, joint: JointParams, settings: MonitorSettings):
        self.joint = joint
        self.settings = settings
        self.channels = {c: ConstraintChannel(c, joint, settings) for c in joint.constraints}
        self.clock = SampleClock(settings.sample_rate_hz)
        self.isolator = Isolator(self.channels, settings)
        self.isolation = IsolationOutput(np.zeros(0, np.uint8), np.zeros(0, bool))
        """The isolation of the last chunk :meth:`process` was given."""
        self.frozen = FrozenReadings(joint, settings) if any(
            n > 0 for n in joint.frozen_max_repeats.values()) else None
        """The frozen-reading check (:mod:`~.frozen`), None when no sensor is checked."""
        self.frozen_output = None
        """Its output for the last chunk :meth:`process` was given."""
        self.inputs = tuple(dict.fromkeys(
            [k for ch in self.channels.values() for k in ch.inputs]
            + list(self.frozen.inputs if self.frozen is not None else ())))
        self.out_rows = len(self.channels) + (len(self.frozen.signals) if self.frozen else 0)
        """Rows of the compiled step's output: the channels', then the frozen check's."""
        self._packed = None
        self._kernel = None
        # the detectors' states (objects that stay; their arrays move when packed)
        self._states = [ch.state for ch in self.channels.values()]
        self.compiled_steps = 0
        """Samples the compiled step took (the others went to the objects)."""
        if kernel.available():
            self._packed = kernel.pack(self)
            self._x = np.zeros(len(self.inputs))
            self._have = np.ones(len(self.inputs), dtype=np.uint8)
            self._partial = False  # whether _have has zeros
            self._out = np.zeros((self.out_rows, 7))

    def process(self, t, signals: Mapping[str, np.ndarray]) -> dict[str, ChannelOutput]:
        """
        Run every enabled constraint over a chunk.

        Parameters
        ----------
        t : array_like, shape (n,)
            Sample stamps [s], increasing.
        signals : Mapping[str, array_like]
            At least :attr:`inputs`, each shape (n,), in SI units.

        Returns
        -------
        dict
            Constraint name -> :class:`ChannelOutput`.

        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        steps, ratio = self.clock.process(t)
        scale = 1.0 / ratio
        outs = {c: ch.process(t, signals, steps, scale) for c, ch in self.channels.items()}
        self.isolation = self.isolator.process(
            t, {c: o.r for c, o in outs.items()}, {c: o.limit for c, o in outs.items()},
            {c: o.level for c, o in outs.items()}, {c: o.fault for c, o in outs.items()},
            {s: ~np.isfinite(np.asarray(signals[s], dtype=float)) for s in self.isolator.signals})
        if self.frozen is not None:
            self.frozen_output = self.frozen.process(t, signals, steps)
        return outs

    def step(self, t: float, values: Mapping[str, float]) -> dict:
        """
        Process one sample of every constraint whose inputs are all in ``values``.

        The compiled step (:mod:`~.kernel`) takes the common sample when it is available, the
        objects every other, with the same answers.

        Returns
        -------
        dict
            Constraint name -> ``(r, e, level, fault, limit, tracked)`` for the constraints
            evaluated (:meth:`ConstraintChannel.step`).

        """
        if self._packed is not None:
            self._partial = self.fill_inputs(values, self._x, self._have, self._partial)
            S, P, G, ring = self._packed
            step = self._kernel or self._compiled()
            code = step(S, P, G, ring, float(t), self._x, self._have, self.isolation_quiet(),
                        self._out)
            if code != 1:
                return self.compiled_outputs(t, values, self._out.tolist(), code)
        return self._step_objects(t, values)

    def fill_inputs(self, values: Mapping, x: np.ndarray, have: np.ndarray,
                    partial: bool) -> bool:
        """
        Write a sample's readings into the compiled step's rows, in :attr:`inputs` order.

        ``x`` gets the values (NaN where not given), ``have`` 1 where given; ``partial`` says
        whether ``have`` holds zeros now, and the returned flag whether it does after.
        """
        row = [values.get(s) for s in self.inputs]
        n = len(row)
        if None in row:
            have[:n] = [v is not None for v in row]
            row = [math.nan if v is None else v for v in row]
            partial = True
        elif partial:
            have[:n] = 1
            partial = False
        x[:n] = row
        return partial

    def isolation_quiet(self) -> int:
        """Return 1 when the isolator only buffers (the compiled step does that), else 0."""
        iso = self.isolator
        return int(not (iso.active or iso.frozen or iso._pending))

    def compiled_outputs(self, t: float, values, rows: list, code: int) -> dict:
        """
        Return what :meth:`step` returns from the compiled step's output rows.

        ``rows`` is its ``out`` as lists (one of 7 per channel, in :attr:`channels` order;
        rows past them are ignored). With ``code``'s bit 2 set the isolator takes the sample
        too, with ``values`` (the readings, or a function returning them).
        """
        self.compiled_steps += 1
        result = {c: (r, e, int(level), fault != 0.0, limit, tracked)
                  for c, (r, e, level, fault, limit, tracked, given)
                  in zip(self.channels, rows) if given}
        if code & 2:
            self.isolator.step(t, result, values() if callable(values) else values)
        return result

    def _step_frozen(self, t: float, values: Mapping[str, float], steps: int) -> None:
        if self.frozen is not None and self.frozen.input_set <= values.keys():
            self.frozen.step(t, values, steps)

    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state["_kernel"] = None
        return state

    def __setstate__(self, state: dict) -> None:
        # A copy's components hold copies of their arrays, no longer views of one vector.
        self.__dict__.update(state)
        if self._packed is not None:
            self._packed = kernel.pack(self)

    def _compiled(self):
        self._kernel = kernel.compiled()
        if self._kernel is None:  # numba there but failing to import: the objects, always
            self._packed = None
            return lambda *args: 1
        return self._kernel

    def _step_objects(self, t: float, values: Mapping[str, float]) -> dict:
        """:meth:`step` by the Python objects."""
        steps, ratio = self.clock.step(t)
        out = {}
        for c, ch in self.channels.items():
            if ch.input_set <= values.keys():
                out[c] = ch.step(t, values, steps, 1.0 / ratio)
            else:
                ch.skip(steps)  # the next sample it is given bridges this one
        self.isolator.step(t, out, values)
        self._step_frozen(t, values, steps)
        return out

    @property
    def suspects(self) -> tuple:
        """
        Return the signals whose fault explains the raised faults.

        The sensors whose own reading froze (:mod:`~.frozen`, no motion gate), when there are
        any: their readings are the direct evidence. Else the isolation's answer
        (:mod:`~.isolation`) with the motion-gated sensors found frozen added: their
        evidence is the spring relation, which a fault of another reading moves too.
        """
        if self.frozen is None:
            return self.isolator.suspects
        direct = self.frozen.direct
        if direct:
            return direct
        named = set(self.isolator.suspects) | set(self.frozen.frozen)
        return tuple(s for s in SIGNALS if s in named)

    @property
    def fault(self) -> bool:
        """Whether any constraint of this joint, or its frozen-reading check, has a fault."""
        for st in self._states:
            if st.values[_LATCHED]:
                return True
        return self.frozen is not None and self.frozen.fault

    def restart(self) -> None:
        """Start every constraint and the clock afresh (new warm-up, faults cleared)."""
        self.clock.restart()
        for ch in self.channels.values():
            ch.restart()
        self.isolator.restart()
        if self.frozen is not None:
            self.frozen.restart()

    def restart_filters(self) -> None:
        """Start the clock and every constraint's filters and warm-up afresh, keeping faults."""
        self.clock.restart()
        for ch in self.channels.values():
            ch.restart_filters()
        if self.frozen is not None:
            self.frozen.restart_runs()

    def clear_faults(self, isolation: bool = True) -> tuple[bool, str]:
        """
        Clear latched faults of the constraints that are back under threshold.

        Parameters
        ----------
        isolation : bool
            Also let the isolator forget its evidence once no fault is left (False: the
            caller does that, ``isolator.clear()``, in order with the isolators' work it
            handed to another thread).

        Returns
        -------
        success : bool
            False when some constraint is still violated; the others are cleared anyway.
        reason : str
            One line per constraint that refused.

        """
        refusals = []
        for name, ch in self.channels.items():
            ok, why = ch.detector.clear_fault()
            if not ok:
                refusals.append(f"{self.joint.name}/{name}: {why}")
        if self.frozen is not None:
            refusals += [f"{self.joint.name}/{FROZEN}: {why}"
                         for why in self.frozen.clear_faults()]
        if isolation and not self.fault:
            self.isolator.clear()
        return (not refusals), "; ".join(refusals) if refusals else "faults cleared"
