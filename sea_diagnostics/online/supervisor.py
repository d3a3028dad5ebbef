"""
One joint as the monitor node sees it.

Readings in, stamp joining, input checks, the pipeline, health out. Pure logic: stamps and
receive times are inputs, nothing here reads a clock.

Policy for bad input (``docs/design.md``, Bad input, says the same):

- a non-finite reading (NaN, inf) or an absurd one (beyond :data:`ABSURD_LIMITS`) is a failed
  sensor: it is passed on as NaN, so every constraint that reads it raises its fault;
- a zero stamp, a repeated stamp or a late reading is refused and counted;
- stamps that jump back by more than ``restart_jump_s`` (a simulator or driver restart) restart the
  joint: filters, warm-up and joiner start afresh (latched faults are kept);
- a frame handed on without all its signals (a topic missing this joint, a short array, readings
  out of sync) evaluates the constraints it can and counts as out of sync (WARN);
- a signal not received for ``stale_timeout_s`` makes the constraints that read it STALE.
"""
from __future__ import annotations

import enum
import math
from collections import Counter
from dataclasses import dataclass

import numpy as np

from ..core.detector import STATE_INDEX, Level
from ..core.frozen import FROZEN
from ..core.monitor import JointMonitor
from ..core.params import GAIN_UNITS, RESIDUAL_UNITS, JointParams, MonitorSettings
from ..core.signals import SIGNALS, UNITS
from .sync import StampJoiner

__all__ = ["ABSURD_LIMITS", "Decimator", "Health", "JointSupervisor", "RATE_TOLERANCE",
           "RESTART_JUMP_S", "SIGNAL_COLUMN", "Status"]

ABSURD_LIMITS = {
    "theta_m": 1e6,     # rad: 160,000 motor turns
    "dtheta_m": 1e5,    # rad/s: ~1,000,000 rpm
    "theta_l": 1e4,     # rad
    "tau_sea": 1e5,     # N·m
    "i_m": 1e4,         # A
    "v_m": 1e4,         # V
}
"""A reading whose magnitude exceeds this is not a measurement but a broken sensor or driver."""

SIGNAL_COLUMN = {s: k for k, s in enumerate(SIGNALS)}
"""Where each signal's receive time is in a supervisor's ``_received`` row."""

RESTART_JUMP_S = 1.0
"""Stamps going back by more than this are a restart of the publisher [s]."""

RATE_TOLERANCE = 0.05
"""Relative deviation of the measured sample rate from nominal that gives WARN."""


class Health(enum.IntEnum):
    """Diagnostic level of a constraint, numbered as diagnostic_msgs/DiagnosticStatus."""

    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3


@dataclass
class Status:
    """Health of one joint's constraint, ready to become a DiagnosticStatus."""

    joint: str
    constraint: str
    level: Health
    message: str
    values: list  # (key, string value) pairs; units in the keys


def _fmt(x: float, spec: str = ".6g") -> str:
    return "nan" if math.isnan(x) else format(x, spec)


_LATCHED = STATE_INDEX["latched"]


