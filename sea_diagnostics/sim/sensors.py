"""
Sensor models of the simulated joint: hysteresis, offset drift, white noise and quantisation.

A reading is ``q * round((H(x) + o + n) / q)`` with

- ``x`` the true value and ``H`` a play operator of half-width ``hysteresis`` (the reading
  follows ``x`` only once it has moved ``hysteresis`` away from it, as a strain-gauge torque
  sensor's output lags on reversal; the identity when 0);
- ``o`` an offset that drifts as a random walk of intensity ``drift`` [unit/sqrt(s)]
  (zero drift of a strain gauge bridge or a current-sense amplifier with temperature and
  time: after ``T`` seconds its standard deviation is ``drift sqrt(T)``);
- ``n`` Gaussian white noise of standard deviation ``noise_std`` drawn once per sample (so
  band-limited to the Nyquist frequency of the sample rate, as Simulink's Band-Limited White
  Noise block that the paper's figures come from);
- ``q`` the quantisation step (``0`` for none; an encoder's ``2 pi / counts``).

Each sensor draws its noise and its drift from streams of its own, so changing one sensor
leaves the others' unchanged; drawing in chunks gives the same numbers as drawing all at once.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace

import numpy as np

from ..core.signals import SIGNALS, UNITS
from ..core.spec import Param
from ..core.validation import ParameterError, flatten

__all__ = ["SENSOR_GROUPS", "SensorBank", "SensorSpec", "play", "sensor_parameters"]


def sensor_parameters() -> dict:
    """
    Return the sensor parameters of a simulated joint.

    ``noise.<signal>`` and ``quantum.<signal>`` for every signal, key ->
    :class:`~sea_diagnostics.core.spec.Param`.
    """
    table = {}
    for group, what, unit in _GROUPS:
        for sig in SIGNALS:
            table[f"{group}.{sig}"] = Param(f"{group}.{sig}", "float", 0.0, f"{what} of {sig}",
                                            unit.format(UNITS[sig]), low=0.0,
                                            low_inclusive=True)
    return table


_GROUPS = (("noise", "white-noise standard deviation", "{}"),
           ("quantum", "quantisation step (0: none)", "{}"),
           ("drift", "random-walk intensity of the offset", "{}/√s"),
           ("hysteresis", "half-width of the hysteresis band", "{}"))
"""Sensor parameter groups: key, description, unit (of the signal's unit)."""
SENSOR_GROUPS = tuple(g for g, _, _ in _GROUPS)
"""The groups of sensor parameters, ``<group>.<signal>``."""


def play(x: np.ndarray, half_width: float, y0: float) -> np.ndarray:
    """
    Play operator: ``y_k = clip(y_{k-1}, x_k - w, x_k + w)`` from ``y_{-1} = y0``; shape of x.

    Each step is a clamp and clamps compose into clamps, so the recursion is an associative
    scan: ``log2(n)`` vector passes (Hillis-Steele) instead of a Python loop over samples.
    """
    lo = x - half_width
    hi = x + half_width
    shift = 1
    while shift < x.size:
        # lo, hi[k] clamp for samples k - shift + 1 .. k; compose with the one before.
        inner_lo, inner_hi = lo[:-shift], hi[:-shift]
        new_lo = np.clip(inner_lo, lo[shift:], hi[shift:])
        hi[shift:] = np.clip(inner_hi, lo[shift:], hi[shift:])
        lo[shift:] = new_lo
        shift *= 2
    return np.clip(y0, lo, hi)


@dataclass(frozen=True)
class SensorSpec:
    """One sensor's imperfections, in its unit (``drift`` in unit/sqrt(s))."""

    noise_std: float = 0.0
    quantum: float = 0.0
    drift: float = 0.0
    hysteresis: float = 0.0


class SensorBank:
    """
    The sensors of one joint.

    Parameters
    ----------
    specs : Mapping[str, SensorSpec]
        One entry per signal of :data:`~sea_diagnostics.core.signals.SIGNALS`; absent ones are
        ideal.
    seed_sequence : numpy.random.SeedSequence
        Source of the per-sensor random streams.
    sample_rate_hz : float
        Rate of the readings [Hz], for the drift's random walk.

    """

    def __init__(self, specs: Mapping[str, SensorSpec], seed_sequence: np.random.SeedSequence,
                 sample_rate_hz: float = 1000.0):
        self.specs = {s: specs.get(s, SensorSpec()) for s in SIGNALS}
        children = seed_sequence.spawn(len(SIGNALS))
        self._rngs = {s: np.random.default_rng(c) for s, c in zip(SIGNALS, children)}
        # Spawned after the noise streams, so that these are what they were before drift.
        drift_children = seed_sequence.spawn(len(SIGNALS))
        self._drift_rngs = {s: np.random.default_rng(c)
                            for s, c in zip(SIGNALS, drift_children)}
        self._drift_step = 1.0 / np.sqrt(float(sample_rate_hz))
        self._offset = dict.fromkeys(SIGNALS, 0.0)
        self._played = dict.fromkeys(SIGNALS, None)

    @staticmethod
    def specs_from_mapping(mapping: Mapping, prefix: str = "") -> dict:
        """
        Build sensor specs from ``{noise: {theta_l: 5e-5, ...}, quantum: {...}, ...}``.

        Raises
        ------
        ParameterError
            For an unknown sensor or a negative or non-finite value.

        """
        flat = flatten(mapping)
        table = sensor_parameters()
        specs = {}
        for key, value in flat.items():
            if key not in table:
                groups = ", ".join(f"{g}.<signal>" for g in SENSOR_GROUPS)
                raise ParameterError(
                    f"{prefix}{key} is not a sensor parameter; allowed: {groups} with "
                    f"<signal> one of {', '.join(SIGNALS)}")
            group, _, sensor = key.partition(".")
            v = table[key].check(value, f"{prefix}{key}")
            field = "noise_std" if group == "noise" else group
            specs[sensor] = replace(specs.get(sensor, SensorSpec()), **{field: v})
        return specs

    def read(self, true: Mapping[str, np.ndarray]) -> dict:
        """Return the readings of every signal in ``true`` (each shape (n,)), as new arrays."""
        out = {}
        for name in SIGNALS:
            if name not in true:
                continue
            x = np.asarray(true[name], dtype=float)
            spec = self.specs[name]
            if spec.hysteresis > 0.0 and x.size:
                start = x[0] if self._played[name] is None else self._played[name]
                x = play(x, spec.hysteresis, start)
                self._played[name] = x[-1]
            if spec.drift > 0.0 and x.size:
                walk = self._offset[name] + np.cumsum(
                    spec.drift * self._drift_step
                    * self._drift_rngs[name].standard_normal(x.size))
                self._offset[name] = walk[-1]
                x = x + walk
            # Draw even when noise_std is 0, so that a change of noise level never shifts the
            # random streams of later samples.
            y = x + spec.noise_std * self._rngs[name].standard_normal(x.size)
            if spec.quantum > 0.0:
                y = spec.quantum * np.round(y / spec.quantum)
            out[name] = y
        return out
