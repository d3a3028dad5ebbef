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
"""
from __future__ import annotations

import math

from ..core.bank import MonitorBank, row
from .supervisor import ABSURD_LIMITS
from .sync import StampJoiner

__all__ = ["JoinGroup", "group_supervisors"]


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
        self.members = list(supervisors)
        self.bank = MonitorBank([sup.monitor for sup in self.members])
        self.joiner: StampJoiner | None = None  # values: a list over members per signal
        self._joined: list[int] = []
        self._joined_names: list[str] = []
        self._names = tuple(sup.name for sup in self.members)
        for k in range(len(self.members)):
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

    def add(self, stamp_s: float, readings: dict, received_s: float, source=None) -> list:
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

        Returns
        -------
        list
            ``(supervisor, evaluated)`` for each member the message had readings for, with
            ``evaluated`` as :meth:`~.supervisor.JointSupervisor.add` returns it.

        """
        members, out = self.members, []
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
            for k, sup in enumerate(members):
                if k not in self._joined:
                    r = readings.get(sup.name)
                    if r is not None:
                        out.append((sup, sup.add(stamp_s, r, received_s, source)))
                        self._join(k)
        return out

    @property
    def names(self) -> tuple:
        """Return the members' joint names, in the order :meth:`add_columns` takes them."""
        return self._names

    @property
    def all_joined(self) -> bool:
        """Whether every member is joined (:meth:`add_columns` takes only then)."""
        return len(self._joined) == len(self.members)

    def add_columns(self, stamp_s: float, columns: dict, received_s: float,
                    source=None) -> list:
        """
        :meth:`add` for a message carrying every member, its readings by signal.

        ``columns`` maps each signal to one value per member, in :attr:`names` order (empty:
        the message has nothing for the group); every member must be joined
        (:attr:`all_joined`). The same as :meth:`add` with those readings.
        """
        if not columns:
            return []
        return self._add_joined(stamp_s, columns, received_s, source)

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

    def _add_joined(self, stamp_s, readings: dict, received_s, source) -> list:
        """Join one message's ``readings`` (signal -> one value per joined member)."""
        members, joined, n = self.members, self._joined, len(self.members)
        values = self._checked(readings, joined, n)
        joiner = self.joiner
        last = joiner.last_stamp_s
        result = joiner.add(stamp_s, values, source)
        if result.refused == "stamp_backwards":
            for k in joined:
                members[k].restarted(last, stamp_s)
            result = joiner.add(stamp_s, values, source)
        if result.refused is None and not result.repeated:  # the common case: all fresh
            fresh = dict.fromkeys(readings, received_s)
            for k in joined:
                members[k].note_fresh(fresh)
        else:
            for k in joined:  # (only the readings' signals matter here)
                members[k].account(result, stamp_s, last, readings, received_s)
        evaluated = {k: [] for k in joined}
        bank = self.bank
        for f in result.frames:  # each frame's sample of every member in one call
            t, columns = f.stamp_s, f.values
            was = [members[k].before_sample(len(columns)) for k in joined]
            outs = bank.step_columns(t, columns, joined)
            for k, before in zip(joined, was):
                evaluated[k].append(members[k].took(t, outs[k], before,
                                                    lambda k=k: row(columns, k)))
        return [(members[k], evaluated[k]) for k in joined]

    def _checked(self, readings: dict, joined: list, n: int) -> dict:
        """Return ``readings`` checked, as signal -> one value per member (NaN elsewhere)."""
        values = {}
        for s, col in readings.items():
            limit = ABSURD_LIMITS[s]
            if not all(-limit <= x <= limit for x in col):  # NaN and inf fail as well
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
