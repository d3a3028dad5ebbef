"""
The frozen-reading check's limits from held-out healthy data (``docs/method.md``, Frozen readings).

For each sensor a joint reads, from its held-out healthy readings:

* ``share``: the share of samples equal to the one before, and ``longest``: the most repeats
  in a row seen. The data may not show the joint at rest, where an encoder whose noise is
  under its resolution reads one value for as long as it rests; so the share at rest is
  computed too: with the reading's resolution ``q`` (its smallest change) and its noise
  ``sigma`` before quantisation (from the second differences, which motion hardly has:
  ``sd^2 = sigma^2 + q^2 / 12``, in the quietest tenth of the data, :func:`_noise_sd`), a
  true value at the middle of a step repeats with probability ``sum_k P_k^2``, ``P_k`` the
  chance of reading step ``k``. A healthy run of ``N`` repeats starts about ``fs (1 - p)
  p^N`` times a second when samples repeat independently with probability ``p``, so
  ``N_rate``, the least ``N`` whose rate is the target false-alarm rate for the larger of
  the two shares, and ``N = max(N_rate, (1 + margin) longest, 2)`` bound the repeats of a
  healthy reading, moving or at rest. When ``N`` samples last at most ``within_s``, the
  reading's noise alone tells a frozen sensor: ``max_repeats = N``, no motion needed.
* First with a **tolerance** ``tol``: a reading within ``tol`` of the one before repeats it,
  so that a frozen sensor whose last bit flickers, or whose noise collapsed, is seen too.
  ``tol`` is 1.5 steps ``q`` of a quantised reading (a change of one step either way, and
  not of two), else :data:`TOLERANCE_SD` of the SD of a healthy difference (``sqrt 2
  sigma``); the share at rest is then ``erf(band / (2 sigma))``, with ``band = 1.5 q`` (``tol``
  unquantised): a difference of two noisy readings of one value is ``N(0, 2 sigma^2)``, and
  within one step after quantisation where it is within 1.5 steps before. The share and the
  longest run are counted with ``tol``. When
  ``N`` so chosen lasts at most ``within_s``, that is the check (``frozen.tolerance = tol``);
  else the same without a tolerance, as above.
* Otherwise (an encoder that reads one value at rest) a sensor of the spring relation is
  checked against the value that relation gives it: ``max_repeats`` is the samples of
  :data:`GATE_S`, and ``motion`` is ``1 + margin`` times the larger of how far that value
  (smoothed, :func:`~..core.frozen.smooth`) moved within a healthy run of more repeats, and
  the sum of what may move it while the reading rightly holds: the true value, by up to a
  step and 4 SDs of the reading's noise (a slow motion, near a reversal, seen by no change);
  the relation's noise, over an hour ``6 sqrt(2)`` SDs of the smoothed value (the noise from
  the second differences); and the gear train's play ``backlash_rad`` (``G_r`` times it for
  ``theta_m``, ``K_eq`` times it for ``tau_sea``), within which the angles move apart while
  the torque stays.
* Else the sensor is not checked (``max_repeats`` 0), and the reason says why.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..core.frozen import IMPLIED, implied, repeats_of, smooth, smoothing_gain
from ..io.recording import JointRecord

__all__ = ["FrozenChoice", "GATE_S", "TOLERANCE_SD", "choose_frozen", "resolution",
           "share_at_rest"]

GATE_S = 0.005
"""Repeats a motion-gated sensor may show before its check counts them [s]."""
_REACH_SD = 6.0 * math.sqrt(2.0)
"""The reach over an hour of the difference of two smoothed noise samples, in their SDs."""
_WINDOW = 100
"""Samples per window of :func:`_noise_sd`."""
_HOLD_SD = 4.0
"""The reach of a reading's noise, in its SDs, over which a true value may move unseen."""
TOLERANCE_SD = 0.1
"""The tolerance of a reading that is not quantised, in SDs of a healthy difference."""


@dataclass(frozen=True)
class FrozenChoice:
    """
    The frozen check chosen for one sensor.

    Attributes
    ----------
    max_repeats : int
        ``frozen.max_repeats.<sensor>`` [samples]; 0: not checked.
    motion : float
        ``frozen.motion.<sensor>``, in the sensor's unit; 0: repeats count alone.
    share : float
        Share of the held-out samples equal to the one before.
    longest : int
        Most repeats in a row in the held-out data [samples].
    how : str
        How it was chosen, or why the sensor is not checked.
    tolerance : float
        ``frozen.tolerance.<sensor>``, in the sensor's unit; 0: bit-identical repeats.

    """

    max_repeats: int
    motion: float
    share: float
    longest: int
    how: str
    tolerance: float = 0.0


def _rate_repeats(share: float, fs: float, rate_per_hour: float) -> float:
    """Return the least ``N`` with ``fs (1 - share) share^N`` per second at most the rate."""
    if share <= 0.0:
        return 1.0
    if share >= 1.0:
        return math.inf
    starts_per_hour = 3600.0 * fs * (1.0 - share)
    return max(1.0, math.ceil(math.log(rate_per_hour / starts_per_hour) / math.log(share)))


