"""
Joints whose readings come in the same messages, joined once for all of them.

Every joint has a :class:`~.sync.StampJoiner`. The joints of a robot usually come in the same
messages, one stamp for all, so their joiners decide alike: the same frames, refusals and
offsets; only the values differ. A :class:`JoinGroup` runs one joiner for such joints, its
frames holding a list of values per signal (one slot per member), and hands each member its own
frame, so that a message costs one join, not one per joint.

A member whose readings stop coming alike (absent from a message the others are in, or with
other signals) is split off: it gets a joiner of its own in the group's state and goes on
through :meth:`~.supervisor.JointSupervisor.add`. It joins again once its joiner is in step
with the group's (:meth:`~.sync.StampJoiner.same_state`: the same frames waiting, the same
last stamp, and each topic's clock offset within a thousandth of the tolerance), and takes the
group's offsets, which followed every message of each topic. The answers are those of one
joiner per joint, up to those offsets' nanoseconds. The members' samples of a frame are
stepped together (:class:`~sea_diagnostics.core.bank.MonitorBank`).

What the node keeps of each member between messages (when each signal was last received, each
constraint's latest output, the frames of the sample-rate window) is an array over the
members, each member's a row of it, so that a message or a frame costs a fixed number of
array operations, not a Python loop per joint; only a member whose faults or isolation can
have changed (:meth:`~sea_diagnostics.core.bank.MonitorBank.step_frame`) is looked at
alone.
"""
from __future__ import annotations

import math

import numpy as np

from ..core.bank import MonitorBank, row
from .supervisor import ABSURD_LIMITS, SIGNAL_COLUMN, Decimator
from .sync import StampJoiner

__all__ = ["JoinGroup", "Taken", "group_supervisors"]


class Taken:
    """
    What a group made of one message.

    Attributes
    ----------
    attention : list of JointSupervisor
        The members whose faults, latches or isolation can have changed: only these need
        looking at (their ``latches`` drained, the fault flag and the suspects).
    residuals : list
        ``(stamp_s, names, r, e, limit)`` of the samples due on ``~/residuals``
        (``residual_decimation``): ``names`` ``<joint>/<constraint>``.
    frames : list
        ``(stamp_s, out, slots)`` of each frame the joined members took: a copy of the
        bank's output rows, and which members took it.
    solo : list
        ``(supervisor, evaluated)`` of the members that took the message alone.
    joined : tuple of int
        The joined members that took the message (with or without a frame).

    """

    __slots__ = ("group", "attention", "residuals", "frames", "solo", "joined")

    def __init__(self, group):
        self.group = group
        self.attention, self.residuals, self.frames, self.solo = [], [], [], []
        self.joined = ()

    def evaluated(self) -> list:
        """
        Return ``(supervisor, evaluated)`` for each member that took the message.

        ``evaluated`` as :meth:`~.supervisor.JointSupervisor.add` returns it:
        ``(stamp_s, {constraint: (r, e, level, fault, limit, tracked)})`` per sample.
        """
        members, bank = self.group.members, self.group.bank
        got = {k: [] for k in self.joined}
        for t, out, slots in self.frames:
            for k in slots:
                got[k].append((t, bank.outputs(k, out)))
        return [(members[k], got[k]) for k in self.joined] + self.solo

    def _attend(self, sup) -> None:
        if sup not in self.attention:
            self.attention.append(sup)


