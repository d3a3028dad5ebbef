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

__all__ = ["RateTrackingFilter", "SosFilter", "butter_lowpass_sos", "differentiator_sos",
           "first_order_lowpass_sos", "settling_time_s", "tustin_sos", "use_compiled_chunks"]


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
_COMPILED_CHUNK = 4096
"""Chunks up to this long go to the compiled loop, where there is one
(:func:`use_compiled_chunks`); longer ones to :func:`scipy.signal.sosfilt`."""
_compiled_chunk = None


def use_compiled_chunks(loop) -> None:
    """
    Filter chunks by ``loop(state, constants, x, y)`` from now on (the compiled step's).

    :mod:`~.kernel` hands over its compiled :func:`~.kernel.sos_chunk` when numba compiled
    the step: the same recursion as :meth:`SosFilter.step`, for a chunk, in one call, where
    :func:`scipy.signal.sosfilt` costs tens of µs a call and the steps one each a sample.
    """
    global _compiled_chunk
    _compiled_chunk = loop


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
        self._zi_flat = self._zi_unit.ravel()
        self._coef = [tuple(map(float, row)) for row in self.sos]
        self._const = self.constants()
        # [started, z0, z1 per section]: a float array, so that the compiled step
        # (:mod:`~.kernel`) and this object share one state.
        self._st = np.zeros(1 + 2 * len(self._coef))

    @property
    def zi(self):
        """Return the state, shape (n_sections, 2), or ``None`` before the first sample."""
        return self._st[1:].reshape(-1, 2).copy() if self._st[0] else None

    def restart(self) -> None:
        """Forget the state; the next sample starts the filter in steady state again."""
        self._st[0] = 0.0

    def constants(self) -> np.ndarray:
        """Return what the compiled step needs: ``[n_sections, b0 b1 b2 a1 a2 ..., zi ...]``."""
        return np.concatenate([[len(self._coef)], self.sos[:, [0, 1, 2, 4, 5]].ravel(),
                               self._zi_flat])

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
        if _compiled_chunk is not None and x.size <= _COMPILED_CHUNK:
            x = np.ascontiguousarray(x)  # (one layout: another would compile another loop)
            y = np.empty_like(x)
            _compiled_chunk(self._st, self._const, x, y)
            return y
        if x.size <= _SHORT_CHUNK:  # scipy's call overhead is tens of µs; a step is one
            return np.array([self.step(v) for v in x.tolist()])
        zi = self.zi if self._st[0] else self._zi_unit * x[0]
        y, zf = signal.sosfilt(self.sos, x, zi=zi)
        self._st[1:] = zf.ravel()
        self._st[0] = 1.0
        return y

    def step(self, x: float) -> float:
        """Filter one sample [same unit as the input] and keep the state."""
        st = self._st
        z = st[1:].tolist() if st[0] else (self._zi_flat * x).tolist()
        k = 0
        for b0, b1, b2, _a0, a1, a2 in self._coef:
            y = b0 * x + z[k]
            z[k] = b1 * x - a1 * y + z[k + 1]
            z[k + 1] = b2 * x - a2 * y
            x = y
            k += 2
        st[1:] = z
        st[0] = 1.0
        return x


def _char_poly(m: np.ndarray) -> np.ndarray:
    """``det(zI - m)`` as coefficients, highest power first (closed form up to order 2)."""
    if m.shape == (1, 1):
        return np.array([1.0, -m[0, 0]])
    if m.shape == (2, 2):
        return np.array([1.0, -(m[0, 0] + m[1, 1]), m[0, 0] * m[1, 1] - m[0, 1] * m[1, 0]])
    return np.poly(m)