class JointSupervisor:
    """
    Everything the monitor node does for one joint, between messages and diagnostics.

    Parameters
    ----------
    joint : JointParams
    settings : MonitorSettings

    """

    def __init__(self, joint: JointParams, settings: MonitorSettings):
        self.joint = joint
        self.name = joint.name
        self.settings = settings
        self.monitor = JointMonitor(joint, settings)
        self.joiner = StampJoiner(self.monitor.inputs, settings.sync_tolerance_s,
                                  max_pending=settings.qos_depth, restart_jump_s=RESTART_JUMP_S)
        self.counters = Counter()
        self.last_problem = ""
        self._bad_reading = {}  # signal -> what was wrong with its last failed reading
        self._cause = {}  # constraint -> the failed readings that latched its fault
        # Receive time [s] per signal (SIGNAL_COLUMN), -inf for never; the latest output of
        # each constraint (r, e, level, fault, limit, tracked, and 1 once evaluated); the
        # rate window: arrays, which a JoinGroup stacks over its members (rows of its own).
        self._received = np.full(len(SIGNAL_COLUMN), -math.inf)
        self._latest = np.zeros((len(self.monitor.channels), 7))
        self._latest[:, :2] = self._latest[:, 5] = math.nan
        self._latest[:, 2] = Level.WARMUP
        self._row = {c: k for k, c in enumerate(self.monitor.channels)}
        self.decimator = Decimator()  # ~/residuals of the samples it takes alone
        self.latches = []  # (constraint, stamp [s]) of faults latched since last drained
        self._inputs = len(self.monitor.inputs)  # a frame of fewer readings is incomplete
        # The detectors' states, read once per frame for what was latched before it (the
        # objects, not their arrays, which move when the monitor is packed with others).
        self._states = [(c, ch.state) for c, ch in self.monitor.channels.items()]
        self._window = _RateWindow()

    def add(self, stamp_s: float, readings: dict, received_s: float, source=None) -> list:
        """
        Take the readings of one message for this joint.

        Parameters
        ----------
        stamp_s : float
            Header stamp [s].
        readings : dict
            Signal -> value in SI units.
        received_s : float
            Receive-clock time [s], for staleness.
        source : hashable, optional
            The topic, so that the joiner can follow the drift between topics' clocks.

        Returns
        -------
        list
            ``(stamp_s, {constraint: (r, e, level, fault, limit, tracked)})`` of each sample
            evaluated.

        """
        checked = self.check(readings)
        last = self.joiner.last_stamp_s
        result = self.joiner.add(stamp_s, checked, source)
        if result.refused == "stamp_backwards":
            self.restarted(last, stamp_s)
            result = self.joiner.add(stamp_s, checked, source)
        self.account(result, stamp_s, last, checked, received_s)
        frames = result.frames
        return [self._process(frame) for frame in frames] if frames else frames

    def check(self, readings: dict) -> dict:
        """Return ``readings`` with each non-finite or absurd value NaN, each counted."""
        checked = {}
        for signal, value in readings.items():
            if not math.isfinite(value):
                self._bad_reading[signal] = f"{signal} reading is {value}"
                self._problem(f"non_finite.{signal}", self._bad_reading[signal])
                value = math.nan
            elif abs(value) > ABSURD_LIMITS[signal]:
                self._bad_reading[signal] = (f"{signal} reading {value:g} {UNITS[signal]} is "
                                             f"beyond +-{ABSURD_LIMITS[signal]:g}")
                self._problem(f"absurd.{signal}", self._bad_reading[signal])
                value = math.nan
            checked[signal] = value
        return checked

    def restarted(self, last_s: float, stamp_s: float) -> None:
        """Count a stamp that went back from ``last_s`` to ``stamp_s`` [s]; restart filters."""
        self._problem("stamp_restarts", f"stamp went back from {last_s:.6f} s to "
                                        f"{stamp_s:.6f} s: restarted, warming up")
        self.monitor.restart_filters()

    def account(self, result, stamp_s: float, last_s, checked: dict,
                received_s: float) -> None:
        """Count what the joiner refused of one message; note the readings it took as fresh."""
        if result.refused == "zero_stamp":
            self._problem("zero_stamps", "message with a zero stamp")
        elif result.refused == "bad_stamp":
            self._problem("bad_stamps", f"message stamped {stamp_s!r}")
        elif result.refused == "repeated_stamp":
            self._problem("repeated_stamps", f"repeated stamp {stamp_s:.6f} s")
        elif result.refused == "late":
            self._problem("late_readings", f"late reading at {stamp_s:.6f} s (after "
                                           f"{last_s:.6f} s)")
        repeated = result.repeated
        if result.refused is None:
            # Only readings the joiner took count as fresh: a frozen or zero stamp goes stale.
            self.note_fresh([s for s in checked if s not in repeated], received_s)
        for signal in repeated:
            self._problem("repeated_stamps", f"{signal} repeated at stamp {stamp_s:.6f} s")

    def note_fresh(self, signals, received_s: float) -> None:
        """Note readings of ``signals`` the joiner took, received at ``received_s`` [s]."""
        row = self._received
        for s in signals:
            row[SIGNAL_COLUMN[s]] = received_s

    def received(self) -> dict:
        """Return signal -> when its last reading the joiner took was received [s]."""
        return {s: float(t) for s, t in zip(SIGNALS, self._received) if t > -math.inf}

    def note_missing(self, topic: str, why: str) -> None:
        """Count a message of ``topic`` that did not carry this joint's reading."""
        self._problem(f"missing.{topic}", f"{topic}: {why}")

    def _problem(self, counter: str, message: str) -> None:
        self.counters[counter] += 1
        self.last_problem = message

    def _process(self, frame) -> tuple:
        was = self.before(frame)
        return self.after(frame, self.monitor.step(frame.stamp_s, frame.values), was)

    def before(self, frame) -> list:
        """Count ``frame`` if incomplete; return the constraints latched before its sample."""
        return self.before_sample(len(frame.values))

    def before_sample(self, readings: int) -> list:
        """:meth:`before` for a frame of ``readings`` signals."""
        if readings < self._inputs:
            self.count_incomplete()
        was = [c for c, st in self._states if st.values[_LATCHED]]
        frozen = self.monitor.frozen
        if frozen is not None and frozen.fault:
            was.append(FROZEN)
        return was

    def count_incomplete(self) -> None:
        """Count a frame handed on without all the joint's signals."""
        self.counters["incomplete_frames"] += 1
        self._window.v[3] += 1.0

    def after(self, frame, out: dict, was: list) -> tuple:
        """
        Take what the monitor made of ``frame``'s sample: causes of new latches, the latest.

        Returns
        -------
        tuple
            ``(stamp_s, out)``.

        """
        return self.took(frame.stamp_s, out, was, frame.values)

    def took(self, stamp_s: float, out: dict, was: list, values) -> tuple:
        """
        :meth:`after` for the sample at ``stamp_s`` [s] of ``values``.

        ``values`` is the sample's readings (signal -> value), or a function returning them:
        they are looked at only when the sample latches a fault.
        """
        self.latch_check(stamp_s, out, was, values)
        latest, rows = self._latest, self._row
        for c, o in out.items():
            latest[rows[c], :6] = o
            latest[rows[c], 6] = 1.0
        self._window.add(stamp_s)
        return stamp_s, out

    def latch_check(self, stamp_s: float, out: dict, was: list, values) -> None:
        """
        Queue the faults the sample at ``stamp_s`` [s] latched, with their causes.

        ``out`` is what the monitor made of it, ``was`` what was latched before (the
        constraints and :data:`~..core.frozen.FROZEN`), ``values`` as for :meth:`took`.
        """
        channels = self.monitor.channels
        for c, o in out.items():
            if o[3] and c not in was and channels[c].state.latched:
                # Raised by this sample: if by a failed reading, say which and when.
                if callable(values):
                    values = values()
                bad = [s for s in channels[c].inputs
                       if s in values and math.isnan(values[s])]
                if bad:
                    self._cause[c] = "; ".join(
                        f"{self._bad_reading.get(s, f'{s} reading is nan')} at "
                        f"{stamp_s:.3f} s" for s in bad)
                self.latches.append((c, stamp_s))
        frozen = self.monitor.frozen
        if frozen is not None and FROZEN not in was and frozen.fault:
            self.latches.append((FROZEN, stamp_s))

    # ---------------------------------------------------------------------------------------

    def stale(self, constraint: str, now_s: float) -> list:
        """Return inputs of ``constraint`` not received within ``stale_timeout_s`` of ``now_s``."""
        limit = self.settings.stale_timeout_s
        # A signal never received is stale from the start: fail-safe until data arrives.
        row = self._received
        return [s for s in self.monitor.channels[constraint].inputs
                if now_s - row[SIGNAL_COLUMN[s]] > limit]

    def any_stale(self, now_s: float) -> bool:
        """Whether some enabled constraint has a stale input."""
        return any(self.stale(c, now_s) for c in self.monitor.channels)

    @property
    def fault(self) -> bool:
        """Whether a fault is raised on some constraint of this joint."""
        return self.monitor.fault

    def inherit(self, old: "JointSupervisor") -> None:
        """
        Take over the latched faults, counters, receive times and stamp joining of ``old``.

        ``old`` is the supervisor this one replaces after a parameter change; taking them over
        means that a change never clears a fault.
        """
        for c, ch in self.monitor.channels.items():
            prev = old.monitor.channels.get(c)
            if prev is not None and prev.state.latched:
                st, ps = ch.state, prev.state
                st.latched, st.first_violation_s, st.detection_s = True, ps.first_violation_s, \
                    ps.detection_s
                st.last_over_s = ps.last_over_s  # a reset hold counts from the real last
            if prev is not None and _evaluation(prev) == _evaluation(ch):
                # (a peak of the filtered residual is not one of a CUSUM's statistic)
                ch.state.peak, ch.state.peak_ratio = prev.state.peak, prev.state.peak_ratio
        fz, old_fz = self.monitor.frozen, old.monitor.frozen
        if fz is not None and old_fz is not None:
            # A sensor checked before and after keeps its run and its detector's state: a
            # change neither clears its fault nor lets a reset through while it is frozen.
            for f, (s, d) in enumerate(zip(fz.signals, fz.detectors)):
                if s in old_fz.signals:
                    g = old_fz.signals.index(s)
                    fz._st[4 * f:4 * f + 4] = old_fz._st[4 * g:4 * g + 4]
                    d.state.values[:] = old_fz.detectors[g].state.values
        if old.joiner.signals == self.joiner.signals:
            # The stamps and clocks it has followed stay true (old's joiner must be its own,
            # not a JoinGroup's: JoinGroup.detach first).
            self.joiner = old.joiner.copy()
        self.counters = old.counters
        self.last_problem = old.last_problem
        self._cause = {c: why for c, why in old._cause.items()
                       if c in self.monitor.channels and self.monitor.channels[c].state.latched}
        self._received[:] = old._received

    def clear_faults(self, isolation: bool = True) -> tuple[bool, str]:
        """Clear latched faults that are back under threshold (see JointMonitor.clear_faults)."""
        answer = self.monitor.clear_faults(isolation)
        self._cause = {c: why for c, why in self._cause.items()
                       if self.monitor.channels[c].state.latched}
        return answer

    def latched(self) -> set:
        """Return the constraints, and :data:`~..core.frozen.FROZEN`, with a fault latched."""
        out = {c for c, ch in self.monitor.channels.items() if ch.state.latched}
        if self.monitor.frozen is not None and self.monitor.frozen.fault:
            out.add(FROZEN)
        return out

    def latch_reason(self, constraint: str) -> str:
        """Say why ``constraint``'s fault is latched: the failed reading, or the residual."""
        if constraint == FROZEN:
            return self._frozen_reason()
        if constraint in self._cause:
            return self._cause[constraint]
        ch = self.monitor.channels[constraint]
        st = ch.state
        if ch.sequential is not None and ch.sequential.beside:
            return (f"filtered residual or CUSUM statistic above its limit since "
                    f"{_fmt(st.first_violation_s, '.6f')} s")
        if ch.sequential is not None:
            return (f"CUSUM statistic above h = {_fmt(ch.limit)} SD since "
                    f"{_fmt(st.first_violation_s, '.6f')} s")
        return (f"filtered residual above {_fmt(st.last_limit if ch.gain else ch.threshold)} "
                f"{RESIDUAL_UNITS[constraint]} since {_fmt(st.first_violation_s, '.6f')} s")

    def statuses(self, now_s: float, isolation: "Status | None" = None) -> list:
        """
        One :class:`Status` per enabled constraint; closes the rate and sync window.

        ``isolation``: the isolation's status as worked out already (where another thread
        runs the isolators), else :meth:`isolation_status` now.
        """
        rate, incomplete = self._window.close()
        out = []
        for c, ch in self.monitor.channels.items():
            unit = RESIDUAL_UNITS[c]
            st = ch.state
            r, e, level, fault, limit, tracked, given = self._latest[self._row[c]].tolist()
            if not given:
                limit = ch.limit
            level, fault = int(level), fault != 0.0
            # What e is: the filtered residual, or the CUSUM's statistic in healthy SDs.
            if ch.sequential is None:
                stat, e_unit, limit_key = "filtered_residual", unit, "threshold"
            elif ch.sequential.beside:  # the larger of the two ratios to their limits
                stat, e_unit, limit_key = "ratio_to_limit", "1", "threshold"
            else:
                stat, e_unit, limit_key = "cusum_statistic", "SD", "cusum_threshold"
            stale = self.stale(c, now_s)
            warming = level == Level.WARMUP or math.isnan(st.warmup_end_s)
            # The clock's rate, once known, is the driver's: lost messages do not lower it.
            clock = self.monitor.clock
            driver_rate = clock.rate_hz if clock.locked else rate
            rate_off = not math.isnan(driver_rate) and \
                abs(driver_rate - self.settings.sample_rate_hz) > RATE_TOLERANCE * \
                self.settings.sample_rate_hz
            if st.latched:
                health, msg = Health.ERROR, f"fault latched: {self.latch_reason(c)}"
            elif stale:
                health, msg = Health.STALE, (f"stale: no {', '.join(stale)} for more than "
                                             f"{self.settings.stale_timeout_s:g} s")
            elif level == Level.FAULT:
                health, msg = Health.WARN, "fault cleared by reset; waiting for the next sample"
            elif level == Level.WARN and not math.isnan(e):
                health, msg = Health.WARN, (
                    f"{stat.replace('_', ' ')} {_fmt(e)} {e_unit} above "
                    f"{self.settings.warn_fraction:g} x "
                    f"{ {'threshold': 'threshold', 'cusum_threshold': 'h'}[limit_key] }")
            elif level == Level.WARN:
                health, msg = Health.WARN, "invalid readings"
            elif warming:
                health, msg = Health.WARN, "warming up"
            elif ch.watches_range and not math.isnan(tracked):
                lo, hi = ch.generator.range_rad
                health, msg = Health.WARN, (
                    f"spring deflection {_fmt(tracked)} rad outside the calibrated range "
                    f"{lo:g} to {hi:g} rad: the characteristic is extrapolated, and the "
                    f"residual evaluated less the extrapolation's band")
            elif incomplete:
                health, msg = Health.WARN, f"inputs out of sync: {incomplete} incomplete frames"
            elif rate_off:
                health, msg = Health.WARN, (f"sample rate {driver_rate:.1f} Hz, nominal "
                                            f"{self.settings.sample_rate_hz:g} Hz")
            else:
                health, msg = Health.OK, "ok"
            if self.last_problem:
                msg += f"; last input problem: {self.last_problem}"
            values = [
                (f"{stat} [{e_unit}]", _fmt(e)),
                (f"residual [{unit}]", _fmt(r)),
                (f"{limit_key} [{e_unit}]", _fmt(limit)),
                (f"peak_since_reset [{e_unit}]", _fmt(st.peak)),
                ("latched", "true" if st.latched else "false"),
                ("first_violation_stamp [s]", _fmt(st.first_violation_s, ".6f")),
                ("detection_stamp [s]", _fmt(st.detection_s, ".6f")),
                ("warming_up", "true" if warming else "false"),
                ("warmup [s]", f"{ch.warmup_s:.3f}"),
                ("sample_rate [Hz]", _fmt(rate)),
                ("clock_rate [Hz]", _fmt(clock.rate_hz) if clock.locked else "nan"),
            ]
            if ch.sequential:
                values += [(f"threshold [{unit}]", f"{ch.threshold:g}"),
                           (f"cusum_sigma [{unit}]", f"{ch.sequential.sigma:g}")]
                if ch.sequential.beside:
                    values.append(("cusum_threshold [SD]", f"{ch.sequential.threshold:g}"))
                if ch.gain:  # the allowance's growth with the excitation
                    values.append((f"threshold_gain [{GAIN_UNITS[c]}]", f"{ch.gain:g}"))
            elif ch.gain:
                values += [(f"threshold_base [{unit}]", f"{ch.threshold:g}"),
                           (f"threshold_gain [{GAIN_UNITS[c]}]", f"{ch.gain:g}"),
                           ("peak_over_threshold", _fmt(st.peak_ratio))]
            if ch.watches_range:
                values += [("deflection_outside_range [rad]", _fmt(tracked)),
                           ("calibrated_range [rad]",
                            " to ".join(f"{a:g}" for a in ch.generator.range_rad))]
            values += [("count.bridged_samples", str(ch.bridged_samples)),
                       ("count.gap_restarts", str(ch.gap_restarts))]
            values += [(f"count.{k}", str(v)) for k, v in sorted(self.counters.items())]
            out.append(Status(self.name, c, health, msg, values))
            if ch.generator.tracker is not None:
                out.append(self._tracking_status(ch, tracked))
        if self.monitor.frozen is not None:
            out.append(self.frozen_status())
        out.append(self.isolation_status() if isolation is None else isolation)
        self.last_problem = ""  # each period's messages tell that period's input problems
        return out

    def _frozen_reason(self) -> str:
        fz = self.monitor.frozen
        return "; ".join(
            f"{s} reading frozen (more than {int(n)} repeats"
            + (f" while the spring relation moved it by more than {m:g} {UNITS[s]}" if m else "")
            + f") at {_fmt(d.state.detection_s, '.6f')} s"
            for s, d, n, m in zip(fz.signals, fz.detectors, fz.max_repeats, fz.motion)
            if d.state.latched)

    def frozen_status(self) -> Status:
        """
        Return the joint's frozen-reading check (:mod:`~sea_diagnostics.core.frozen`).

        ERROR naming the frozen sensors while their fault is latched, else OK; its values
        carry, per sensor checked, its repeats now, the most allowed and whether it latched.
        """
        fz = self.monitor.frozen
        if fz.fault:
            health, msg = Health.ERROR, f"fault latched: {self._frozen_reason()}"
        else:
            health, msg = Health.OK, "ok"
        values = [("frozen", ",".join(fz.frozen))]
        for s, d, n, m, tol in zip(fz.signals, fz.detectors, fz.max_repeats, fz.motion,
                                   fz.tolerance):
            values += [(f"repeats.{s}", str(fz.repeats[s])), (f"max_repeats.{s}", str(int(n))),
                       (f"latched.{s}", "true" if d.state.latched else "false")]
            if m:
                values.append((f"motion.{s} [{UNITS[s]}]", f"{m:g}"))
            if tol:
                values.append((f"tolerance.{s} [{UNITS[s]}]", f"{tol:g}"))
        return Status(self.name, FROZEN, health, msg, values)

    def isolation_status(self) -> Status:
        """
        Return the joint's isolation: which sensor's fault explains the raised faults.

        OK with no suspects while no fault is raised; ERROR naming the suspect, the ambiguity,
        or that no single sensor explains the residuals. Its values carry ``suspects`` and, per
        hypothesis, what the evidence said (:mod:`~sea_diagnostics.core.isolation`).
        """
        iso = self.monitor.isolator
        suspects = self.monitor.suspects
        if not iso.enabled:
            health, msg = Health.OK, "isolation off (isolation.enabled false)"
        elif not self.monitor.fault:
            health, msg = Health.OK, "no fault raised"
        elif self.monitor.frozen is not None and self.monitor.frozen.direct:
            health, msg = Health.ERROR, f"faulty sensor: {' and '.join(suspects)} (frozen)"
        elif len(suspects) == 1:
            health, msg = Health.ERROR, f"faulty sensor: {suspects[0]}"
        elif suspects:
            health, msg = Health.ERROR, f"ambiguous: {' or '.join(suspects)}"
        elif iso.active and not iso.explained:
            health, msg = Health.ERROR, ("no single sensor explains the faults: two faults, "
                                         "or a model or plant problem")
        else:
            health, msg = Health.ERROR, "fault raised; isolation has no evidence yet"
        values = [("suspects", ",".join(suspects))]
        for sig, ev in iso.evidence.items():
            values.append((f"hypothesis.{sig}", _verdict(ev, sig in suspects)))
            values.append((f"mismatch.{sig}", _fmt(ev.worst, ".3g")))
        return Status(self.name, "isolation", health, msg, values)

    def _tracking_status(self, ch, tracked: float) -> Status:
        """Return the tracked winding resistance's own status: ERROR outside its range."""
        tracker, nominal = ch.generator.tracker, self.joint.resistance
        low, high = nominal + tracker.low, nominal + tracker.high
        if math.isnan(tracked):
            health, msg = Health.WARN, "no estimate yet"
        elif not low <= tracked <= high:
            health, msg = Health.ERROR, (
                f"winding resistance {tracked:.4g} Ω outside its physical range "
                f"[{low:.4g}, {high:.4g}] Ω: the electrical model no longer holds")
        else:
            health, msg = Health.OK, "ok"
        values = [("winding_resistance [Ω]", _fmt(tracked)),
                  ("resistance_calibrated [Ω]", f"{nominal:g}"),
                  ("relative_change", _fmt(tracked / nominal - 1.0)),
                  ("range_low [Ω]", f"{low:.6g}"), ("range_high [Ω]", f"{high:.6g}"),
                  ("time_constant [s]", f"{self.joint.resistance_tracking_s:g}")]
        return Status(self.name, "winding_resistance", health, msg, values)


