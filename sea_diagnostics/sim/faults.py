"""
Sensor fault models: what a failing sensor does to its reading from a start time on.

For a reading ``y(t)`` and a fault with start ``T0`` and magnitude ``m``, for ``t >= T0``:

============  ====================================================  ===================
kind          faulty reading                                        magnitude
============  ====================================================  ===================
``bias``      ``y(t) + m``                                          sensor unit
``stuck``     ``y(T0)``, the reading at the first sample ``>= T0``  unused
``flicker``   ``y(T0) + m b(t)``, ``b`` 0 or 1 at random: stuck,     sensor unit, >= 0
              its last bit toggling
``drift``     ``y(t) + m (t - T0)``                                 sensor unit per s
``gain``      ``m y(t)``                                            factor
``noise``     ``y(t) + m n(t)``, ``n`` standard Gaussian            standard deviation
``dropout``   ``NaN``                                               unused
============  ====================================================  ===================
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..core.signals import SENSORS, UNITS
from ..core.spec import build, keys_of, parameter
from ..core.validation import ParameterError, flatten, require_float

__all__ = ["FAULT_KINDS", "FAULT_SENSORS", "FaultInjector", "FaultSpec"]

FAULT_KINDS = ("bias", "stuck", "drift", "gain", "noise", "dropout", "flicker")
FAULT_SENSORS = ("none",) + SENSORS


@dataclass(frozen=True)
class FaultSpec:
    """
    One sensor fault.

    Attributes
    ----------
    sensor : str
        ``none`` or one of :data:`~sea_diagnostics.core.signals.SENSORS`.
    kind : str
        One of :data:`FAULT_KINDS`.
    start_s : float
        Time from which the fault acts [s], >= 0.
    magnitude : float
        See the module table.

    """

    sensor: str = parameter("none", kind="choice", choices=FAULT_SENSORS,
                            description="the faulty sensor; settable at run time")
    kind: str = parameter("bias", kind="choice", choices=FAULT_KINDS,
                          description="what the fault does; settable at run time")
    start_s: float = parameter(0.0, unit="s", low=0.0, low_inclusive=True,
                               description="fault start, from the simulator's start; "
                                           "settable at run time")
    magnitude: float = parameter(0.0,
                                 description="sensor unit (bias), unit/s (drift), factor "
                                             "(gain), standard deviation >= 0 (noise), the "
                                             "toggling bit's size >= 0 (flicker); settable "
                                             "at run time")

    @classmethod
    def from_mapping(cls, mapping: Mapping, prefix: str = "fault.") -> "FaultSpec":
        """
        Validate ``{sensor, kind, start_s, magnitude}``; absent keys take the defaults.

        Raises
        ------
        ParameterError
            For an unknown sensor or kind, a negative start, or a bad magnitude.

        """
        flat = flatten(mapping)
        allowed = keys_of(cls)
        for key in flat:
            if key not in allowed:
                raise ParameterError(f"{prefix}{key} is not a fault parameter; allowed: "
                                     f"{', '.join(allowed)}")
        magnitude = flat.pop("magnitude", cls.magnitude)
        values = build(cls, flat, prefix)
        sensor, kind = values["sensor"], values["kind"]
        # The magnitude's unit and bounds depend on the sensor and the kind.
        unit = {"gain": "", "drift": f"{UNITS.get(sensor, '')}/s"}.get(kind,
                                                                       UNITS.get(sensor, ""))
        low = 0.0 if kind in ("noise", "flicker") else None
        values["magnitude"] = require_float(f"{prefix}magnitude", magnitude, unit, low=low,
                                            low_inclusive=True)
        return cls(**values)

    @property
    def active(self) -> bool:
        """Whether this spec injects anything."""
        return self.sensor != "none"


class FaultInjector:
    """
    Applies faults to sensor readings, chunk by chunk, with the state that needs.

    Parameters
    ----------
    faults : sequence of FaultSpec
    seed_sequence : numpy.random.SeedSequence
        Source of the random streams of ``noise`` and ``flicker`` faults.

    """

    def __init__(self, faults, seed_sequence: np.random.SeedSequence):
        self._seed_sequence = seed_sequence
        self.set_faults(faults)

    def set_faults(self, faults) -> None:
        """Replace the faults; a fault that is replaced forgets its stuck value."""
        self.faults = tuple(f for f in faults if f.active)
        seeds = self._seed_sequence.spawn(len(self.faults))
        self._rngs = [np.random.default_rng(s) for s in seeds]
        self._stuck = [math.nan] * len(self.faults)

    def apply(self, t: np.ndarray, readings: Mapping[str, np.ndarray]) -> dict:
        """Return faulty copies of ``readings`` (name -> shape (n,)) at stamps ``t`` [s]."""
        out = {k: np.array(v, dtype=float, copy=True) for k, v in readings.items()}
        for idx, f in enumerate(self.faults):
            if f.sensor not in out:
                continue
            y = out[f.sensor]
            on = t >= f.start_s
            if f.kind == "noise":
                # Drawn for every sample so the stream does not depend on chunking or T0.
                n = self._rngs[idx].standard_normal(t.size)
                y[on] += f.magnitude * n[on]
            elif f.kind == "flicker":
                bit = self._rngs[idx].integers(0, 2, t.size)
            if not on.any():
                continue
            if f.kind == "bias":
                y[on] += f.magnitude
            elif f.kind == "drift":
                y[on] += f.magnitude * (t[on] - f.start_s)
            elif f.kind == "gain":
                y[on] *= f.magnitude
            elif f.kind == "dropout":
                y[on] = np.nan
            elif f.kind in ("stuck", "flicker"):
                if math.isnan(self._stuck[idx]):
                    self._stuck[idx] = float(y[np.argmax(on)])
                y[on] = self._stuck[idx]
                if f.kind == "flicker":
                    y[on] += f.magnitude * bit[on]
        return out