def _share(parts, s: str, tolerance: float = 0.0) -> tuple:
    """Return the share of samples of ``s`` that repeat the one before, and the longest run."""
    n = same = longest = 0
    for part in parts:
        last, carried = math.nan, 0.0
        for y in part.column(s):
            r, _ = repeats_of(y, last, carried, tolerance=tolerance)
            n += y.size
            same += int(np.count_nonzero(r > 0))
            longest = max(longest, int(r.max()) if r.size else 0)
            if y.size:
                last, carried = float(y[-1]), float(r[-1])
    return same / max(n - len(parts), 1), longest


def resolution(y) -> float:
    """
    Return the step of a quantised reading ``y``: an array, shape (n,), or a function.

    Its smallest change, when (almost) every change is a whole number of it; 0 for a
    reading that is not quantised (or never changes). A function ``y()`` returns a fresh
    iterator over the reading's blocks, in order (three passes).
    """
    blocks = (lambda: iter((y,))) if isinstance(y, np.ndarray) else y
    top = 0.0
    for x in blocks():
        x = x[np.isfinite(x)]
        top = max(top, float(np.max(np.abs(x), initial=0.0)))
    floor = 1e-12 * max(top, 1e-300)

    def changes():
        last = np.empty(0)  # the last finite reading so far
        for x in blocks():
            x = np.concatenate([last, x[np.isfinite(x)]])
            d = np.abs(np.diff(x))
            yield d[d > floor]
            last = x[-1:]
    q = min((float(d.min()) for d in changes() if d.size), default=0.0)
    if not q:
        return 0.0
    whole = total = 0
    for d in changes():
        steps = d / q
        whole += int(np.count_nonzero(np.abs(steps - np.round(steps)) < 1e-3))
        total += d.size
    return q if whole / total > 0.99 else 0.0


def share_at_rest(sigma: float, q: float) -> float:
    """
    Return the chance that a reading at rest repeats.

    Its noise is ``sigma`` and its steps ``q`` (0: not quantised, the chance is 0); the true
    value is at the middle of a step, where the chance is largest.
    """
    if q <= 0.0:
        return 0.0
    if sigma <= 0.0:
        return 1.0
    k = np.arange(-math.ceil(8.0 * sigma / q) - 2, math.ceil(8.0 * sigma / q) + 3)
    edges = (np.concatenate([k - 0.5, [k[-1] + 0.5]]) * q) / (sigma * math.sqrt(2.0))
    cdf = 0.5 * (1.0 + np.array([math.erf(x) for x in edges]))
    return float(np.sum(np.diff(cdf) ** 2))


def _noise_sd(u, percentile: float) -> float:
    """
    Return the per-sample noise SD of ``u`` from its second differences (motion hardly has).

    The SD of the second differences in windows of :data:`_WINDOW` samples (never across a
    missing one), divided by ``sqrt 6``, at ``percentile`` of the windows: a low one for the
    quietest stretches (jittered stamps and fast motion add to the differences, so that a
    reading would look noisier than it is at rest), a high one for the noise's reach.
    ``u`` is an array, shape (n,), or an iterable of its blocks in order.
    """
    sds, carry, left = [], np.empty(0), np.empty(0)
    for x in ((u,) if isinstance(u, np.ndarray) else u):
        x = np.concatenate([carry, x])
        carry = x[-2:]
        d2 = np.concatenate([left, x[2:] - 2.0 * x[1:-1] + x[:-2]])  # NaN: a missing sample
        k = d2.size // _WINDOW
        w = d2[:k * _WINDOW].reshape(k, _WINDOW)
        left = d2[k * _WINDOW:]
        full = np.isfinite(w).sum(axis=1) >= _WINDOW // 2
        if full.any():
            sds.append(np.nanstd(w[full], axis=1))
    if not sds:
        return 0.0
    return float(np.percentile(np.concatenate(sds), percentile)) / math.sqrt(6.0)


def _concatenated(parts, s: str):
    """Return a function giving sensor ``s`` of every part, one stream of blocks."""
    return lambda: (y for part in parts for y in part.column(s))


def _moved(part, s: str, joint, inv_k: float, a: float, gate: int) -> tuple:
    """
    Return how far the relation's value of ``s`` moved in long runs, and its noise.

    How far the smoothed value moved within healthy runs of more than ``gate`` repeats in
    ``part``, and the high noise SD of that value (:func:`_noise_sd`, 90th percentile).
    """
    moved, state = 0.0, math.nan
    # the reading and its repeats before the block, and the smoothed value where its run began
    last, carried, start = math.nan, 0.0, math.nan

    def implied_blocks():
        for b in part.blocks():
            yield b, implied(s, b.signals, joint.gear_ratio, inv_k)
    for b, u in implied_blocks():
        y = np.asarray(b.signals[s], dtype=float)
        r, since = repeats_of(y, last, carried)
        sm, state = smooth(u, a, state)
        at_start = np.where(since >= 0, sm[np.maximum(since, 0)], start)
        far = np.abs(sm - at_start)
        held = (r > gate) & np.isfinite(far)
        if held.any():
            moved = max(moved, float(far[held].max()))
        if y.size:
            last, carried, start = float(y[-1]), float(r[-1]), float(at_start[-1])
    values = (u for _, u in implied_blocks())
    return moved, _noise_sd(values, 90.0)


