"""
Threshold detector with warm-up, warn band, minimum violation time, latch and reset.

The detector works on chunks of samples with vectorised numpy operations and carries its state
from one chunk to the next, so that one sample at a time, chunks of any size, and one whole array
give the same decisions.

Rules, for each sample ``k`` with stamp ``t[k]`` [s] and filtered residual ``e[k]``:

- before ``warmup_end = t_start + warmup_s`` the sample is in warm-up: no threshold decision.
  ``t_start`` is the first sample with valid inputs, or the stamp given to
  :meth:`Detector.start_warmup` (when the filters restart after invalid readings);
- the sample is *over* when it is past warm-up and ``e > threshold`` (the paper prints ``<=`` in
  eqs. (12)-(14); it means a violation when the filtered residual exceeds the threshold), or when
  its inputs were invalid (non-finite readings count at once, even during warm-up). The
  threshold is fixed, or given per sample (a limit that scales with the excitation,
  :mod:`.evaluation`); a sample past warm-up may also be *forced* over (a tracked model
  parameter outside its physical range, :mod:`.tracking`);
- a fault is raised when the current run of *over* samples has lasted ``min_violation_s``
  (``0`` raises on the first sample over);
- with ``latch`` the fault stays raised until :meth:`Detector.clear_fault`, otherwise it
  clears on the first sample that is not over.

Verbs (the same across the package): :meth:`~Detector.restart` forgets everything, latched
faults included; :meth:`~Detector.restart_warmup` forgets the timeline when the filters
restart, keeping a latched fault; :meth:`~Detector.clear_fault` clears a latched fault.
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Decisions", "Detector", "DetectorState", "Level", "STATE_INDEX"]


class Level(enum.IntEnum):
    """Decision of one sample. The ROS node maps these to DiagnosticStatus levels."""

    OK = 0
    WARN = 1
    FAULT = 2
    WARMUP = 3


# Stamps are multiples of the sample period in floating point; a run that has lasted
# min_violation_s up to rounding must count.
_TIME_EPS_S = 1e-9


_STATE_FIELDS = ("warmup_end_s", "last_over", "run_start_s", "latched", "first_violation_s",
                 "detection_s", "peak", "peak_ratio", "last_e", "last_limit", "last_forced",
                 "last_invalid", "last_t", "last_over_s")
_FLAGS = frozenset({"last_over", "latched", "last_forced", "last_invalid"})
STATE_INDEX = {f: i for i, f in enumerate(_STATE_FIELDS)}
"""Index of each :class:`DetectorState` field in its :attr:`~DetectorState.values`."""
_DEFAULTS = np.array([0.0 if f in _FLAGS else math.nan for f in _STATE_FIELDS])


def _field(index: int, flag: bool) -> property:
    if flag:
        return property(lambda self: bool(self.values[index]),
                        lambda self, v: self.values.__setitem__(index, float(bool(v))))
    return property(lambda self: float(self.values[index]),
                    lambda self, v: self.values.__setitem__(index, v))


class DetectorState:
    """
    State carried between chunks. Times are sample stamps [s]; ``nan`` means none yet.

    The fields (``warmup_end_s``, ``last_over``, ``run_start_s``, ``latched``,
    ``first_violation_s``, ``detection_s``, ``peak``, ``peak_ratio``, ``last_e``,
    ``last_limit``, ``last_forced``, ``last_invalid``, ``last_t``, ``last_over_s``) are views
    of one float array, :attr:`values` (flags as 0 or 1), in that order, so that the compiled
    step (:mod:`~.kernel`) and this object share one state.
    """

    __slots__ = ("values",)

    def __init__(self):
        self.values = _DEFAULTS.copy()

    def reset(self) -> None:
        """Return every field to its start: nothing seen, nothing latched."""
        self.values[:] = _DEFAULTS


for _i, _name in enumerate(_STATE_FIELDS):
    setattr(DetectorState, _name, _field(_i, _name in _FLAGS))
del _i, _name


@dataclass
class Decisions:
    """Per-sample output of :meth:`Detector.process`, arrays of shape (n,)."""

    level: np.ndarray
    fault: np.ndarray


class Detector:
    """
    Decides, sample by sample, whether one constraint is violated.

    Parameters
    ----------
    threshold : float
        Violation threshold on the filtered residual, in the residual's unit (> 0).
    warn_fraction : float
        WARN above ``warn_fraction * threshold``, in (0, 1].
    min_violation_s : float
        Time a violation must last before a fault [s], >= 0.
    latch : bool
        Keep a raised fault until :meth:`clear_fault`.
    warmup_s : float
        Time after the first sample during which no threshold decision is made [s], >= 0.
    reset_hold_s : float
        How long the filtered residual must have stayed under threshold (and the inputs
        valid, past warm-up) before :meth:`clear_fault` clears a latched fault [s], >= 0.

    """

    def __init__(self, threshold: float, warn_fraction: float, min_violation_s: float,
                 latch: bool, warmup_s: float, reset_hold_s: float = 0.0):
        self.threshold = float(threshold)
        self.warn_fraction = float(warn_fraction)
        self.min_violation_s = float(min_violation_s)
        self.latch = bool(latch)
        self.warmup_s = float(warmup_s)
        self.reset_hold_s = float(reset_hold_s)
        self.state = DetectorState()
        self.what = "filtered residual"
        """What ``e`` is, for the reasons :meth:`clear_fault` gives."""

    def restart(self) -> None:
        """Forget everything, latched faults included; the next sample starts a warm-up."""
        self.state.reset()

    def process(self, t: np.ndarray, e: np.ndarray, invalid: np.ndarray, limit=None,
                forced=None) -> Decisions:
        """
        Decide a chunk.

        Parameters
        ----------
        t : ndarray, shape (n,)
            Sample stamps [s], increasing.
        e : ndarray, shape (n,)
            Filtered residual magnitudes; ignored where ``invalid``.
        invalid : ndarray of bool, shape (n,)
            Samples whose inputs were not all finite.
        limit : ndarray, shape (n,), optional
            Threshold of each sample; :attr:`threshold` when not given.
        forced : ndarray of bool, shape (n,), optional
            Samples over whatever ``e`` is, once past warm-up.

        Returns
        -------
        Decisions

        """
        st = self.state
        n = t.size
        if n == 0:
            return Decisions(np.zeros(0, dtype=np.int8), np.zeros(0, dtype=bool))
        if limit is None:
            limit = np.full(n, self.threshold)
        if forced is None:
            forced = np.zeros(n, dtype=bool)
        if math.isnan(st.warmup_end_s) and not invalid.all():
            self.start_warmup(float(t[np.argmax(~invalid)]))
        warm = t >= st.warmup_end_s  # all False while warmup_end_s is NaN
        with np.errstate(invalid="ignore"):
            above = (e > limit) | forced
            warn = e > self.warn_fraction * limit
        over = (warm & above) | invalid

        # Start stamp of the run of over-samples each sample belongs to.
        prev_over = np.empty(n, dtype=bool)
        prev_over[0] = st.last_over
        prev_over[1:] = over[:-1]
        starts = over & ~prev_over
        idx = np.maximum.accumulate(np.where(starts, np.arange(n), -1))
        run_start = np.where(idx >= 0, t[np.maximum(idx, 0)], st.run_start_s)
        run_start = np.where(over, run_start, np.nan)
        with np.errstate(invalid="ignore"):
            fault_now = over & (t - run_start >= self.min_violation_s - _TIME_EPS_S)

        if self.latch:
            fault = np.logical_or.accumulate(fault_now) | st.latched
        else:
            fault = fault_now
        if math.isnan(st.detection_s) and fault_now.any():
            k = int(np.argmax(fault_now))
            st.detection_s = float(t[k])
            st.first_violation_s = float(run_start[k])

        # An invalid reading is never OK, even while min_violation_s has not yet elapsed.
        level = np.select([fault, invalid, ~warm, warn],
                          [Level.FAULT, Level.WARN, Level.WARMUP, Level.WARN],
                          Level.OK).astype(np.int8)

        counted = warm & ~invalid
        if counted.any():
            chunk_peak = float(np.max(e[counted]))
            st.peak = chunk_peak if math.isnan(st.peak) else max(st.peak, chunk_peak)
            with np.errstate(invalid="ignore", divide="ignore"):  # a limit of 0 (probes)
                ratio = float(np.max(e[counted] / limit[counted]))
            st.peak_ratio = ratio if math.isnan(st.peak_ratio) else max(st.peak_ratio, ratio)
        st.last_over = bool(over[-1])
        if over.any():
            st.last_over_s = float(t[n - 1 - int(np.argmax(over[::-1]))])
        st.run_start_s = float(run_start[-1])
        st.latched = bool(fault[-1])
        st.last_e = float(e[-1])
        st.last_limit = float(limit[-1])
        st.last_forced = bool(forced[-1])
        st.last_invalid = bool(invalid[-1])
        st.last_t = float(t[-1])
        return Decisions(level=level, fault=fault)

    def step(self, t: float, e: float, invalid: bool, limit: float = None,
             forced: bool = False) -> tuple[int, bool]:
        """
        Decide one sample: the rules of :meth:`process` in scalar form, for streaming.

        ``limit`` is the sample's threshold (:attr:`threshold` when ``None``).

        Returns
        -------
        level : int
            A :class:`Level`.
        fault : bool

        """
        values = self.state.values
        (warmup_end, last_over, run_start, latched, first_violation, detection, peak,
         peak_ratio, _, _, _, _, _, last_over_s) = values.tolist()
        if limit is None:
            limit = self.threshold
        if not invalid and math.isnan(warmup_end):
            warmup_end = t + self.warmup_s
        warm = t >= warmup_end
        over = (warm and (e > limit or forced)) or invalid
        if over:
            if not last_over:
                run_start = t
            fault_now = t - run_start >= self.min_violation_s - _TIME_EPS_S
        else:
            run_start = math.nan
            fault_now = False
        fault = (fault_now or bool(latched)) if self.latch else fault_now
        if fault_now and math.isnan(detection):
            detection = t
            first_violation = run_start
        if fault:
            level = Level.FAULT
        elif invalid:
            level = Level.WARN
        elif not warm:
            level = Level.WARMUP
        elif e > self.warn_fraction * limit:
            level = Level.WARN
        else:
            level = Level.OK
        if warm and not invalid:
            if not e <= peak:  # also when peak is NaN
                peak = e
            if limit > 0.0 and not e / limit <= peak_ratio:
                peak_ratio = e / limit
        if over:
            last_over_s = t
        values[:] = (warmup_end, float(over), run_start, float(fault), first_violation,
                     detection, peak, peak_ratio, e, limit, float(forced), float(invalid), t,
                     last_over_s)
        return level, fault

    def restart_warmup(self) -> None:
        """
        Forget the timeline (current run, warm-up) because the filters restart.

        A latched fault, its stamps and the peak are kept; the next valid sample starts a
        warm-up.
        """
        st = self.state
        st.last_over = False
        st.run_start_s = math.nan
        st.warmup_end_s = math.nan

    def start_warmup(self, t_s: float) -> None:
        """Begin a warm-up at stamp ``t_s`` [s], keeping any latched fault."""
        self.state.warmup_end_s = t_s + self.warmup_s

    def clear_fault(self) -> tuple[bool, str]:
        """
        Clear a latched fault if the last sample is no longer over threshold.

        Returns
        -------
        success : bool
        reason : str
            Why the reset was refused, or what was cleared.

        """
        st = self.state
        if st.last_invalid:
            return False, "inputs still invalid (non-finite readings)"
        if st.last_forced:
            return False, "a tracked model parameter is still outside its physical range"
        limit = self.threshold if math.isnan(st.last_limit) else st.last_limit
        if st.last_over or st.last_e > limit:
            return False, (f"{self.what} {st.last_e:.6g} still above threshold "
                           f"{limit:.6g}")
        if st.latched and not st.last_t >= st.warmup_end_s:
            # The filters are not settled yet, so "under threshold" means nothing.
            return False, "still warming up; the fault can be reset once decisions resume"
        # Under threshold since the last sample over it, or since decisions resumed.
        since = max(x for x in (st.last_over_s, st.warmup_end_s, -math.inf)
                    if not math.isnan(x))
        if st.latched and self.reset_hold_s > 0.0 and \
                not st.last_t - since >= self.reset_hold_s - _TIME_EPS_S:
            return False, (f"under threshold for {st.last_t - since:.3f} s only; reset_hold_s "
                           f"asks {self.reset_hold_s:g} s")
        was = st.latched
        st.latched = False
        st.first_violation_s = math.nan
        st.detection_s = math.nan
        st.peak = math.nan
        st.peak_ratio = math.nan
        st.run_start_s = math.nan
        return True, "fault cleared" if was else "no fault latched"
