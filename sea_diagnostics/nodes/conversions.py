"""Translations between ROS messages and the core's plain values. No physics here."""
from __future__ import annotations

from builtin_interfaces.msg import Time
from sensor_msgs.msg import JointState

from ..io.topics import SIGNAL_TOPICS

__all__ = ["joint_state_messages", "ns_to_stamp", "split_joint_state", "stamp_to_s"]

_TOPIC_FIELDS = {topic: [(s, f) for s, (t, f) in SIGNAL_TOPICS.items() if t == topic]
                 for topic, _ in SIGNAL_TOPICS.values()}
"""Topic -> the (signal, JointState field) pairs it carries; looked up once per message."""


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


def split_joint_state(msg, topic: str, wanted: dict) -> tuple:
    """
    Split one JointState of ``topic`` into the readings of each wanted joint.

    Parameters
    ----------
    msg : sensor_msgs.msg.JointState
        The message, as received on ``topic``.
    topic : str
        One of :data:`TOPICS`.
    wanted : dict
        Joint name -> set of signals that joint needs.

    Returns
    -------
    readings : dict
        Joint -> {signal: float} for the wanted signals this message carries.
    missing : dict
        Joint -> why a wanted signal of this topic is not there (joint absent, array short).
    unknown : list of str
        Names in the message that are not monitored.

    """
    fields = _TOPIC_FIELDS[topic]
    index = {n: k for k, n in enumerate(msg.name)}
    arrays = {f: getattr(msg, f) for _, f in fields}
    readings, missing = {}, {}
    for joint, signals in wanted.items():
        k = index.get(joint)
        needed = [(s, f) for s, f in fields if s in signals]
        if not needed:
            continue
        if k is None:
            missing[joint] = f"joint {joint} not in the message"
            continue
        got = {}
        for s, f in needed:
            if k < len(arrays[f]):
                got[s] = float(arrays[f][k])
            else:
                missing[joint] = (f"{f} has {len(arrays[f])} values for {len(msg.name)} names, "
                                  f"none for {joint}")
        if got:
            readings[joint] = got
    unknown = [n for n in msg.name if n not in wanted]
    return readings, missing, unknown
