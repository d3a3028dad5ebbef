"""
Residual evaluation, eqs. (12)-(14): the filtered magnitude compared with a threshold.

``abs_then_filter`` is the paper's ``e = LPF{|r|}``; ``filter_then_abs`` is ``e = |LPF{r}|``,
which averages zero-mean noise away before taking the magnitude and so sees smaller biases.
``LPF`` is a 2nd-order Butterworth low-pass at ``filter.cutoff_hz``, started in steady state.
"""
from __future__ import annotations

from .filters import SosFilter, butter_lowpass_sos, settling_time_s
from .params import MonitorSettings

__all__ = ["ResidualEvaluator"]


class ResidualEvaluator:
    """Filtered residual magnitude ``e`` of one constraint, with explicit filter state."""

    def __init__(self, settings: MonitorSettings):
        fs = settings.sample_rate_hz
        self._filter = SosFilter(butter_lowpass_sos(settings.filter_cutoff_hz, fs))
        self._abs_first = settings.filter_mode == "abs_then_filter"
        self.settling_time_s = settling_time_s(self._filter.sos, fs)

    def restart(self) -> None:
        """Forget the filter state; the next sample starts it in steady state."""
        self._filter.restart()

    def process(self, r):
        """Return the filtered magnitude of residuals: an array of shape (n,) or one float."""
        if self._abs_first:
            return self._filter(abs(r))
        return abs(self._filter(r))