class RateTrackingFilter:
    """
    A continuous-time filter discretised (Tustin) at the rate the samples really come at.

    Parameters
    ----------
    num, den : array_like
        Transfer function in s, highest power first; proper.
    fs : float
        Nominal sample rate [Hz].
    tolerance : float
        The discretisation is redone when the rate moves by more than this fraction from the
        one it was done at. 1e-4 moves a resonance of damping ratio 0.016 by a third of a
        percent of its bandwidth.

    Notes
    -----
    The state is that of a continuous-time realisation (``scipy.signal.tf2ss``), stepped by
    the trapezoidal rule over the sample period ``1 / (fs rate_scale)``; with a constant period
    that is the bilinear transform of the transfer function, as :func:`tustin_sos` gives. The
    continuous state means the same thing at any period, so it carries over when the period
    changes: the output stays continuous where re-designing a direct-form filter would step.
    Short inputs (up to 32 samples) run sample by sample, as :class:`SosFilter` does.
    For a lightly damped resonance (the joint's spring and inertia), a 2 % rate error
    discretised away moves the resonance by 2 %, which the residual would read as a model error.

    Between changes of the discretisation a chunk runs through :func:`scipy.signal.lfilter`;
    one sample runs the same recursion in plain Python. Chunks of any size give one pass, to
    rounding.

    Examples
    --------
    A second-order low-pass at 30 Hz, fed a 2 Hz sine sampled at 980 Hz by a "1 kHz" driver,
    matches the filter discretised at 980 Hz itself:

    >>> import numpy as np
    >>> x = np.sin(2 * np.pi * 2.0 * np.arange(2000) / 980.0)
    >>> w = 2 * np.pi * 30.0
    >>> tracked = RateTrackingFilter([w * w], [1.0, 0.2 * w, w * w], 1000.0)
    >>> y = tracked.process(x, np.full(x.size, 0.98))
    >>> exact = SosFilter(tustin_sos([w * w], [1.0, 0.2 * w, w * w], 980.0))(x)
    >>> bool(np.allclose(y, exact, rtol=0, atol=1e-9))
    True

    """

    def __init__(self, num, den, fs: float, tolerance: float = 1e-4):
        self._a, self._b, self._c, self._d = (np.atleast_2d(m) for m in
                                              signal.tf2ss(np.atleast_1d(num),
                                                           np.atleast_1d(den)))
        self._fs = float(fs)
        self.tolerance = float(tolerance)
        self._order = n = self._a.shape[0]
        # [started, state (n), then the discretisation the compiled step (:mod:`~.kernel`)
        # runs: rate_scale, Ad (n x n), Bd (n), Cd (n), Dd, steady state per unit (n)]
        self._st = np.zeros(1 + n + 1 + n * n + 3 * n + 1)
        self._design(1.0)

    @property
    def _s(self):
        """Return the discrete state as a list of ``order`` floats, or None before the start."""
        st = self._st
        return st[1:1 + self._order].tolist() if st[0] else None

    @_s.setter
    def _s(self, value) -> None:
        if value is None:
            self._st[0] = 0.0
        else:
            self._st[1:1 + self._order] = value
            self._st[0] = 1.0

    def _design(self, rate_scale: float) -> None:
        """Discretise at ``fs rate_scale`` and keep what running and converting need."""
        n = self._order
        h = 1.0 / (self._fs * rate_scale)
        m = np.linalg.inv(np.eye(n) - 0.5 * h * self._a)
        phi = m @ (np.eye(n) + 0.5 * h * self._a)
        gamma = 0.5 * h * (m @ self._b)
        # Trapezoidal s_{k+1} = phi s_k + gamma (u_k + u_{k+1}) with y_k = C s_k + D u_k is, in
        # the state shat = s - gamma u, the discrete system (phi, (phi + I) gamma, C, C gamma + D).
        self._ad, self._bd = phi, (phi + np.eye(n)) @ gamma
        self._cd, self._dd = self._c, self._c @ gamma + self._d
        self._gamma = gamma[:, 0]
        # SISO: det(zI - A + B C) = det(zI - A) (1 + C (zI - A)^-1 B), so the numerator is
        # that polynomial plus (D - 1) times the denominator.
        den = _char_poly(self._ad)
        self._num = _char_poly(self._ad - self._bd @ self._cd) + (self._dd[0, 0] - 1.0) * den
        self._den = den
        # lfilter's state z = T O shat: O the observability matrix, T Toeplitz in den.
        obs = np.vstack([self._cd @ np.linalg.matrix_power(self._ad, i) for i in range(n)])
        toeplitz = np.array([[den[i - j] if i >= j else 0.0 for j in range(n)]
                             for i in range(n)])
        self._to_z = toeplitz @ obs
        self._from_z = np.linalg.inv(self._to_z)
        self._steady = np.linalg.solve(np.eye(n) - self._ad, self._bd[:, 0]).tolist()  # per unit
        self._step = ([tuple(r) for r in self._ad.tolist()], self._bd[:, 0].tolist(),
                      self._cd[0].tolist(), float(self._dd[0, 0]))
        self.rate_scale = rate_scale
        self._st[1 + n:] = np.concatenate([[rate_scale], self._ad.ravel(), self._bd[:, 0],
                                           self._cd[0], self._dd[0], self._steady])

    @property
    def sos(self) -> np.ndarray:
        """Return the current discretisation in second-order sections, shape (n, 6)."""
        return signal.tf2sos(self._num, self._den)

    def restart(self) -> None:
        """Forget the state; the next sample starts the filter in steady state again."""
        self._st[0] = 0.0

    def _follow(self, rate_scale: float, u: float) -> None:
        """Re-discretise at ``rate_scale`` before input ``u``, keeping the continuous state."""
        if self._s is not None:
            s = np.array(self._s) + self._gamma * u  # the continuous state at this sample
            self._design(rate_scale)
            self._s = (s - self._gamma * u).tolist()
        else:
            self._design(rate_scale)

    def _moved(self, rate_scale: np.ndarray) -> np.ndarray:
        return np.abs(rate_scale / self.rate_scale - 1.0) > self.tolerance

    def step(self, u: float, rate_scale: float = 1.0) -> float:
        """Filter one sample, taken ``1 / (fs rate_scale)`` after the previous one."""
        if abs(rate_scale / self.rate_scale - 1.0) > self.tolerance:
            self._follow(rate_scale, u)
        s = self._s
        if s is None:
            s = [g * u for g in self._steady]
        ad, bd, cd, dd = self._step
        if self._order == 2:  # unrolled: the joint's resonance, once per sample in the node
            s0, s1 = s
            (a00, a01), (a10, a11) = ad
            self._s = [a00 * s0 + a01 * s1 + bd[0] * u, a10 * s0 + a11 * s1 + bd[1] * u]
            return cd[0] * s0 + cd[1] * s1 + dd * u
        y = sum(c * v for c, v in zip(cd, s)) + dd * u
        self._s = [sum(a * v for a, v in zip(row, s)) + b * u for row, b in zip(ad, bd)]
        return y

    def process(self, u: np.ndarray, rate_scale) -> np.ndarray:
        """
        Filter a chunk: ``u`` shape (n,), ``rate_scale`` a float or shape (n,).

        Returns
        -------
        y : ndarray, shape (n,)

        """
        u = np.asarray(u, dtype=float)
        scale = np.broadcast_to(np.asarray(rate_scale, dtype=float), u.shape)
        if u.size <= _SHORT_CHUNK:
            return np.array([self.step(a, b) for a, b in zip(u.tolist(), scale.tolist())])
        y = np.empty_like(u)
        i = 0
        while i < u.size:
            if abs(scale[i] / self.rate_scale - 1.0) > self.tolerance:
                self._follow(float(scale[i]), float(u[i]))
            moved = self._moved(scale[i:])
            stop = u.size if not moved.any() else i + int(np.argmax(moved))
            if self._s is None:
                self._s = [g * float(u[i]) for g in self._steady]
            y[i:stop], zf = signal.lfilter(self._num, self._den, u[i:stop],
                                           zi=self._to_z @ np.array(self._s))
            self._s = (self._from_z @ zf).tolist()
            i = stop
        return y

    def __call__(self, u, rate_scale=1.0):
        """Filter a float (one sample) or an array (a chunk)."""
        return self.step(u, rate_scale) if isinstance(u, float) else self.process(u, rate_scale)
