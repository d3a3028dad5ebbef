"""
Slow, bounded tracking of a model parameter that drifts physically: the winding resistance.

A copper winding's resistance rises 0.39 % per kelvin, so a motor that warms by 50 K in use
reads 20 % more than it was calibrated at; in the electrical constraint that is
``(R_true - R) LPF{i_m}`` volts of residual, growing with the current. The tracker estimates
the error ``d = R_true - R`` from the residual it leaves, ``r = d phi + noise`` with
``phi = LPF{i_m}``, by exponentially weighted least squares with a memory of minutes:

``S_k = lam S_{k-1} + phi_k² + phi_0²``, ``Q_k = lam Q_{k-1} + phi_k r_k``,
``d_k = Q_k / S_k``, ``lam = exp(-1 / (fs tau))``,

where ``phi_0`` adds, each sample, a pseudo-observation of residual 0: a prior towards
``d = 0`` as strong as a regressor of RMS ``phi_0`` (at rest, without current, there is
nothing to learn ``R`` from). A current that stays at ``phi_1`` learns
``d phi_1² / (phi_1² + phi_0²)`` from the first samples on (a motor started warm is followed
within the filters' warm-up); once the current stops, what was learnt is kept until it has
faded below the prior, ``ln(S / S_0)`` time constants with ``S_0 = phi_0² / (1 - lam)``.
Sample ``k`` is corrected with the estimate of sample ``k - 1``, clamped to the parameter's
physical range, so a fault is never explained away faster than ``tau`` and never beyond
physics; the unclamped estimate leaving that range is reported as a fault of its own.

Both recursions are first-order IIR filters, so a chunk (``scipy.signal.lfilter``) and one
sample at a time give the same numbers.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.signal import lfilter

__all__ = ["ParameterTracker"]


class ParameterTracker:
    """
    Track ``d`` in ``r = d phi + noise``, slowly and within bounds.

    Parameters
    ----------
    time_constant_s : float
        Memory of the estimate [s], > 0.
    sample_rate_hz : float
        Nominal sample rate [Hz].
    low, high : float
        Physical range of ``d`` (in the parameter's unit); ``low <= 0 <= high``.
    min_regressor : float
        RMS ``phi`` below which the prior holds the estimate at 0 (``phi``'s unit), > 0.

    """

    def __init__(self, time_constant_s: float, sample_rate_hz: float, low: float, high: float,
                 min_regressor: float):
        self._lam = math.exp(-1.0 / (time_constant_s * sample_rate_hz))
        self._prior = min_regressor ** 2  # per sample
        self.low, self.high = float(low), float(high)
        # [S, Q, estimate]: a float array, shared with the compiled step (:mod:`~.kernel`).
        # The estimate is what the next sample is corrected with, before clamping.
        self._st = np.zeros(3)

    def constants(self) -> np.ndarray:
        """Return what the compiled step needs: ``[lam, prior, low, high]``."""
        return np.array([self._lam, self._prior, self.low, self.high])

    @property
    def estimate(self) -> float:
        """Return the estimate the next sample is corrected with (unclamped)."""
        return float(self._st[2])

    def forget(self) -> None:
        """Drop what was learnt: the estimate starts again at 0."""
        self._st[:] = 0.0

    def process(self, phi, r):
        """
        Return ``(r - clamp(d) phi, d)``, with ``d`` the estimate each sample was corrected with.

        ``phi`` and ``r`` are arrays of shape (n,) or floats; ``d`` is unclamped.
        """
        lam = self._lam
        if isinstance(r, float):
            s, q, used = self._st.tolist()
            s = (phi * phi + self._prior) + lam * s
            q = phi * r + lam * q
            self._st[:] = (s, q, q / s)
            return r - min(max(used, self.low), self.high) * phi, used
        phi = np.asarray(phi, dtype=float)
        r = np.asarray(r, dtype=float)
        if r.size == 0:
            return r.copy(), r.copy()
        s, _ = lfilter([1.0], [1.0, -lam], phi * phi + self._prior, zi=[lam * self._st[0]])
        q, _ = lfilter([1.0], [1.0, -lam], phi * r, zi=[lam * self._st[1]])
        d = q / s
        used = np.concatenate([[self.estimate], d[:-1]])
        self._st[:] = (s[-1], q[-1], d[-1])
        return r - np.clip(used, self.low, self.high) * phi, used
