"""
Sensor models of the simulated joint: band-limited white noise and quantisation.

A reading is ``q * round((x + n) / q)`` with ``x`` the true value, ``n`` Gaussian white noise of
standard deviation ``noise_std`` drawn once per sample (so band-limited to the Nyquist frequency
of the sample rate, as Simulink's Band-Limited White Noise block that the paper's figures come
from), and ``q`` the quantisation step (``0`` for none; an encoder's ``2 pi / counts``).
Each sensor draws from its own random stream, so changing one sensor leaves the others' noise
unchanged; drawing in chunks gives the same numbers as drawing all at once.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from ..core.signals import SIGNALS, UNITS
from ..core.spec import Param
from ..core.validation import ParameterError, flatten

__all__ = ["SensorBank", "SensorSpec", "sensor_parameters"]


def sensor_parameters() -> dict:
    """
    Return the sensor parameters of a simulated joint.

    ``noise.<signal>`` and ``quantum.<signal>`` for every signal, key ->
    :class:`~sea_diagnostics.core.spec.Param`.
    """
    table = {}
    for group, what in (("noise", "white-noise standard deviation"),
                        ("quantum", "quantisation step (0: none)")):
        for sig in SIGNALS:
            table[f"{group}.{sig}"] = Param(f"{group}.{sig}", "float", 0.0, f"{what} of {sig}",
                                            UNITS[sig], low=0.0, low_inclusive=True)
    return table


@dataclass(frozen=True)
class SensorSpec:
    """Noise standard deviation and quantisation step of one sensor, in its unit."""

    noise_std: float = 0.0
    quantum: float = 0.0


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

    """

    def __init__(self, specs: Mapping[str, SensorSpec], seed_sequence: np.random.SeedSequence):
        self.specs = {s: specs.get(s, SensorSpec()) for s in SIGNALS}
        children = seed_sequence.spawn(len(SIGNALS))
        self._rngs = {s: np.random.default_rng(c) for s, c in zip(SIGNALS, children)}

    @staticmethod
    def specs_from_mapping(mapping: Mapping, prefix: str = "") -> dict:
        """
        Build sensor specs from ``{noise: {theta_l: 5e-5, ...}, quantum: {...}}``.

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
                raise ParameterError(
                    f"{prefix}{key} is not a sensor parameter; allowed: noise.<signal> and "
                    f"quantum.<signal> with <signal> one of {', '.join(SIGNALS)}")
            group, _, sensor = key.partition(".")
            v = table[key].check(value, f"{prefix}{key}")
            old = specs.get(sensor, SensorSpec())
            specs[sensor] = SensorSpec(noise_std=v if group == "noise" else old.noise_std,
                                       quantum=v if group == "quantum" else old.quantum)
        return specs

    def read(self, true: Mapping[str, np.ndarray]) -> dict:
        """Return the readings of every signal in ``true`` (each shape (n,)), as new arrays."""
        out = {}
        for name in SIGNALS:
            if name not in true:
                continue
            x = np.asarray(true[name], dtype=float)
            spec = self.specs[name]
            # Draw even when noise_std is 0, so that a change of noise level never shifts the
            # random streams of later samples.
            y = x + spec.noise_std * self._rngs[name].standard_normal(x.size)
            if spec.quantum > 0.0:
                y = spec.quantum * np.round(y / spec.quantum)
            out[name] = y
        return out