def choose_frozen(joint, fs: float, parts, signals, rate_per_hour: float, margin: float,
                  within_s: float) -> dict:
    """
    Choose each sensor's frozen check from held-out healthy data.

    Parameters
    ----------
    joint : JointParams
        Its gear ratio, ``K_eq``, ``backlash_rad`` and transmission.
    fs : float
        Sample rate [Hz].
    parts : list of JointRecord or StoredPart
        Held-out healthy parts, each on the sample grid (NaN where a sample is missing),
        read block by block; ``(t, signals)`` pairs are taken as records.
    signals : sequence of str
        The sensors to choose for: those the joint's constraints read (a motion gate is
        chosen only from them).
    rate_per_hour, margin : float
        Target false-alarm rate [1/h] and the margin over what the data showed.
    within_s : float
        The longest the noise-only check may take to see a frozen reading [s].

    Returns
    -------
    dict
        Sensor -> :class:`FrozenChoice`.

    """
    parts = [JointRecord(*p) if isinstance(p, tuple) else p for p in parts]
    rigid = joint.transmission == "rigid"
    inv_k = 0.0 if rigid else 1.0 / joint.k_eq
    a = smoothing_gain(fs)
    gate = max(2, math.ceil(GATE_S * fs))
    play = {"theta_m": joint.gear_ratio * joint.backlash_rad, "theta_l": joint.backlash_rad,
            "tau_sea": joint.k_eq * joint.backlash_rad if not rigid else 0.0}
    out = {}
    for s in signals:
        y = _concatenated(parts, s)
        q = resolution(y)
        sigma = math.sqrt(max(_noise_sd(y(), 10.0) ** 2 - q * q / 12.0, 0.0))
        tol = 1.5 * q if q > 0.0 else TOLERANCE_SD * math.sqrt(2.0) * sigma
        if tol > 0.0 and sigma > 0.0:
            share, longest = _share(parts, s, tolerance=tol)
            rest = math.erf(tol / (2.0 * sigma))
            need = max(_rate_repeats(max(share, rest), fs, rate_per_hour),
                       math.ceil((1.0 + margin) * longest), 2)
            if need <= within_s * fs:
                out[s] = FrozenChoice(int(need), 0.0, share, longest,
                                      f"noise: within {tol:.3g} of the one before in "
                                      f"{share:.1%} of samples ({rest:.1%} at rest), at most "
                                      f"{longest} in a row", tolerance=tol)
                continue
        share, longest = _share(parts, s)
        rest = share_at_rest(sigma, q)
        need = max(_rate_repeats(max(share, rest), fs, rate_per_hour),
                   math.ceil((1.0 + margin) * longest), 2)
        if need <= within_s * fs:
            out[s] = FrozenChoice(int(need), 0.0, share, longest,
                                  f"noise: repeats {share:.1%} of samples ({rest:.1%} at "
                                  f"rest), at most {longest} in a row")
            continue
        # The relation gives s a value only from the other readings the constraints read.
        others = [o for o in IMPLIED if o != s and not (rigid and o == "tau_sea")]
        related = (s in IMPLIED and not (rigid and s == "tau_sea")
                   and (rigid or "torsional_spring" in joint.constraints)
                   and all(o in signals and all(o in p.signals for p in parts)
                           for o in others))
        if not related:
            out[s] = FrozenChoice(0, 0.0, share, longest,
                                  f"not checked: a healthy reading repeats "
                                  f"{max(share, rest):.1%} of samples (at rest), and no "
                                  f"relation says when it must move")
            continue
        moved, noise = 0.0, 0.0
        for part in parts:
            m, n = _moved(part, s, joint, inv_k, a, gate)
            moved, noise = max(moved, m), max(noise, n)
        reach = _REACH_SD * noise * math.sqrt(a / (2.0 - a))
        # How far the true value may move while the reading holds: a step and its noise.
        hold = q + _HOLD_SD * sigma
        motion = (1.0 + margin) * max(moved, hold + reach + play[s])
        out[s] = FrozenChoice(gate, motion, share, longest,
                              f"motion: at rest it repeats {rest:.1%} of samples; within "
                              f"healthy runs the "
                              f"spring relation moved it {moved:.3g}; a reading holds over "
                              f"{hold:.3g}, the relation's noise reaches {reach:.3g}, the "
                              f"play {play[s]:.3g}")
    return out
