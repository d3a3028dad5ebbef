"""
The ROS topic contract.

Which ``sensor_msgs/JointState`` field of which topic carries each signal
(``docs/design.md``). The nodes use the names as they are (relative, so a namespace or a
remap adapts them); recordings hold them as absolute names, as ``ros2 bag record`` writes them.
"""
from types import MappingProxyType

__all__ = ["JOINT_STATE_FIELDS", "SIGNAL_TOPICS", "TOPICS", "recorded_name"]

SIGNAL_TOPICS = MappingProxyType({
    "theta_l": ("joint_states", "position"),
    "theta_m": ("motor_states", "position"),
    "dtheta_m": ("motor_states", "velocity"),
    "tau_sea": ("sea_torque", "effort"),
    "i_m": ("motor_current", "effort"),
    "v_m": ("motor_voltage", "effort"),
})
"""Signal -> (topic, JointState field). ``dtheta_m`` is optional."""

TOPICS = tuple(dict.fromkeys(topic for topic, _ in SIGNAL_TOPICS.values()))
"""The five input topics of the monitor, in the order of the contract."""

JOINT_STATE_FIELDS = ("position", "velocity", "effort")
"""The float arrays of a JointState, in message order."""


def recorded_name(topic: str) -> str:
    """Return the topic's name in a recording made at the root namespace (``/joint_states``)."""
    return "/" + topic
