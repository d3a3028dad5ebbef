"""Names and units of the measured signals (``docs/method.md``, Signals)."""
from types import MappingProxyType

__all__ = ["SENSORS", "SIGNALS", "UNITS"]

SENSORS = ("theta_m", "theta_l", "tau_sea", "i_m", "v_m")
"""The five sensors of an SEA joint, in the order used everywhere."""

SIGNALS = ("theta_m", "dtheta_m", "theta_l", "tau_sea", "i_m", "v_m")
"""Measured signals: the five sensors and the optional motor velocity."""

UNITS = MappingProxyType({
    "theta_m": "rad",
    "dtheta_m": "rad/s",
    "theta_l": "rad",
    "tau_sea": "N·m",
    "i_m": "A",
    "v_m": "V",
})
"""SI unit of each signal."""
