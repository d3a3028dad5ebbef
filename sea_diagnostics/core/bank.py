"""
Several joints' monitors stepped at one stamp in one compiled call.

The joints of a robot complete a frame together (one stamp for all). :class:`MonitorBank`
packs their monitors into one state vector (:func:`~.kernel.pack_many`) and runs the compiled
step over all of them in one call (:func:`~.kernel.step_joints`), so a frame costs one call
from Python, not one per joint. Each monitor keeps its own :meth:`~.monitor.JointMonitor.step`
on the same state, and the objects still take the samples the compiled step refuses: the
answers are those of :meth:`~.monitor.JointMonitor.step` for each joint.
"""
from __future__ import annotations

import math

import numpy as np

from . import kernel
from .detector import STATE_INDEX
from .frozen import FROZEN

__all__ = ["MonitorBank", "row"]

_LATCHED = STATE_INDEX["latched"]


def row(columns, k: int) -> dict:
    """Return monitor ``k``'s readings (signal -> value) of ``columns`` (signal -> values)."""
    return {s: x[k] for s, x in columns.items()}


class MonitorBank:
    """
    Joint monitors stepped together.

    Parameters
    ----------
    monitors : sequence of JointMonitor
        Their isolators' buffers must be of one size (one configuration's settings); otherwise,
        or without the compiled step, each monitor steps alone.

    """

    def __init__(self, monitors, latest=None, windows=None):
        self.monitors = list(monitors)
        self._packed = None
        ok = self.monitors and all(m._packed is not None for m in self.monitors)
        if ok and len({m.isolator._ring._size for m in self.monitors}) == 1:
            self._packed = kernel.pack_many(self.monitors)
            n_in = max(len(m.inputs) for m in self.monitors)
            n = len(self.monitors)
            self._x = np.zeros((n, n_in))
            self._have = np.ones((n, n_in), dtype=np.uint8)
            self._partial = [False] * n  # whether a row of _have has zeros
            self._quiet = np.full(n, -1, dtype=np.int64)
            self._codes = np.zeros(n, dtype=np.int64)
            # each isolator's quiet as last known (0 until looked at: always right)
            self._quiet_known = np.zeros(n, dtype=np.int64)
        n = len(self.monitors)
        self.out = np.zeros((n, max((m.out_rows for m in self.monitors), default=0), 7))
        # the records step_frame keeps (the caller's arrays, if it gave them)
        self.latest = np.zeros((n, max((len(m.channels) for m in self.monitors), default=0),
                                7)) if latest is None else latest
        self.windows = np.zeros((n, 4)) if windows is None else windows
        self._nan = [math.nan] * n
        # Every detector's state, per monitor its channels' then its frozen check's (the
        # order in which the compiled frame keeps their latched flags), and where each
        # monitor's begin.
        self._latch_states = [[ch.state for ch in m.channels.values()]
                              + ([d.state for d in m.frozen.detectors] if m.frozen else [])
                              for m in self.monitors]
        self._latch_at = np.cumsum([0] + [len(st) for st in self._latch_states]).tolist()
        self.latched_before = self._latched()
        # One order of inputs for all: a frame's readings go in by column (step_frame).
        orders = {m.inputs for m in self.monitors}
        self.inputs = orders.pop() if len(orders) == 1 else None
        self._have_cols = None  # the inputs given in the last step_frame, as a tuple
        self._isolate = []  # (monitor, stamp, its rows, its readings) for finish()
        self._busy = [0] * n  # per monitor, samples handed over and not yet settled
        self.await_handed_over = None
        """Set by an owner that hands the isolators' work to another thread
        (:meth:`hand_over`): called with no argument, it returns once all of it is settled.
        The bank calls it before it uses an isolator itself while some is not."""
        self._all_given = (True,) * len(self.inputs or ())
        self._input_set = frozenset(self.inputs or ())
        self._step = self._frame = None

    def step(self, t: float, samples) -> list:
        """
        One stamp of the monitors given a sample.

        Parameters
        ----------
        t : float
            Stamp [s].
        samples : sequence
            Per monitor, its readings (signal -> value, as
            :meth:`~.monitor.JointMonitor.step` takes them), or None for no sample.

        Returns
        -------
        list
            Per monitor, what :meth:`~.monitor.JointMonitor.step` returns, or None.

        """
        self._settled()
        if self._packed is None or (self._step is None and not self._compile()):
            return [None if v is None else m.step(t, v) for m, v in zip(self.monitors, samples)]
        x, have, quiet = self._x, self._have, self._quiet
        for j, (m, values) in enumerate(zip(self.monitors, samples)):
            if values is None:
                quiet[j] = -1
                continue
            self._partial[j] = m.fill_inputs(values, x[j], have[j], self._partial[j])
            quiet[j] = m.isolation_quiet()
        self._have_cols = None  # rows of ``have`` written here: step_frame rewrites them
        self._quiet_known[:] = 0  # (looked at afresh here; see step_frame)
        S, P, G, starts, rings = self._packed
        self._step(S, P, G, starts, rings, float(t), x, have, quiet, self.out, self._codes)
        result = []
        for j, (m, values, code) in enumerate(zip(self.monitors, samples,
                                                  self._codes.tolist())):
            if code < 0:
                result.append(None)
            elif code == 1:
                result.append(m._step_objects(t, values))
            else:
                result.append(m.compiled_outputs(t, values, self.out[j].tolist(), code))
        return result

    def step_frame(self, t: float, columns, slots, every: bool = False,
                   defer: bool = False) -> list:
        """
        One stamp of the monitors in ``slots``, given their readings by signal.

        The same as :meth:`step` with ``samples[k] = {s: columns[s][k] for s in columns}`` for
        ``k`` in ``slots`` and None elsewhere, without a mapping per monitor: the readings go
        into the compiled step's rows a signal at a time, and the answers stay in arrays
        (:attr:`out`, :attr:`latest`, :attr:`windows`) unless a monitor needs more. A frame
        of the compiled step is one compiled call and a few Python operations, whatever the
        number of monitors.

        Parameters
        ----------
        t : float
            Stamp [s].
        columns : dict
            Signal -> sequence of one value per monitor (any value in the slots not stepped).
        slots : sequence of int
            The monitors given this sample, in increasing order.
        every : bool
            Whether ``slots`` is every monitor (the common case; faster).
        defer : bool
            Leave the isolators' part of the sample (around an alarm) to :meth:`finish`, so
            that the caller can publish a fault first; the next step, or :meth:`finish`,
            does it.

        Returns
        -------
        list of int
            The slots whose latched faults changed (:meth:`was_latched` says what was latched
            before), whose isolator took the sample, or whose sample went to the objects:
            only their faults and isolation can have changed.

        Notes
        -----
        After the call, for each monitor stepped: :attr:`out` (shape (monitors, rows, 7))
        holds its rows, per constraint ``r, e, level, fault, limit, tracked, evaluated`` in
        channel order (:meth:`outputs` makes :meth:`~.monitor.JointMonitor.step`'s mapping
        of them); :attr:`latest` has each row it evaluated; :attr:`windows` counts the sample
        (first stamp, last stamp, samples; the caller sets the count back to 0 when it
        reads them).

        """
        if self._isolate:
            self.finish()
        monitors, out = self.monitors, self.out
        inputs = self.inputs
        if self._packed is None or inputs is None or (self._frame is None
                                                      and not self._compile()):
            return self._frame_objects(t, columns, slots)
        x, have = self._x, self._have
        # (a frame of every input is the common case)
        given = self._all_given if columns.keys() == self._input_set else \
            tuple(s in columns for s in inputs)
        if given != self._have_cols:  # which inputs a frame carries rarely changes
            have[:, :len(inputs)] = given
            self._have_cols = given
            self._partial = [not all(given)] * len(monitors)
        x[:, :len(inputs)] = list(zip(*[columns.get(s, self._nan) for s in inputs]))
        quiet = self._quiet_known
        if not every:
            # Looked at afresh: the ones left out may step alone meanwhile (their isolators
            # then change behind the bank's back); 0 is always right.
            quiet = self._quiet
            quiet[:] = -1
            busy = self._busy
            for k in slots:  # (an isolator with work handed over is not to be touched)
                quiet[k] = 0 if busy[k] else monitors[k].isolation_quiet()
            self._quiet_known[:] = 0
        S, P, G, starts, rings = self._packed
        codes = self._codes
        if not self._frame(S, P, G, starts, rings, float(t), x, have, quiet, out, codes,
                           self.latched_before, self.latest, self.windows):
            return []
        changed = []
        for k, code in enumerate(codes.tolist()):
            if code <= 0:
                continue
            m = monitors[k]
            if code == 1:  # refused, nothing changed: the objects take it
                if self._busy[k]:
                    self._settled()
                self._objects(k, t, row(columns, k))
            elif code & 2:  # the isolator takes the channels' outputs too
                self._isolate.append((k, t, out[k].tolist(), lambda k=k: row(columns, k)))
                # Not quiet while it has samples to take: the compiled step must not buffer
                # the next one itself before they are taken (here or on another thread).
                self._quiet_known[k] = 0
                changed.append(k)
                continue
            if every:
                self._quiet_known[k] = m.isolation_quiet()
            changed.append(k)
        if not defer:
            self.finish()
        return changed

    def finish(self) -> None:
        """Let the isolators take what :meth:`step_frame` left them (``defer``)."""
        self._settled()  # (what was handed over comes first)
        work, self._isolate = self._isolate, []
        for item in work:
            self.isolate(item)
            self._quiet_known[item[0]] = self.monitors[item[0]].isolation_quiet()

    def hand_over(self) -> list:
        """
        Return what :meth:`step_frame` left the isolators (``defer``), for another thread.

        The other thread gives each item, in order, to :meth:`isolate`, then to
        :meth:`settle`; meanwhile the compiled step leaves those isolators alone, and
        :attr:`await_handed_over` must be set. The answers are those of :meth:`finish`
        however late the items are taken (tested).

        Returns
        -------
        list of tuple
            ``(monitor, stamp, its rows, its readings)``, the readings a mapping.

        """
        work, self._isolate = self._isolate, []
        items = [(k, t, rows, values()) for k, t, rows, values in work]
        for k, _, _, _ in items:
            self._busy[k] += 1
        return items

    def hand_over_clear(self, k: int) -> tuple:
        """
        Return an item that makes monitor ``k``'s isolator forget its evidence (a reset).

        Taken like :meth:`hand_over`'s, in order with them.
        """
        self._busy[k] += 1
        if self._packed is not None:
            self._quiet_known[k] = 0
        return (k, None, None, None)

    def isolate(self, item) -> None:
        """Let one isolator take a sample :meth:`hand_over` gave (no other state is touched)."""
        k, t, rows, values = item
        if t is None:
            self.monitors[k].isolator.clear()
        else:
            self.monitors[k].compiled_outputs(t, values, rows, 2)

    def recover(self, item) -> None:
        """
        Start ``item``'s isolator afresh after :meth:`isolate` failed on it.

        Its state is then unknown: its buffer is emptied, its evidence forgotten.
        """
        self.monitors[item[0]].isolator.restart()

    def settle(self, item) -> None:
        """
        Say that :meth:`isolate` took ``item``: its isolator is the bank's again when idle.

        Not at the same time as the bank's other methods (the owner's lock).
        """
        k = item[0]
        self._busy[k] -= 1
        if not self._busy[k] and self._packed is not None:
            self._quiet_known[k] = self.monitors[k].isolation_quiet()

    @property
    def deferred(self) -> bool:
        """Whether :meth:`step_frame` left the isolators work (``defer``) not yet taken."""
        return bool(self._isolate)

    @property
    def handed_over(self) -> int:
        """Return how many samples handed over are not settled yet."""
        return sum(self._busy)

    def _settled(self) -> None:
        """Return once what was handed over is settled (at once when nothing was)."""
        if self.await_handed_over is not None and any(self._busy):
            self.await_handed_over()

    def stepped_alone(self, k: int) -> None:
        """Say that monitor ``k`` takes samples by itself: its isolator is looked at afresh."""
        self.finish()
        if self._packed is not None:
            self._quiet_known[k] = 0

    def _frame_objects(self, t: float, columns, slots) -> list:
        """:meth:`step_frame` by each monitor's own step (no compiled one)."""
        self._settled()
        self.latched_before = self._latched()
        for k in slots:
            self._write(k, self.monitors[k].step(t, row(columns, k)))
            self._record(k, t)
        return list(slots)  # (the objects' isolators take every sample)

    def _objects(self, k: int, t: float, values: dict) -> None:
        """Give monitor ``k``'s sample to its objects, after the compiled step refused it."""
        self._write(k, self.monitors[k]._step_objects(t, values))
        self._record(k, t, count=False)  # (the compiled step counted it)

    def _record(self, k: int, t: float, count: bool = True) -> None:
        """Keep monitor ``k``'s evaluated rows of out in latest; count the sample."""
        rows = self.out[k, :self.latest.shape[1]]
        np.copyto(self.latest[k], rows, where=rows[:, 6:] != 0.0)
        if count:
            w = self.windows[k]
            if w[2] == 0.0:
                w[0] = t
            w[1] = t
            w[2] += 1.0

    def outputs(self, k: int, rows=None) -> dict:
        """
        Return monitor ``k``'s answer in :attr:`out` as :meth:`~.monitor.JointMonitor.step`'s.

        ``rows``: another array of :attr:`out`'s shape to read instead (a copy of it).
        """
        rows = self.out[k] if rows is None else rows[k]
        return {c: (r, e, int(level), fault != 0.0, limit, tracked)
                for c, (r, e, level, fault, limit, tracked, given)
                in zip(self.monitors[k].channels, rows.tolist()) if given}

    def was_latched(self, k: int) -> list:
        """Return what of monitor ``k`` was latched before the last :meth:`step_frame`."""
        flags = self.latched_before[self._latch_at[k]:self._latch_at[k + 1]].tolist()
        names = list(self.monitors[k].channels)
        was = [c for c, f in zip(names, flags) if f]
        if any(flags[len(names):]):
            was.append(FROZEN)
        return was

    def _write(self, k: int, result: dict) -> None:
        """Put a monitor's answer (a mapping, as its step returns) into its rows of out."""
        rows = self.out[k]
        rows[:, 6] = 0.0
        for c, name in enumerate(self.monitors[k].channels):
            o = result.get(name)
            if o is not None:
                rows[c, :6] = o
                rows[c, 6] = 1.0

    def _latched(self) -> np.ndarray:
        """Return every detector's latched flag, monitor by monitor (channels, then frozen)."""
        return np.array([st.values[_LATCHED] for states in self._latch_states
                         for st in states])

    def _compile(self) -> bool:
        self._step, self._frame = kernel.compiled_many(), kernel.compiled_frame()
        if self._step is None:
            self._packed = None
        return self._step is not None
