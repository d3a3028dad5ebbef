"""
Frozen readings: a sensor whose reading stops changing while the physics says it must move.

A sensor that stops updating (a hung driver republishing its last value, a stuck ADC, a
broken encoder track) repeats its reading bit for bit. The constraints see it only as the
true signal moves away from the frozen value, slowly where it moves slowly (a stuck torque
sensor took 0.2-0.66 s). This check looks at the reading itself (``docs/method.md``, Frozen
readings). For each sensor ``s`` with ``frozen.max_repeats.<s>`` = ``N_s`` > 0:

* ``repeats``: how many samples in a row equal the one before, or are within
  ``frozen.tolerance.<s>`` of it (0 where the reading changed;
  a non-finite reading breaks a run, being the constraints' invalid input, and so does a gap
  of more than ``max_bridged_gap_s``, after which the constraints' filters restart too);
* the run counts only while the physics says that ``s`` moved: for ``theta_m``, ``theta_l``
  and ``tau_sea`` with ``frozen.motion.<s>`` = ``M_s`` > 0, the value the spring relation
  gives ``s`` from the two other readings (``theta_m = G_r (theta_l + tau_sea / K_eq)``,
  ``theta_l = theta_m / G_r - tau_sea / K_eq``, ``tau_sea = K_eq (theta_m / G_r - theta_l)``;
  without a spring, ``theta_m = G_r theta_l``), smoothed over :data:`SMOOTH_S`, must have moved
  by more than ``M_s`` since the reading last changed. A quantised encoder legitimately reads
  one value while its joint is at rest, and then the value it is implied to have stays within
  the noise, under ``M_s``. With ``M_s`` = 0 (and always for ``i_m`` and ``v_m``) the repeats
  count alone: for a reading whose noise makes a healthy run of ``N_s`` repeats improbable.
* more than ``N_s`` repeats that count is a fault of ``s``, decided by a
  :class:`~.detector.Detector` per sensor (threshold ``N_s``, no minimum violation time and no
  warm-up: the repeats are the persistence), which latches and resets as the constraints do.
  A sensor frozen without a gate is named the culprit outright; a gated one is a suspect
  beside the isolation's (:attr:`FrozenReadings.direct`).

``sea-diagnostics calibrate`` sets ``N_s`` and ``M_s`` from healthy data. Chunks of any size
give the same answers, and :meth:`FrozenReadings.step` those of :meth:`FrozenReadings.process`.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy.signal import lfilter

from .detector import Detector
from .params import JointParams, MonitorSettings
from .signals import SENSORS

__all__ = ["FROZEN", "FrozenOutput", "FrozenReadings", "IMPLIED", "SMOOTH_S", "implied",
           "repeats_of", "smooth", "smoothing_gain"]

FROZEN = "frozen_sensor"
"""The check's name in diagnostics and resets (``sea_monitor: <joint>/frozen_sensor``)."""

SMOOTH_S = 0.005
"""Time constant of the first-order smoothing of an implied value [s]: a few samples, so
that one noisy sample of the two readings it comes from does not look like motion."""
IMPLIED = ("theta_m", "theta_l", "tau_sea")
"""The sensors the spring relation gives a value to from the other two."""


def implied(signal: str, x: Mapping, g_r: float, inv_k: float):
    """
    Return the value the spring relation gives ``signal`` from the other two readings.

    Parameters
    ----------
    signal : str
        One of :data:`IMPLIED`.
    x : Mapping
        ``theta_m``, ``theta_l`` [rad] and ``tau_sea`` [N·m] (those read), floats or arrays.
    g_r : float
        Gear ratio.
    inv_k : float
        ``1 / K_eq`` [rad/(N·m)]; 0 for a rigid joint (no ``tau_sea`` term).

    """
    if signal == "theta_m":
        return g_r * (x["theta_l"] + x["tau_sea"] * inv_k) if inv_k else g_r * x["theta_l"]
    if signal == "theta_l":
        return x["theta_m"] / g_r - x["tau_sea"] * inv_k if inv_k else x["theta_m"] / g_r
    return (x["theta_m"] / g_r - x["theta_l"]) / inv_k


def smoothing_gain(fs: float) -> float:
    """Return the gain ``a`` of the first-order smoothing over :data:`SMOOTH_S` at ``fs`` [Hz]."""
    return -math.expm1(-1.0 / (SMOOTH_S * fs))


def repeats_of(y: np.ndarray, last: float = math.nan, carried: float = 0.0,
               breaks=None, tolerance: float = 0.0) -> tuple:
    """
    Return how many samples in a row repeat the one before, and where each run began.

    A sample repeats the one before when it is within ``tolerance`` of it (0: equal).

    Parameters
    ----------
    y : ndarray, shape (n,)
        Readings.
    last : float
        The reading before ``y[0]`` (NaN: none).
    carried : float
        The repeats at that reading.
    breaks : ndarray of bool, shape (n,), optional
        Samples that begin a run whatever they read (after a gap).
    tolerance : float
        How far a reading may be from the one before and still repeat it, >= 0.

    Returns
    -------
    repeats : ndarray of float, shape (n,)
    since : ndarray of int, shape (n,)
        Index of the sample each run began at (where the reading last changed); -1 where
        the run began before ``y``.

    """
    idx = np.arange(y.size)
    # A non-finite reading is the constraints' invalid input: it never repeats.
    with np.errstate(invalid="ignore"):  # inf - inf
        changed = ~(np.abs(y - np.concatenate([[last], y[:-1]])) <= tolerance) | ~np.isfinite(y)
    if breaks is not None:
        changed |= breaks
    since = np.maximum.accumulate(np.where(changed, idx, -1))
    return np.where(since >= 0, idx - since, carried + idx + 1).astype(float), since


