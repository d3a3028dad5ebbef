"""
IIR filters in second-order sections with explicit state.

A filter is a description (its ``sos`` array, shape ``(n_sections, 6)`` as in scipy.signal) and a
state (``zi``, shape ``(n_sections, 2)``). :class:`SosFilter` holds both and starts in steady state
for its first input sample, so that a constant signal passes without a start-up transient whatever
its value (``docs/method.md``, Filters). Processing a signal in chunks of any size gives the same
output as processing it in one pass, because the state is carried exactly from one call to the
next.
"""
from __future__ import annotations

import math

import numpy as np
from scipy import signal

__all__ = ["SosFilter", "butter_lowpass_sos", "differentiator_sos", "first_order_lowpass_sos",
           "settling_time_s", "tustin_sos"]


def tustin_sos(num, den, fs: float) -> np.ndarray:
    """
    Discretise a continuous transfer function with the bilinear (Tustin) transform.

    Parameters
    ----------
    num, den : array_like
        Polynomial coefficients in s, highest power first.
    fs : float
        Sample rate [Hz].

    Returns
    -------
    sos : ndarray, shape (n_sections, 6)

    """
    numd, dend = signal.bilinear(np.atleast_1d(num), np.atleast_1d(den), fs=fs)
    # First-order systems give a single section with zero second-order terms.
    return signal.tf2sos(numd, dend)


def butter_lowpass_sos(cutoff_hz: float, fs: float, order: int = 2) -> np.ndarray:
    """
    Butterworth low-pass, the residual filter of eqs. (12)-(14).

    Parameters
    ----------
    cutoff_hz : float
        -3 dB frequency [Hz], below ``fs / 2``.
    fs : float
        Sample rate [Hz].
    order : int
        Filter order; the paper uses 2.

    """
    return signal.butter(order, cutoff_hz, btype="low", fs=fs, output="sos")


def first_order_lowpass_sos(cutoff_hz: float, fs: float) -> np.ndarray:
    """``w / (s + w)`` with ``w = 2 pi cutoff_hz``, Tustin at ``fs``."""
    w = 2.0 * math.pi * cutoff_hz
    return tustin_sos([w], [1.0, w], fs)


def differentiator_sos(cutoff_hz: float, fs: float) -> np.ndarray:
    """
    Band-limited differentiator ``w s / (s + w)``, Tustin at ``fs``.

    Its output is the derivative of its input, low-passed by the same first-order filter as
    :func:`first_order_lowpass_sos`, so a signal and a derivative filtered with the pair have the
    same delay. Gain at DC is zero; at ``fs / 2`` it is ``2 fs`` [1/s].
    """
    w = 2.0 * math.pi * cutoff_hz
    return tustin_sos([w, 0.0], [1.0, w], fs)


def settling_time_s(sos: np.ndarray, fs: float, fraction: float = 1e-3) -> float:
    """
    Time for the slowest pole's envelope to decay to ``fraction`` of its start [s].

    Parameters
    ----------
    sos : ndarray, shape (n_sections, 6)
        The filter in second-order sections.
    fs : float
        Sample rate [Hz].
    fraction : float
        Residual fraction of a transient, in (0, 1).

    """
    poles = np.concatenate([np.roots(s[3:]) for s in np.atleast_2d(sos)])
    radius = float(np.max(np.abs(poles))) if poles.size else 0.0
    if radius == 0.0:
        return 0.0
    if radius >= 1.0:
        raise ValueError(f"filter is not stable: pole radius {radius:.6f} >= 1")
    return math.log(fraction) / math.log(radius) / fs


_SHORT_CHUNK = 32
"""Chunks up to this long are filtered by :meth:`SosFilter.step`, sample by sample."""


class SosFilter:
    """
    A stateful filter in second-order sections.

    Parameters
    ----------
    sos : array_like, shape (n_sections, 6)
        The filter, as returned by :func:`scipy.signal.butter` with ``output="sos"``.

    Notes
    -----
    The state is ``None`` until the first sample; it is then set with
    :func:`scipy.signal.sosfilt_zi` scaled by that sample, which is the state the filter would
    have after an infinitely long constant input of that value.

    Calling the filter with an array runs :func:`scipy.signal.sosfilt` over it; calling it with
    a float runs the same transposed direct form II recursion, in the same order of operations,
    in plain Python, which costs a microsecond instead of tens. Both share one state, so a
    stream may mix them freely.

    Examples
    --------
    A constant passes without a start-up transient, and a chunked run equals one pass:

    >>> import numpy as np
    >>> lowpass = SosFilter(butter_lowpass_sos(5.0, 1000.0))
    >>> np.round(lowpass(np.full(3, 7.5)), 9).tolist()
    [7.5, 7.5, 7.5]
    >>> x = np.random.default_rng(1).standard_normal(500)
    >>> one = SosFilter(lowpass.sos)(x)
    >>> f = SosFilter(lowpass.sos)
    >>> chunked = np.concatenate([f(x[:7]), [f(float(x[7]))], f(x[8:])])
    >>> bool(np.allclose(one, chunked, rtol=1e-12, atol=0.0))
    True

    """

    def __init__(self, sos):
        self.sos = np.array(sos, dtype=float, copy=True)
        self._zi_unit = signal.sosfilt_zi(self.sos)
        self._coef = [tuple(map(float, row)) for row in self.sos]
        self._z = None  # state as a flat list [z0, z1] per section, or None before the start

    @property
    def zi(self):
        """Return the state, shape (n_sections, 2), or ``None`` before the first sample."""
        return None if self._z is None else np.array(self._z).reshape(-1, 2)

    def restart(self) -> None:
        """Forget the state; the next sample starts the filter in steady state again."""
        self._z = None

    def __call__(self, x):
        """Filter a float (one sample) or an array of shape (n,) (a chunk)."""
        return self.step(x) if isinstance(x, float) else self.process(x)

    def process(self, x: np.ndarray) -> np.ndarray:
        """
        Filter a chunk of samples and keep the final state.

        Parameters
        ----------
        x : ndarray, shape (n,)
            Input samples, finite.

        Returns
        -------
        y : ndarray, shape (n,)

        """
        x = np.asarray(x, dtype=float)
        if x.size == 0:
            return x.copy()
        if x.size <= _SHORT_CHUNK:  # scipy's call overhead is tens of µs; a step is one
            return np.array([self.step(v) for v in x.tolist()])
        zi = self._zi_unit * x[0] if self._z is None else self.zi
        y, zf = signal.sosfilt(self.sos, x, zi=zi)
        self._z = zf.ravel().tolist()
        return y

    def step(self, x: float) -> float:
        """Filter one sample [same unit as the input] and keep the state."""
        z = self._z
        if z is None:
            z = self._z = (self._zi_unit * x).ravel().tolist()
        k = 0
        for b0, b1, b2, _a0, a1, a2 in self._coef:
            y = b0 * x + z[k]
            z[k] = b1 * x - a1 * y + z[k + 1]
            z[k + 1] = b2 * x - a2 * y
            x = y
            k += 2
        return x
