"""
Residual evaluation, eqs. (12)-(14): the filtered magnitude compared with a threshold.

``abs_then_filter`` is the paper's ``e = LPF{|r|}``; ``filter_then_abs`` is ``e = |LPF{r}|``,
which averages zero-mean noise away before taking the magnitude and so sees smaller biases.
``LPF`` is a 2nd-order Butterworth low-pass at ``filter.cutoff_hz``, started in steady state.

The threshold is the paper's fixed one, or one that grows with the signal the model's
uncertain parameters multiply (:data:`~.params.EXCITATION`):
``limit = threshold + gain LPF{|x|}``, the same low-pass, so that the limit follows the
excitation with the residual's own delay. A relative error ``d`` of a gain-like parameter
(``K_eq``, ``K_T G_r``) leaves ``d x`` in the residual, so ``gain >= |d|`` keeps that error
under the limit at every excitation while a small fixed part sees small faults at rest.
"""
from __future__ import annotations

from .filters import SosFilter, butter_lowpass_sos, settling_time_s
from .params import MonitorSettings

__all__ = ["ResidualEvaluator"]


class ResidualEvaluator:
    """
    Filtered residual magnitude ``e`` of one constraint and its limit, with explicit state.

    Parameters
    ----------
    settings : MonitorSettings
    threshold : float
        Fixed part of the limit, in the residual's unit.
    gain : float
        Growth of the limit per unit of the excitation's filtered magnitude; 0: fixed.

    """

    def __init__(self, settings: MonitorSettings, threshold: float = 0.0, gain: float = 0.0):
        fs = settings.sample_rate_hz
        sos = butter_lowpass_sos(settings.filter_cutoff_hz, fs)
        self._filter = SosFilter(sos)
        self._abs_first = settings.filter_mode == "abs_then_filter"
        self.threshold = float(threshold)
        self.gain = float(gain)
        self._excitation = SosFilter(sos) if self.gain > 0.0 else None
        self.settling_time_s = settling_time_s(self._filter.sos, fs)

    def restart(self) -> None:
        """Forget the filter states; the next sample starts them in steady state."""
        self._filter.restart()
        if self._excitation is not None:
            self._excitation.restart()

    def process(self, r, x=0.0):
        """
        Return ``(e, limit)``: the filtered magnitude of residuals ``r`` and its limit.

        ``r`` and the excitation ``x`` are arrays of shape (n,) or floats; ``limit`` is a
        float when the gain is 0, else shaped as ``r``.
        """
        e, limit, _ = self.evaluate(r, x)
        return e, limit

    def evaluate(self, r, x=0.0):
        """Return ``(e, limit, a)``: :meth:`process`'s and ``a = LPF{|x|}`` (0.0: no gain)."""
        e = self._filter(abs(r)) if self._abs_first else abs(self._filter(r))
        if self._excitation is None:
            return e, self.threshold, 0.0
        a = self._excitation(abs(x))
        return e, self.threshold + self.gain * a, a
