"""
The CUSUM evaluation of each constraint from healthy data: whitening, scale and threshold.

Method (``docs/calibration.md``, Sequential evaluation):

- **Whitening** from the fit part: the autoregressive model ``r_k = c + a_1 r_(k-1) + ... +
  a_p r_(k-p) + w_k`` fitted by least squares on the monitor's healthy residual, each stretch
  alone (no lag crosses a gap or a recording's edge). The whitened residual's mean is ``c``
  and its scale the innovations' standard deviation. An order whose ``1 - a_1 - ... - a_p``
  is below :data:`MIN_DC_GAIN` would hide a constant shift; the order is lowered until it is
  not (0: no whitening).
- **Threshold** ``h`` for the target false-alarm rate: Siegmund's approximation of the
  one-sided CUSUM's mean run length for independent standard normal samples,
  ``ARL(h) = (exp(2 k b) - 2 k b - 1) / (2 k^2)`` samples with ``b = h + 1.166`` and ``k`` the
  drift, two sides giving twice the rate; and at least ``1 + margin`` times the largest
  statistic the held-out data reached (the residual is not exactly Gaussian nor white: the
  tail the data showed wins).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from ..core.detector import Level
from ..core.monitor import JointMonitor
from ..core.params import CusumParams, JointParams
from .moments import Moments, blocks_of, size_of

__all__ = ["CusumChoice", "MIN_DC_GAIN", "choose_cusum", "fit_whitening", "siegmund_level",
           "siegmund_rate"]

MIN_DC_GAIN = 0.05
"""Least ``1 - sum(a)`` of a whitening: the share of a constant shift it keeps."""

_SIEGMUND_OFFSET = 1.166
"""Siegmund's correction of the threshold for the overshoot of a Gaussian sum [SDs]."""


def siegmund_rate(h: float, drift: float, fs: float) -> float:
    """
    Return the false alarms per hour of a two-sided CUSUM of white standard normal samples.

    Parameters
    ----------
    h, drift : float
        Threshold and drift ``k`` [SDs], > 0.
    fs : float
        Sample rate [Hz].

    Examples
    --------
    With ``k = 0.25`` and ``h = 40`` at 1 kHz, about one false alarm in 970 hours:

    >>> round(1.0 / siegmund_rate(40.0, 0.25, 1000.0))
    966

    """
    x = 2.0 * drift * (h + _SIEGMUND_OFFSET)
    arl = (math.expm1(x) - x) / (2.0 * drift * drift)  # samples, one side
    return 2.0 * 3600.0 * fs / arl


def siegmund_level(rate_per_hour: float, drift: float, fs: float) -> float:
    """Return the ``h`` [SDs] whose :func:`siegmund_rate` is ``rate_per_hour`` (bisection)."""
    low, high = 0.0, 1.0
    while siegmund_rate(high, drift, fs) > rate_per_hour:
        low, high = high, 2.0 * high
    for _ in range(60):
        mid = 0.5 * (low + high)
        low, high = (mid, high) if siegmund_rate(mid, drift, fs) > rate_per_hour else (low, mid)
    return high


def fit_whitening(segments, order: int) -> tuple:
    """
    Fit ``r_k = c + a_1 r_(k-1) + ... + a_p r_(k-p) + w_k`` to healthy residual ``segments``.

    Parameters
    ----------
    segments : list of ndarray or Lazy
        Finite stretches of the residual, each shape (n_k,), read block by block.
    order : int
        Largest ``p``, >= 0; lowered while ``1 - sum(a) < MIN_DC_GAIN``.

    Returns
    -------
    a : tuple of float
        ``a_1 ... a_p``.
    mean, sigma : float
        ``c`` and the standard deviation of ``w`` [the residual's unit].

    """
    for p in range(order, -1, -1):
        segs = [s for s in segments if size_of(s) > p + 1]
        if not segs:
            continue
        spread = Moments()
        for seg in segs:
            for x in blocks_of(seg):
                spread.add(x)
        scale = spread.std or 1.0  # for the conditioning
        xtx = np.zeros((p + 1, p + 1))
        xty = np.zeros(p + 1)
        for x, y in _lagged_blocks(segs, p, scale):
            xtx += x.T @ x
            xty += x.T @ y
        beta = np.linalg.lstsq(xtx, xty, rcond=None)[0]
        a = beta[1:]
        if p and not 1.0 - float(np.sum(a)) >= MIN_DC_GAIN:
            continue
        innovations = Moments()
        for x, y in _lagged_blocks(segs, p, scale):
            innovations.add(y - x @ beta)
        sigma = innovations.std * scale
        return tuple(float(v) for v in a), float(beta[0]) * scale, sigma
    raise ValueError(f"no stretch of the residual is longer than 1 sample, got "
                     f"{[size_of(s) for s in segments]}")


