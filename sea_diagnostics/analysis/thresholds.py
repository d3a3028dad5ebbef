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

**Scaled thresholds** (:func:`choose_scaled_threshold`). The limit is ``b + g a`` with ``a``
the filtered magnitude of the constraint's excitation (:data:`~..core.params.EXCITATION`).
For a gain ``g`` the process is ``z = e - g a`` (a violation starts where ``z`` crosses
``b`` upwards), and ``b(g)`` is chosen from ``z`` as above (one-sided). The gain is the one
of a grid over ``[0, max e / a]`` that gives the lowest mean limit ``b(g) + g mean(a)`` over
the held-out data, the most sensitive threshold on average that still keeps the promise there,
plus ``g_ci``: what the parameters' 95 % intervals say the error may be beyond what the
held-out data showed (the data were fitted with the estimate, not with the truth). ``g = 0``
is the fixed threshold when that is the best one.

Every statistic is taken block by block (:mod:`.moments`): a segment is an array or a
:class:`~.moments.Lazy` read from disk, so that hours of held-out data take bounded memory.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.filters import SosFilter, butter_lowpass_sos
from .moments import Lazy, Moments, ProcessMoments, blocks_of, size_of

__all__ = ["ThresholdChoice", "choose_scaled_threshold", "choose_threshold", "filtered",
           "process_moments", "process_statistics", "promise", "rice_level", "rice_rate",
           "scaled_process"]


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
    gain : float
        Of a scaled threshold (``threshold`` is then its base); 0 for a fixed one.
    gain_ci : float
        The part of ``gain`` that comes from the parameters' confidence intervals.

    """

    threshold: float
    rice: float
    peak: float
    mean: float
    std: float
    crossings_per_hour_at_mean: float
    heldout_s: float
    gain: float = 0.0
    gain_ci: float = 0.0


def process_moments(segments) -> ProcessMoments:
    """Return the :class:`~.moments.ProcessMoments` of the process given as ``segments``."""
    pm = ProcessMoments()
    for seg in segments:
        pm.add_segment(seg)
    return pm


def process_statistics(segments, fs: float) -> tuple:
    """``(m, s, nu0 [1/h])`` of the process given as finite ``segments`` sampled at ``fs``."""
    return process_moments(segments).statistics(fs)


def rice_rate(stats: tuple, level: float, two_sided: bool) -> float:
    """
    Up-crossing rate [1/h] of ``level`` by a Gaussian process of statistics ``stats``.

    ``stats`` is :func:`process_statistics`; with ``two_sided``, crossings of ``|z|``.
    """
    m, s, nu0 = stats
    if not s > 0.0:
        return 0.0 if level > abs(m) else math.inf
    centre = abs(m) if two_sided else m
    return (2.0 if two_sided else 1.0) * nu0 * math.exp(-0.5 * ((level - centre) / s) ** 2)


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
    return _rice_level(process_statistics(segments, fs), rate_per_hour, two_sided)


def _rice_level(stats: tuple, rate_per_hour: float, two_sided: bool) -> tuple:
    m, s, nu0 = stats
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
        z = [filtered(r, butter_lowpass_sos(cutoff_hz, fs)) for r in r_segments]
        two_sided = True
    else:
        z, two_sided = e_segments, False
    rice, m, s, nu0 = rice_level(z, fs, rate_per_hour, two_sided)
    peak = max(float(np.max(x)) for e in e_segments for x in blocks_of(e) if x.size)
    return ThresholdChoice(threshold=max(rice, (1.0 + margin) * peak), rice=rice, peak=peak,
                           mean=m, std=s, crossings_per_hour_at_mean=nu0,
                           heldout_s=sum(map(size_of, e_segments)) / fs)


def filtered(seg, sos):
    """Return segment ``seg`` through a fresh :class:`SosFilter` of ``sos`` (a lazy one, lazy)."""
    if isinstance(seg, np.ndarray):
        return SosFilter(sos).process(seg)

    def blocks():
        f = SosFilter(sos)  # over the segment, block by block
        return (f.process(x) for x in seg.blocks())
    return Lazy(seg.size, blocks)


def _pairs(e_segments, a_segments):
    """Yield ``(e, a, continues)`` block by block over the segments of both."""
    for e_seg, a_seg in zip(e_segments, a_segments):
        first = True
        for e, a in zip(blocks_of(e_seg), blocks_of(a_seg)):
            yield e, a, not first
            first = False


def choose_scaled_threshold(e_segments, a_segments, fs: float, rate_per_hour: float,
                            margin: float, gain_ci: float, grid: int = 41) -> ThresholdChoice:
    """
    Choose base and gain of a threshold that scales with the excitation (module notes).

    Parameters
    ----------
    e_segments, a_segments : list of ndarray
        Filtered residual magnitudes and filtered excitation magnitudes of the same finite,
        warmed-up held-out stretches.
    fs : float
        Sample rate [Hz].
    rate_per_hour : float
        Target false-alarm rate [1/h].
    margin : float
        Relative margin over the held-out peak of ``e - g a``, >= 0.
    gain_ci : float
        Gain the parameters' confidence intervals add, >= 0.
    grid : int
        Gains tried between 0 and the largest ``e / a``.

    """
    top, excitation = 0.0, Moments()
    for e, a, _ in _pairs(e_segments, a_segments):
        with np.errstate(divide="ignore", invalid="ignore"):
            ratios = e / a
        finite = ratios[np.isfinite(ratios)]
        top = max(top, float(np.max(finite))) if finite.size else top
        excitation.add(a)
    gains = np.linspace(0.0, top, grid)
    moments = [ProcessMoments() for _ in gains]
    for e, a, continues in _pairs(e_segments, a_segments):
        for g, pm in zip(gains, moments):
            pm.add(e - g * a, continues)
    heldout_s = excitation.n / fs
    best = None
    for g, pm in zip(gains, moments):
        rice, m, s, nu0 = _rice_level(pm.statistics(fs), rate_per_hour, two_sided=False)
        peak = pm.peak
        base = max(rice, peak + margin * abs(peak))
        cost = base + g * excitation.mean
        if base > 0.0 and (best is None or cost < best[0]):
            best = (cost, g, base, rice, peak, m, s, nu0)
    if best is None:  # nothing positive: the residual is zero throughout
        return ThresholdChoice(threshold=0.0, rice=0.0, peak=0.0, mean=0.0, std=0.0,
                               crossings_per_hour_at_mean=0.0, heldout_s=heldout_s)
    _, g, base, rice, peak, m, s, nu0 = best
    return ThresholdChoice(threshold=base, rice=rice, peak=peak, mean=m, std=s,
                           crossings_per_hour_at_mean=nu0, heldout_s=heldout_s,
                           gain=float(g) + gain_ci, gain_ci=gain_ci)


def scaled_process(e_seg, a_seg, gain: float):
    """Return the segment ``e - gain a`` of a scaled threshold's Rice process."""
    if isinstance(e_seg, np.ndarray):
        return e_seg - gain * a_seg
    return Lazy(e_seg.size, lambda: (e - gain * a for e, a, _ in _pairs([e_seg], [a_seg])))


def promise(parts, fs: float, level: float, two_sided: bool) -> tuple:
    """
    Return what a threshold promises: ``(pooled, lowest, highest)`` false alarms per hour.

    ``parts`` is the process of each held-out part (a list of segment lists: per recording,
    or quarters of one); ``pooled`` is Rice's rate at ``level`` from all of them, the others
    the range of the rates each part's own statistics give, so that a part unlike the others
    shows. A part of fewer than two samples is left out.
    """
    parts = [p for p in parts if sum(map(size_of, p)) > 1]
    each = [process_moments(p) for p in parts]
    pooled = ProcessMoments()
    for pm in each:
        pooled.merge(pm)
    rates = [rice_rate(pm.statistics(fs), level, two_sided) for pm in each]
    return rice_rate(pooled.statistics(fs), level, two_sided), min(rates), max(rates)
