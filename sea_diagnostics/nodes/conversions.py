"""Translations between ROS messages and the core's plain values. No physics here."""
from __future__ import annotations

from builtin_interfaces.msg import Time
from sensor_msgs.msg import JointState

# Topic of each signal and the JointState field that carries it (DESIGN section 5).
SIGNAL_TOPICS = {
    "theta_l": ("joint_states", "position"),
    "theta_m": ("motor_states", "position"),
    "dtheta_m": ("motor_states", "velocity"),
    "tau_sea": ("sea_torque", "effort"),
    "i_m": ("motor_current", "effort"),
    "v_m": ("motor_voltage", "effort"),
}
TOPICS = tuple(dict.fromkeys(topic for topic, _ in SIGNAL_TOPICS.values()))


def stamp_to_s(stamp) -> float:
    """A ``builtin_interfaces/Time`` as seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def ns_to_stamp(t_ns: int) -> Time:
    """Integer nanoseconds as a ``builtin_interfaces/Time`` (exact, unlike float seconds)."""
    sec, nanosec = divmod(int(t_ns), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def joint_state_messages(names, stamp: Time, values: dict) -> dict:
    """One JointState per topic for all ``names`` at ``stamp``.

    Parameters
    ----------
    names : sequence of str
        Joint names.
    stamp : builtin_interfaces.msg.Time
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
            msg.header.stamp = stamp
            msg.name = list(names)
        setattr(msg, field, [float(v) for v in values[signal]])
    return msgs