def _verdict(ev, suspected: bool) -> str:
    """Say what the evidence said of one hypothesis, for its KeyValue."""
    if not ev.rejected:
        return "suspect" if suspected else "not read by a constraint with a fault raised"
    at = f"rejected at {ev.rejected_s:.6f} s"
    if ev.by.startswith("structure:"):
        return f"{at}: {ev.by.split(':', 1)[1]} raised a fault and does not read it"
    if ev.by.startswith("invalid:"):
        return f"{at}: {ev.by.split(':', 1)[1]} read invalid"
    return f"{at}: the {ev.by} residual contradicts it"


class _RateWindow:
    """
    Frames and stamp span since the last diagnostics, for the measured sample rate.

    Kept in ``v``: [first stamp, last stamp, frames, incomplete frames], an array that a
    :class:`~.group.JoinGroup` makes a row of its own (it adds its frames to all at once).
    """

    FIRST, LAST, COUNT, INCOMPLETE = range(4)

    def __init__(self):
        self.v = np.array([math.nan, math.nan, 0.0, 0.0])

    @property
    def incomplete(self) -> int:
        """Return the incomplete frames of the window."""
        return int(self.v[3])

    def add(self, stamp_s: float) -> None:
        v = self.v
        if v[2] == 0.0:
            v[0] = stamp_s
        v[1] = stamp_s
        v[2] += 1.0

    def close(self) -> tuple[float, int]:
        first, last, count, incomplete = self.v.tolist()
        span = last - first
        rate = (count - 1) / span if count > 1 and span > 0 else math.nan
        self.v[:] = (math.nan, math.nan, 0.0, 0.0)
        return rate, int(incomplete)


class Decimator:
    """Say which samples go to ``~/residuals``: every n-th one that evaluated something."""

    def __init__(self):
        self.count = 0

    def due(self, n: int, evaluated) -> bool:
        """
        Count one sample; say whether it is the n-th (then count afresh).

        ``evaluated``: whether the sample evaluated a constraint, or a function saying it,
        asked only from the n-th sample on (a sample that evaluated none is not published).
        """
        self.count += 1
        if self.count < n or not (evaluated() if callable(evaluated) else evaluated):
            return False
        self.count = 0
        return True


def _evaluation(channel) -> str:
    """Return how a channel evaluates its residual: lowpass, cusum or both."""
    seq = channel.sequential
    return "lowpass" if seq is None else ("both" if seq.beside else "cusum")