def _lagged_blocks(segments, p: int, scale: float):
    """Yield ``(regressors, r_k)`` of :func:`_lagged` over each segment, block by block."""
    for seg in segments:
        carry = np.empty(0)  # the segment's last p samples so far
        for x in blocks_of(seg):
            ext = np.concatenate([carry, x / scale])
            if ext.size > p:
                yield _lagged(ext, p), ext[p:]
            carry = ext[-p:] if p else np.empty(0)  # (all of it when shorter)


def _lagged(seg: np.ndarray, p: int) -> np.ndarray:
    """Regressors ``[1, r_(k-1) ... r_(k-p)]`` for ``k = p ... n - 1``, shape (n - p, p + 1)."""
    n = seg.size - p
    return np.column_stack([np.ones(n)] + [seg[p - i:p - i + n] for i in range(1, p + 1)])


@dataclass(frozen=True)
class CusumChoice:
    """
    The CUSUM of one constraint and what it came from.

    Attributes
    ----------
    params : CusumParams
        What is written (``cusum.*.<c>``).
    siegmund : float
        ``h`` for the target rate by Siegmund's approximation [SDs].
    peak : float
        Largest statistic on the held-out data [SDs].
    dc_gain : float
        ``1 - sum(a)``: the share of a constant shift the whitening keeps.
    shift_per_sd : float
        The constant shift of the residual that moves the normalised one by 1 SD
        [the residual's unit]: ``sigma / dc_gain``.
    heldout_s : float
        Held-out time the peak comes from [s].

    """

    params: CusumParams
    siegmund: float
    peak: float
    dc_gain: float
    shift_per_sd: float
    heldout_s: float


def choose_cusum(joint: JointParams, settings, fit_residuals: dict, heldout_parts,
                 rate_per_hour: float, margin: float, order: int, drift: float) -> dict:
    """
    Choose the CUSUM of each enabled constraint of ``joint``.

    Parameters
    ----------
    joint : JointParams
        Identified, with its thresholds.
    settings : MonitorSettings
        The monitor's settings (sample rate, filters).
    fit_residuals : dict
        Constraint -> finite stretches of its residual on the fit part.
    heldout_parts : list of JointRecord or StoredPart
        Held-out healthy data, read block by block.
    rate_per_hour : float
        Target false alarms per hour per constraint, > 0.
    margin : float
        ``h`` stays at least ``1 + margin`` times the held-out peak.
    order, drift : int, float
        Largest whitening order; ``k`` [SDs].

    Returns
    -------
    dict
        Constraint -> :class:`CusumChoice`.

    """
    fs = settings.sample_rate_hz
    siegmund = siegmund_level(rate_per_hour, drift, fs)
    fitted = {}
    for c in joint.constraints:
        a, mean, sigma = fit_whitening(fit_residuals[c], order)
        # h too high to be reached: the held-out run measures the statistic's peak.
        fitted[c] = CusumParams(threshold=1e150, sigma=max(sigma, 1e-300), mean=mean,
                                drift=drift, whitening=a)
    probe = dataclasses.replace(joint, cusum=MappingProxyType(fitted))
    peak = dict.fromkeys(joint.constraints, 0.0)
    used = dict.fromkeys(joint.constraints, 0)
    for part in heldout_parts:
        monitor = JointMonitor(probe, settings)
        for b in part.blocks():
            for c, o in monitor.process(b.t, b.signals).items():
                ok = (o.level != Level.WARMUP) & ~o.invalid & np.isfinite(o.e)
                if ok.any():
                    peak[c] = max(peak[c], float(np.max(o.e[ok])))
                    used[c] += int(ok.sum())
    out = {}
    for c, p in fitted.items():
        h = max(siegmund, (1.0 + margin) * peak[c])
        dc = 1.0 - sum(p.whitening)
        out[c] = CusumChoice(params=dataclasses.replace(p, threshold=h), siegmund=siegmund,
                             peak=peak[c], dc_gain=dc, shift_per_sd=p.sigma / dc,
                             heldout_s=used[c] / fs)
    return out
