"""
Thresholds from the filtered residuals of held-out healthy data, for a chosen false-alarm rate.

Method. The filtered residual of healthy data is modelled as a stationary Gaussian process
``z(t)`` with mean ``m``, standard deviation ``s`` and derivative standard deviation ``s'``.
Rice's formula gives the rate at which it crosses a level ``u`` upwards,
``nu(u) = nu0 exp(-(u - m)² / (2 s²))`` with ``nu0 = s' / (2 pi s)``; every upward crossing of
the threshold starts a violation, so ``nu(u)`` bounds the false-alarm rate from above (a
``min_violation_s`` > 0 only lowers it). Solving ``nu(u) = rate`` gives
``u_rice = m + s sqrt(2 ln(nu0 / rate))``.

* ``abs_then_filter`` (``e = LPF{|r|}``): ``z = e``, one-sided.
* ``filter_then_abs`` (``e = |LPF{r}|``): ``z = LPF{r}``, signed, and ``|z|`` crosses ``u`` at
  either sign; the bound ``2 nu0 exp(-(u - |m|)² / (2 s²))`` gives
  ``u_rice = |m| + s sqrt(2 ln(2 nu0 / rate))``.

A residual that is mostly model error (friction, say) is not Gaussian noise, and its tail is
what the data showed. So the threshold is the larger of ``u_rice`` and the largest ``e`` seen
in the held-out data times ``1 + margin``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.filters import SosFilter, butter_lowpass_sos

__all__ = ["ThresholdChoice", "choose_threshold", "rice_level"]


@dataclass(frozen=True)
class ThresholdChoice:
    """
    A threshold and the statistics it came from (residual unit; rates per hour).

    Attributes
    ----------
    threshold : float
        ``max(rice, (1 + margin) * peak)``.
    rice : float
        Level whose Gaussian up-crossing rate is the target rate.
    peak : float
        Largest ``e`` in the held-out data.
    mean, std : float
        Of the process ``z``.
    crossings_per_hour_at_mean : float
        ``nu0``, the up-crossing rate of the mean level, in 1/h.
    heldout_s : float
        Held-out time the statistics come from [s].

    """

    threshold: float
    rice: float
    peak: float
    mean: float
    std: float
    crossings_per_hour_at_mean: float
    heldout_s: float


def rice_level(segments, fs: float, rate_per_hour: float, two_sided: bool) -> tuple:
    """
    ``(u_rice, m, s, nu0 [1/h])`` for the process given as finite ``segments``.

    Parameters
    ----------
    segments : list of ndarray
        Stretches of ``z``, each shape (n_k,), sampled at ``fs`` [Hz].
    fs : float
        Sample rate [Hz].
    rate_per_hour : float
        Target up-crossing rate [1/h], > 0.
    two_sided : bool
        Whether ``|z|`` is compared (see the module notes).

    """
    z = np.concatenate(segments)
    m = float(np.mean(z))
    s = float(np.std(z))
    dz = np.concatenate([np.diff(seg) for seg in segments]) * fs
    s_dot = float(np.sqrt(np.mean(dz * dz))) if dz.size else 0.0
    nu0 = s_dot / (2.0 * math.pi * s) * 3600.0 if s > 0 else 0.0
    base = 2.0 * nu0 if two_sided else nu0
    centre = abs(m) if two_sided else m
    if base <= rate_per_hour:
        return centre, m, s, nu0
    return centre + s * math.sqrt(2.0 * math.log(base / rate_per_hour)), m, s, nu0


def choose_threshold(r_segments, e_segments, fs: float, cutoff_hz: float, filter_mode: str,
                     rate_per_hour: float, margin: float) -> ThresholdChoice:
    """
    Threshold of one constraint from its held-out residuals.

    Parameters
    ----------
    r_segments, e_segments : list of ndarray
        Raw and filtered residuals of the same finite, warmed-up stretches.
    fs : float
        Sample rate [Hz].
    cutoff_hz : float
        The monitor's residual filter cutoff [Hz] (for ``filter_then_abs``).
    filter_mode : str
        ``abs_then_filter`` or ``filter_then_abs``.
    rate_per_hour : float
        Target false-alarm rate [1/h].
    margin : float
        Relative margin over the held-out peak, >= 0.

    """
    if filter_mode == "filter_then_abs":
        sos = butter_lowpass_sos(cutoff_hz, fs)
        z = [SosFilter(sos).process(r) for r in r_segments]
        two_sided = True
    else:
        z, two_sided = e_segments, False
    rice, m, s, nu0 = rice_level(z, fs, rate_per_hour, two_sided)
    peak = float(max(np.max(e) for e in e_segments))
    return ThresholdChoice(threshold=max(rice, (1.0 + margin) * peak), rice=rice, peak=peak,
                           mean=m, std=s, crossings_per_hour_at_mean=nu0,
                           heldout_s=sum(e.size for e in e_segments) / fs)