class JoinGroup:
    """
    One joiner for joints that need the same signals.

    Parameters
    ----------
    supervisors : list of JointSupervisor
        The members. Each joins the group if its joiner is in the group's state (the first
        one always), and goes on alone until it is otherwise.

    """

    def __init__(self, supervisors):
        self.members = members = list(supervisors)
        self.joiner: StampJoiner | None = None  # values: a list over members per signal
        self._joined: list[int] = []
        self._joined_names: list[str] = []
        self._names = tuple(sup.name for sup in members)
        n = len(members)
        self._inputs = min(len(sup.monitor.inputs) for sup in members)
        # The members' rows, stacked: each member's array becomes a view of its row.
        self._received = np.stack([sup._received for sup in members])
        self._windows = np.stack([sup._window.v for sup in members])
        channels = [len(sup.monitor.channels) for sup in members]
        self._rows = max(channels)
        self._latest = np.zeros((n, self._rows, 7))
        for k, sup in enumerate(members):
            self._latest[k, :channels[k]] = sup._latest
            sup._received, sup._window.v = self._received[k], self._windows[k]
            sup._latest = self._latest[k, :channels[k]]
        # (which the bank's compiled frame writes)
        self.bank = MonitorBank([sup.monitor for sup in members], self._latest, self._windows)
        # ~/residuals of the group's frames: the names of each member's constraints' rows
        self._decimator = Decimator()
        self._residual_names = np.empty((n, self._rows), dtype=object)
        for k, sup in enumerate(members):
            for c, name in enumerate(sup.monitor.channels):
                self._residual_names[k, c] = f"{sup.name}/{name}"
        for k in range(n):
            self._join(k)

    @property
    def joined(self) -> tuple:
        """Return the names of the members the group's joiner joins."""
        return tuple(self.members[k].name for k in self._joined)

    def _join(self, k: int) -> bool:
        """Join member ``k`` if its joiner is in the group's state; say whether it did."""
        sup, n = self.members[k], len(self.members)
        if self.joiner is None:
            def lift(values):
                return {s: [x if j == k else math.nan for j in range(n)]
                        for s, x in values.items()}
            self.joiner = sup.joiner.copy(lift)
        elif self.joiner.same_state(sup.joiner):
            for mine, its in zip(self.joiner._pending, sup.joiner._pending):
                for s, x in its.values.items():
                    mine.values[s][k] = x
        else:
            return False
        sup.joiner = self.joiner
        self._joined = sorted(self._joined + [k])
        self._joined_names = [self.members[j].name for j in self._joined]
        return True

    def _split(self, k: int) -> None:
        """Give member ``k`` a joiner of its own, in the group's state."""
        self.bank.stepped_alone(k)
        self.members[k].joiner = self.joiner.copy(
            lambda values: row(values, k))
        self._joined.remove(k)
        self._joined_names = [self.members[j].name for j in self._joined]
        if not self._joined:
            self.joiner = None

    def detach(self) -> None:
        """Give every member a joiner of its own (before the members change)."""
        for k in list(self._joined):
            self._split(k)

    def add(self, stamp_s: float, readings: dict, received_s: float, source=None,
            defer: bool = False) -> "Taken":
        """
        Take the readings of one message.

        Parameters
        ----------
        stamp_s : float
            Header stamp [s].
        readings : dict
            Joint -> {signal: value}; joints of other groups are ignored.
        received_s : float
            Receive-clock time [s].
        source : hashable, optional
            The topic.
        defer : bool
            Leave the isolation's part of the joined members' samples to :meth:`finish`
            (the node publishes a fault first).

        Returns
        -------
        Taken
            What the members made of the message (:meth:`Taken.evaluated`: for each member
            the message had readings for).

        """
        members = self.members
        out = Taken(self)
        joined = self._joined
        if joined:
            names = self._joined_names
            got = [readings.get(n) for n in names]
            keys = [None if r is None else r.keys() for r in got]
            first = keys[0]
            for x in keys:
                if x != first:
                    self._split_unlike(keys)
                    joined = self._joined
                    got = [readings.get(n) for n in self._joined_names]
                    break
            if joined and got[0] is not None:
                out = self._add_joined(stamp_s, {s: [r[s] for r in got] for s in got[0]},
                                       received_s, source)
        if len(self._joined) < len(members):
            self.bank.finish()  # (the members alone step their own isolators)
            for k, sup in enumerate(members):
                if k not in self._joined:
                    r = readings.get(sup.name)
                    if r is not None:
                        evaluated = sup.add(stamp_s, r, received_s, source)
                        out.solo.append((sup, evaluated))
                        out._attend(sup)
                        self._solo_residuals(sup, evaluated, out.residuals)
                        self._join(k)
        if not defer:
            self.bank.finish()
        return out

    def finish(self) -> None:
        """Let the isolators take what an ``add(..., defer=True)`` left them."""
        self.bank.finish()

    def hand_over(self) -> tuple:
        """
        Return ``(bank, items)``: what :meth:`finish` would do, for another thread.

        :meth:`~sea_diagnostics.core.bank.MonitorBank.hand_over` says how it is taken.
        """
        return self.bank, self.bank.hand_over()

    def _solo_residuals(self, sup, evaluated: list, residuals: list) -> None:
        """Add the samples of ``evaluated`` due on ``~/residuals`` (a member alone)."""
        n = sup.settings.residual_decimation
        for t, o in evaluated:
            if sup.decimator.due(n, bool(o)):
                names = [f"{sup.name}/{c}" for c in o]
                residuals.append((t, names, [v[0] for v in o.values()],
                                  [v[1] for v in o.values()], [v[4] for v in o.values()]))

    @property
    def names(self) -> tuple:
        """Return the members' joint names, in the order :meth:`add_columns` takes them."""
        return self._names

    @property
    def all_joined(self) -> bool:
        """Whether every member is joined (:meth:`add_columns` takes only then)."""
        return len(self._joined) == len(self.members)

    def add_columns(self, stamp_s: float, columns: dict, received_s: float,
                    source=None, defer: bool = False) -> "Taken":
        """
        :meth:`add` for a message carrying every member, its readings by signal.

        ``columns`` maps each signal to one value per member, in :attr:`names` order (empty:
        the message has nothing for the group); every member must be joined
        (:attr:`all_joined`). The same as :meth:`add` with those readings.
        """
        if not columns:
            return Taken(self)
        taken = self._add_joined(stamp_s, columns, received_s, source)
        if not defer:
            self.bank.finish()
        return taken

    def _split_unlike(self, keys: list) -> None:
        """Split off the joined members whose signals in a message are not the most common."""
        counts = {}
        for x in keys:
            if x is not None:
                counts[frozenset(x)] = counts.get(frozenset(x), 0) + 1
        common = max(counts, key=counts.get)
        for k, x in zip(list(self._joined), keys):
            if x is None or frozenset(x) != common:
                self._split(k)

    def _add_joined(self, stamp_s, readings: dict, received_s, source) -> Taken:
        """Join one message's ``readings`` (signal -> one value per joined member)."""
        members, joined, n = self.members, self._joined, len(self.members)
        every = len(joined) == n
        values = self._checked(readings, joined, n)
        joiner = self.joiner
        last = joiner.last_stamp_s
        result = joiner.add(stamp_s, values, source)
        if result.refused == "stamp_backwards":
            for k in joined:
                members[k].restarted(last, stamp_s)
            result = joiner.add(stamp_s, values, source)
        if result.refused is None and not result.repeated:  # the common case: all fresh
            at = slice(None) if every else joined
            for s in readings:
                self._received[at, SIGNAL_COLUMN[s]] = received_s
        else:
            for k in joined:  # (only the readings' signals matter here)
                members[k].account(result, stamp_s, last, readings, received_s)
        taken = Taken(self)
        taken.joined = tuple(joined)
        for f in result.frames:  # each frame's sample of every member in one call
            self._frame(f.stamp_s, f.values, joined, every, taken)
        return taken

    def _frame(self, t: float, columns: dict, joined: list, every: bool, taken: Taken):
        """Step one frame of the joined members; keep its outputs; note who needs a look."""
        members, bank = self.members, self.bank
        if len(columns) < self._inputs:
            for k in joined:
                members[k].count_incomplete()
        changed = bank.step_frame(t, columns, joined, every, defer=True)
        for k in changed:
            sup = members[k]
            sup.latch_check(t, bank.outputs(k), bank.was_latched(k),
                            lambda k=k: row(columns, k))
            taken._attend(sup)
        frame = bank.out.copy()
        taken.frames.append((t, frame, tuple(joined)))
        at = slice(None) if every else joined
        rows = self._rows
        if self._decimator.due(members[0].settings.residual_decimation,
                               lambda: bool((frame[at, :rows, 6] != 0.0).any())):
            given = frame[at, :rows, 6] != 0.0
            names = self._residual_names[at][given].tolist()
            values = frame[at, :rows]
            taken.residuals.append((t, names, values[..., 0][given].tolist(),
                                    values[..., 1][given].tolist(),
                                    values[..., 4][given].tolist()))

    def _checked(self, readings: dict, joined: list, n: int) -> dict:
        """Return ``readings`` checked, as signal -> one value per member (NaN elsewhere)."""
        values = {}
        for s, col in readings.items():
            limit = ABSURD_LIMITS[s]
            # Every x in [-limit, limit]: NaN makes the sum NaN (so do inf and -inf, beyond
            # the limits anyway), and without NaN min and max are exact.
            total = sum(col)
            if total != total or min(col) < -limit or max(col) > limit:
                break  # some reading is bad: each member checks and counts its own
            if len(joined) < n:
                slots = [math.nan] * n
                for k, x in zip(joined, col):
                    slots[k] = x
                col = slots
            values[s] = list(col)  # (a rejoining member writes its slot into pending frames)
        else:
            return values
        members = self.members
        checked = [members[k].check({s: col[i] for s, col in readings.items()})
                   for i, k in enumerate(joined)]
        values = {}
        for s in readings:
            slots = [math.nan] * n
            for k, c in zip(joined, checked):
                slots[k] = c[s]
            values[s] = slots
        return values


def group_supervisors(supervisors) -> list:
    """Return :class:`JoinGroup` s of the supervisors whose joints need the same signals."""
    by_inputs = {}
    for sup in supervisors:
        by_inputs.setdefault(frozenset(sup.monitor.inputs), []).append(sup)
    return [JoinGroup(members) for members in by_inputs.values()]