def smooth(u: np.ndarray, a: float, y0: float = math.nan, breaks=None) -> tuple:
    """
    First-order smoothing ``y[k] = a u[k] + (1 - a) y[k - 1]`` of ``u``, shape (n,), from ``y0``.

    From ``u``'s first value when ``y0`` is NaN; a non-finite sample gives NaN, and the next
    finite one starts afresh, as does a sample of ``breaks`` (shape (n,), optional). Returns
    ``(y, the state to continue from)``.
    """
    c = 1.0 - a
    y = np.full(u.size, math.nan)
    ok = np.isfinite(u)
    starts = ok & ~np.concatenate([[False], ok[:-1]])
    if breaks is not None:
        starts |= ok & breaks
    stops = np.flatnonzero(~ok)
    for lo in np.flatnonzero(starts):
        later = np.flatnonzero(starts[lo + 1:])
        hi = lo + 1 + int(later[0]) if later.size else u.size
        bad = stops[(stops > lo) & (stops < hi)]
        hi = int(bad[0]) if bad.size else hi
        prev = y0 if lo == 0 and not math.isnan(y0) and not (breaks is not None and breaks[0]) \
            else u[lo]
        y[lo:hi] = lfilter([a], [1.0, -c], u[lo:hi], zi=[c * prev])[0]
    return y, (y[-1] if u.size and ok[-1] else (y0 if not u.size else math.nan))


@dataclass
class FrozenOutput:
    """
    Per sample of a chunk and per checked sensor: arrays of shape (sensors, n).

    Attributes
    ----------
    signals : tuple of str
        The sensors checked, in :data:`~.signals.SENSORS` order (the rows).
    repeats : ndarray
        The repeats that count (0 where the implied value has not moved).
    level : ndarray of int8
    fault : ndarray of bool

    """

    signals: tuple
    repeats: np.ndarray
    level: np.ndarray
    fault: np.ndarray

    @classmethod
    def concatenate(cls, parts: list["FrozenOutput"]) -> "FrozenOutput":
        """Join chunks' outputs along time."""
        return cls(parts[0].signals, *(np.concatenate([getattr(p, k) for p in parts], axis=1)
                                       for k in ("repeats", "level", "fault")))


