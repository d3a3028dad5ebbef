"""Translations between ROS messages and the core's plain values. No physics here."""
from __future__ import annotations

from operator import itemgetter

from builtin_interfaces.msg import Time
from sensor_msgs.msg import JointState

from ..io.topics import JOINT_STATE_FIELDS, SIGNAL_TOPICS

__all__ = ["ReadingSplitter", "joint_state_messages", "ns_to_stamp", "stamp_to_s"]

_TOPIC_FIELDS = {
    topic: [(s, JOINT_STATE_FIELDS.index(f)) for s, (t, f) in SIGNAL_TOPICS.items() if t == topic]
    for topic, _ in SIGNAL_TOPICS.values()}
"""Topic -> the (signal, index in :data:`JOINT_STATE_FIELDS`) pairs it carries."""


def stamp_to_s(stamp) -> float:
    """Convert a ``builtin_interfaces/Time`` to seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def ns_to_stamp(t_ns: int) -> Time:
    """Integer nanoseconds as a ``builtin_interfaces/Time`` (exact, unlike float seconds)."""
    sec, nanosec = divmod(int(t_ns), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def joint_state_messages(names, stamp, values: dict) -> dict:
    """
    One JointState per topic for all ``names`` at ``stamp``.

    Parameters
    ----------
    names : sequence of str
        Joint names.
    stamp : builtin_interfaces.msg.Time or dict
        Header stamp of every message, or topic -> stamp.
    values : dict
        Signal -> sequence of one float per joint; signals absent are not published.

    Returns
    -------
    dict
        Topic -> JointState.

    """
    msgs = {}
    for signal, (topic, field) in SIGNAL_TOPICS.items():
        if signal not in values:
            continue
        msg = msgs.get(topic)
        if msg is None:
            msg = msgs[topic] = JointState()
            msg.header.stamp = stamp[topic] if isinstance(stamp, dict) else stamp
            msg.name = list(names)
        setattr(msg, field, [float(v) for v in values[signal]])
    return msgs


class ReadingSplitter:
    """
    Split decoded JointStates into the readings of each wanted joint.

    Where each wanted joint's readings sit in a message is worked out once per topic and name
    list (:class:`~sea_diagnostics.io.cdr.JointStateReader` hands the same list object on
    while the names do not change), not once per message.

    Parameters
    ----------
    wanted : dict
        Joint name -> set of signals that joint needs.

    """

    def __init__(self, wanted: dict):
        self.wanted = wanted
        self._plans = {}  # topic -> (names, [(joint, index, [(signal, field index)])], ...)
        self._columns = {}  # (topic, joints) -> (names, picker, [(signal, field)], last index)

    def _plan(self, topic: str, names: list) -> tuple:
        entry = self._plans.get(topic)
        if entry is not None and entry[0] is names:
            return entry
        fields = _TOPIC_FIELDS[topic]
        index = {n: k for k, n in enumerate(names)}
        present, absent = [], {}
        for joint, signals in self.wanted.items():
            needed = [(s, fi) for s, fi in fields if s in signals]
            if not needed:
                continue
            if joint in index:
                present.append((joint, index[joint], needed))
            else:
                absent[joint] = f"joint {joint} not in the message"
        entry = self._plans[topic] = (names, present, absent,
                                      [n for n in names if n not in self.wanted])
        return entry

    def split(self, topic: str, names: list, arrays: tuple) -> tuple:
        """
        Split one message of ``topic``.

        Parameters
        ----------
        topic : str
            One of :data:`TOPICS`.
        names : list of str
            The message's ``name``.
        arrays : tuple of 3 sequences of float
            Its ``position``, ``velocity`` and ``effort``.

        Returns
        -------
        readings : dict
            Joint -> {signal: float} for the wanted signals this message carries.
        missing : dict
            Joint -> why a wanted signal of this topic is not there (joint absent, array
            short).
        unknown : list of str
            Names in the message that are not monitored.

        """
        _, present, absent, unknown = self._plan(topic, names)
        readings, missing = {}, dict(absent)
        for joint, k, needed in present:
            got = {}
            for s, fi in needed:
                a = arrays[fi]
                if k < len(a):
                    got[s] = float(a[k])
                else:
                    missing[joint] = (f"{JOINT_STATE_FIELDS[fi]} has {len(a)} values for "
                                      f"{len(names)} names, none for {joint}")
            if got:
                readings[joint] = got
        return readings, missing, unknown

    def issues(self, topic: str, names: list) -> tuple:
        """
        Return what :meth:`split` reports of every message of ``topic`` with these ``names``.

        ``(absent, unknown)``: wanted joints not named (joint -> why) and names not wanted.
        """
        _, _, absent, unknown = self._plan(topic, names)
        return absent, unknown

    def columns(self, topic: str, names: list, arrays: tuple, joints: tuple):
        """
        Return the readings of ``joints`` as signal -> one value per joint, or None.

        The same readings as :meth:`split` gives, by signal and in the order of ``joints``
        (joints that need the same signals), without a mapping per joint: empty when they need
        nothing of ``topic``, None when some joint is not in the message or an array is too
        short for it (then :meth:`split` says why).
        """
        key = (topic, joints)
        entry = self._columns.get(key)
        if entry is None or entry[0] is not names:
            index = {n: k for k, n in enumerate(names)}
            at = [index.get(j) for j in joints]
            fields = [(s, fi) for s, fi in _TOPIC_FIELDS[topic] if s in self.wanted[joints[0]]]
            if not fields or None in at:
                entry = (names, None, fields, 0)
            else:
                # one value: itemgetter returns it bare, so wrap it
                pick = itemgetter(*at) if len(at) > 1 else (lambda a, k=at[0]: (a[k],))
                entry = (names, pick, fields, max(at))
            self._columns[key] = entry
        _, pick, fields, last = entry
        if not fields:
            return {}
        if pick is None:
            return None
        out = {}
        for s, fi in fields:
            a = arrays[fi]
            if len(a) <= last:
                return None
            out[s] = pick(a)
        return out