class FrozenReadings:
    """
    The frozen-reading check of one joint's sensors, with explicit state.

    Parameters
    ----------
    joint : JointParams
        ``frozen.max_repeats.<s>`` and ``frozen.motion.<s>``; the gear ratio and ``K_eq``.
    settings : MonitorSettings

    """

    def __init__(self, joint: JointParams, settings: MonitorSettings):
        limits = joint.frozen_max_repeats
        motion = joint.frozen_motion
        self.signals = tuple(s for s in SENSORS if limits[s] > 0)
        self.max_repeats = np.array([float(limits[s]) for s in self.signals])
        self.motion = np.array([motion[s] for s in self.signals])
        self.tolerance = np.array([joint.frozen_tolerance[s] for s in self.signals])
        self._tol = self.tolerance.tolist()
        self._g_r = joint.gear_ratio
        self._inv_k = 0.0 if joint.transmission == "rigid" else 1.0 / joint.k_eq
        needs = set(self.signals)
        for s, m in zip(self.signals, self.motion):
            if m > 0.0:
                needs |= {o for o in IMPLIED if o != s and (self._inv_k or o != "tau_sea")}
        self.inputs = tuple(s for s in SENSORS if s in needs)
        self.input_set = frozenset(self.inputs)
        self._a = smoothing_gain(settings.sample_rate_hz)
        self._max_gap = round(settings.max_bridged_gap_s * settings.sample_rate_hz)
        self._c = 1.0 - self._a
        self.detectors = [Detector(float(n), 1.0, 0.0, settings.latch_faults, 0.0,
                                   settings.reset_hold_s) for n in self.max_repeats]
        # Per sensor: [last reading, repeats, smoothed implied value (NaN: not started),
        # that value when the reading last changed]; one flat array (shared with the
        # compiled step, kernel.py), read as rows.
        self._st = np.full(4 * len(self.signals), math.nan)
        self.restart()

    def restart(self) -> None:
        """Forget the runs and the latched faults."""
        self.restart_runs()
        for d in self.detectors:
            d.restart()

    def restart_runs(self) -> None:
        """Forget the runs (a publisher restarted), keeping latched faults."""
        self._st[:] = math.nan
        self._st[1::4] = 0.0

    @property
    def fault(self) -> bool:
        """Whether some sensor's frozen fault is raised (latched)."""
        return any(d.state.latched for d in self.detectors)

    @property
    def frozen(self) -> tuple:
        """Return the sensors whose frozen fault is raised, in :data:`~.signals.SENSORS` order."""
        return tuple(s for s, d in zip(self.signals, self.detectors) if d.state.latched)

    @property
    def direct(self) -> tuple:
        """
        Return the frozen sensors whose own reading is the evidence (no motion gate).

        A gated sensor's evidence is that the spring relation moved while its reading held;
        a fault of one of the two other readings moves that relation too (a step of
        ``theta_l`` at rest looks like ``theta_m`` frozen), so it names a suspect, not the
        culprit.
        """
        return tuple(s for s, d, m in zip(self.signals, self.detectors, self.motion)
                     if d.state.latched and m == 0.0)

    @property
    def repeats(self) -> dict:
        """Sensor -> the repeats of its current run [samples]."""
        return {s: int(r) for s, r in zip(self.signals, self._st[1::4])}

    def clear_faults(self) -> list:
        """
        Clear the latched faults of sensors whose last sample was not frozen.

        A motion-gated sensor (``frozen.motion``) whose reading still repeats while the joint
        rests counts as not frozen there: its fault can be cleared, and comes back once the
        joint moves. ``reset_hold_s`` holds as for the constraints.

        Returns
        -------
        list of str
            One refusal per sensor whose fault stays.

        """
        refusals = []
        for s, d, n in zip(self.signals, self.detectors, self.max_repeats):
            if d.state.last_over:
                refusals.append(f"{s} is still frozen ({int(d.state.last_e)} repeats, more "
                                f"than {int(n)})")
                continue
            ok, why = d.clear_fault()
            if not ok:
                refusals.append(f"{s}: {why.replace('filtered residual', 'repeats')}")
        return refusals

    def process(self, t, signals: Mapping, steps=None) -> FrozenOutput:
        """
        Check a chunk.

        Parameters
        ----------
        t : array_like, shape (n,)
            Stamps [s].
        signals : Mapping[str, array_like]
            At least :attr:`inputs`, each shape (n,).
        steps : ndarray of int, shape (n,), optional
            Samples on from the previous stamp (the joint's sample clock): after a gap of
            more than ``max_bridged_gap_s`` the runs begin afresh, as the constraints'
            filters do.

        """
        t = np.atleast_1d(np.asarray(t, dtype=float))
        x = {s: np.atleast_1d(np.asarray(signals[s], dtype=float)) for s in self.inputs}
        n, k = t.size, len(self.signals)
        out = FrozenOutput(self.signals, np.zeros((k, n)), np.zeros((k, n), np.int8),
                           np.zeros((k, n), bool))
        if n == 0:
            return out
        gap = None if steps is None else np.asarray(steps) > self._max_gap + 1
        for row, s in enumerate(self.signals):
            st = self._st[4 * row:4 * row + 4]
            y = x[s]
            repeats, since = repeats_of(y, st[0], st[1], gap, self.tolerance[row])
            if self.motion[row] > 0.0:
                sm, st[2] = smooth(implied(s, x, self._g_r, self._inv_k), self._a, st[2],
                                   gap)
                ref = np.where(since >= 0, sm[np.maximum(since, 0)], st[3])
                counts = np.abs(sm - ref) > self.motion[row]
                st[3] = ref[-1]
            else:
                counts = np.ones(n, bool)
            out.repeats[row] = np.where(counts, repeats, 0.0)
            st[0], st[1] = y[-1], repeats[-1]
            d = self.detectors[row].process(t, out.repeats[row], np.zeros(n, bool),
                                            np.full(n, self.max_repeats[row]))
            out.level[row], out.fault[row] = d.level, d.fault
        return out

    def step(self, t: float, values: Mapping, steps: int = 1) -> list:
        """
        Check one sample: the rules of :meth:`process` in scalar form, for streaming.

        ``steps``: samples on from the previous stamp, as :meth:`process` takes them.

        Returns
        -------
        list of (int, int, bool)
            Per sensor of :attr:`signals`: the repeats that count, level, fault.

        """
        out = []
        gap = steps > self._max_gap + 1
        for row, s in enumerate(self.signals):
            st = self._st[4 * row:4 * row + 4]
            if gap:  # the run and the smoothing begin afresh
                st[0] = st[2] = math.nan
            y = float(values[s])
            if abs(y - st[0]) <= self._tol[row] and math.isfinite(y):
                st[1] += 1.0
            else:
                st[1] = 0.0
            st[0] = y
            counts = True
            if self.motion[row] > 0.0:
                u = float(implied(s, values, self._g_r, self._inv_k))
                if math.isfinite(u):
                    prev = st[2] if not math.isnan(st[2]) else u
                    st[2] = self._a * u + self._c * prev
                else:
                    st[2] = math.nan
                if st[1] == 0.0:
                    st[3] = st[2]
                counts = abs(st[2] - st[3]) > self.motion[row]
            e = st[1] if counts else 0.0
            level, fault = self.detectors[row].step(t, e, False, self.max_repeats[row])
            out.append((int(e), level, fault))
        return out
