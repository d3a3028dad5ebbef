"""
The compiled streaming step of one joint: :meth:`JointMonitor.step` in one call.

Every streaming component keeps its state in a float array (the filters, the detector, the
sample clock, the channels' last inputs, the isolator's buffer); :func:`pack` gathers a joint's
arrays into one state vector ``S``, leaving each component a view of its part, and describes the
joint in a constant vector ``P`` (coefficients, parameters) and an integer program ``G``
(offsets, kinds, flags). :func:`step_joint` then runs one sample of the whole joint on ``S``:
the clock, each constraint's residual, evaluation and decision, and the isolator's buffer, in
the same operations and order as the Python objects, so the two agree to rounding.

It takes almost every sample: the clock acquiring or locked, the sample the next on the grid
or after missing ones, every constraint with its inputs valid, invalid or not given, its
filters bridging a gap of up to ``max_bridged_gap_s`` by interpolation or restarting after a
longer one, an invalid sample or the start (:func:`_join`, as ``ConstraintChannel._join``).
What it leaves (the first stamp after a start or a stamp going back, a gap after which the
clock finds its phase again, a rate change that asks a filter for a new discretisation) it
refuses before changing anything, and the objects take that sample: they share the state, so
the two paths mix freely. While isolation is around an alarm, the
channels' outputs go to the Python :class:`~.isolation.Isolator` too.

The step is compiled with numba when it is installed (``docs/method.md``, Performance); with
``SEA_DIAGNOSTICS_JIT=0`` in the environment, or without numba, :func:`compiled` is None and
the objects take every sample (the same answers, slower). numba is imported on the first
streaming step only (:func:`prepare` does it at a node's start): the batch path never needs it.
"""
from __future__ import annotations

import importlib.util
import math
import os

import numpy as np

from .clock import _REACQUIRE_STEPS
from .detector import STATE_INDEX
from .filters import use_compiled_chunks
from .frozen import IMPLIED

__all__ = ["available", "compiled", "compiled_frame", "compiled_many", "pack", "pack_many",
           "prepare", "sos_chunk", "step_frame", "step_joint", "step_joints"]

# Program header: where the joint's shared pieces are.
(G_CHANNELS, G_CLOCK, G_CLOCK_P, G_LOCK, G_ISO, G_HELD, G_RING, G_RING_SIZE, G_FROZEN,
 G_FROZEN_AT) = range(10)
HEADER = 10
# One record per constraint.
(R_KIND, R_NIN, R_IN0, R_IN1, R_IN2, R_IN3, R_CH, R_DET, R_DETP, R_EV, R_EVP, R_EX, R_EXP,
 R_EVK, R_EXC, R_F0, R_F0P, R_F1, R_F1P, R_F2, R_F2P, R_TRK, R_TRKP, R_PAR, R_TM, R_TL, R_TAU,
 R_IM, R_VM, R_DTM, R_GAP, R_SEQ, R_SEQP) = range(33)
WIDTH = 33
# One record per sensor the frozen-reading check watches (core/frozen.py), after the channels':
# its input column, its state (FrozenReadings._st's 4), its detector's state and constants,
# its constants [max_repeats, motion, role of IMPLIED, a, c, G_r, 1 / K_eq, the most samples
# bridged, tolerance], and the columns of
# theta_m, theta_l, tau_sea (-1: not read).
F_COL, F_ST, F_DET, F_DETP, F_P, F_TM, F_TL, F_TAU = range(8)
FROZEN_WIDTH = 8
# A channel's state (ConstraintChannel._st): [last sample valid, samples not given since,
# samples bridged, gap restarts, the last valid sample's inputs ...]
CH_LAST, CH_UNSEEN, CH_BRIDGED, CH_RESTARTS, CH_X = range(5)
KINDS = ("torsional_spring", "joint_dynamics", "electrical_motor", "motor_dynamics",
         "motor_velocity")
ROLES = ("theta_m", "theta_l", "tau_sea", "i_m", "v_m", "dtheta_m")
DET_WARMUP_END = STATE_INDEX["warmup_end_s"]
DET_LATCHED = STATE_INDEX["latched"]
_TIME_EPS_S = 1e-9
# RateTrackingFilter of order 2: [started, s0, s1, rate_scale, a00 a01 a10 a11, bd0 bd1,
# cd0 cd1, dd, steady0 steady1]
_RTF_RS = 3


def _sos(S, so, P, po, x):
    """One sample of a :class:`~.filters.SosFilter` with state at ``S[so:]``."""
    nsec = int(P[po])
    if S[so] == 0.0:
        zi = po + 1 + 5 * nsec
        for k in range(2 * nsec):
            S[so + 1 + k] = P[zi + k] * x
        S[so] = 1.0
    for k in range(nsec):
        c = po + 1 + 5 * k
        z = so + 1 + 2 * k
        y = P[c] * x + S[z]
        S[z] = P[c + 1] * x - P[c + 3] * y + S[z + 1]
        S[z + 1] = P[c + 2] * x - P[c + 4] * y
        x = y
    return x


def sos_chunk(st, const, x, y):
    """
    Filter the chunk ``x`` into ``y`` by a :class:`~.filters.SosFilter`'s recursion.

    ``st`` is the filter's state (``[started, z ...]``), ``const`` its
    :meth:`~.filters.SosFilter.constants`; both shape (k,), ``x`` and ``y`` shape (n,).
    """
    for k in range(x.shape[0]):
        y[k] = _sos(st, 0, const, 0, x[k])


def _rtf(S, so, u):
    """One sample of an order-2 :class:`~.filters.RateTrackingFilter` at ``S[so:]``."""
    if S[so] == 0.0:
        s0 = S[so + 13] * u
        s1 = S[so + 14] * u
    else:
        s0 = S[so + 1]
        s1 = S[so + 2]
    S[so + 1] = S[so + 4] * s0 + S[so + 5] * s1 + S[so + 8] * u
    S[so + 2] = S[so + 6] * s0 + S[so + 7] * s1 + S[so + 9] * u
    S[so] = 1.0
    return S[so + 10] * s0 + S[so + 11] * s1 + S[so + 12] * u


def _current(S, P, G, rec, x, theta_g, rate_scale, par):
    """``i_m`` with the ripple added and the friction taken off (``_MotorTorque``)."""
    i_m = x[G[rec + R_IM]]
    n = P[par + 2]
    if n > 0.0:
        phase = n * x[G[rec + R_TM]]
        i_m = i_m + P[par + 3] * math.sin(phase) + P[par + 4] * math.cos(phase)
    if G[rec + R_F2] >= 0:
        w_g = rate_scale * _sos(S, G[rec + R_F2], P, G[rec + R_F2P], theta_g) / P[par + 6]
        i_m = i_m - P[par + 5] * math.tanh(w_g)
    return i_m


def _residual(S, P, G, rec, x, rate_scale, out, c):
    """Return the constraint's residual; the tracked parameter and its range go to ``out[c]``."""
    kind = G[rec + R_KIND]
    par = G[rec + R_PAR]
    out[c, 5] = math.nan
    out[c, 6] = 0.0  # forced, until the tracker says otherwise
    if kind == 0:
        d = x[G[rec + R_TM]] / P[par + 1] - x[G[rec + R_TL]]
        if P[par + 2] > 0.0:
            d = math.copysign(max(abs(d) - P[par + 2], 0.0), d)
        n_terms = int(P[par + 3])
        poly = 0.0  # the characteristic's terms beyond K_eq, as constraints.spring_torque
        for k in range(n_terms - 1, -1, -1):
            poly = (poly + P[par + 5 + k]) * d
        f = (P[par] + poly) * d
        e = par + 5 + n_terms  # the calibrated range: lo, f(lo), f'(lo), hi, f(hi), f'(hi)
        if P[par + 4] == 0.0 or P[e] <= d <= P[e + 3]:  # (no range, or inside it)
            return f - x[G[rec + R_TAU]]
        out[c, 5] = d
        if d > P[e + 3]:
            g = P[e + 4] + P[e + 5] * (d - P[e + 3])
        else:
            g = P[e + 1] + P[e + 2] * (d - P[e])
        rm = 0.5 * (f + g) - x[G[rec + R_TAU]]
        w = 0.5 * abs(f - g)
        return math.copysign(max(abs(rm) - w, 0.0), rm)
    if kind == 1:
        tl, tau = x[G[rec + R_TL]], x[G[rec + R_TAU]]
        k_sea, k_i = P[par], P[par + 1]
        i_m = _current(S, P, G, rec, x, tl + tau / k_sea, rate_scale, par)
        if P[par + 7] != 0.0:  # rigid
            return (_rtf(S, G[rec + R_F0], tau - k_i * i_m)
                    + _rtf(S, G[rec + R_F1], tl))
        spring = k_sea * tl
        return tau + spring - _rtf(S, G[rec + R_F0], k_i * i_m + spring)
    if kind == 2:
        i_m, v_m = x[G[rec + R_IM]], x[G[rec + R_VM]]
        r, l_m, k_e = P[par], P[par + 1], P[par + 2]
        if P[par + 3] != 0.0:  # measured velocity
            static = v_m - r * i_m - k_e * x[G[rec + R_DTM]]
            flux = l_m * i_m
        else:
            static = v_m - r * i_m
            flux = l_m * i_m + k_e * x[G[rec + R_TM]]
        r3 = (_sos(S, G[rec + R_F0], P, G[rec + R_F0P], static)
              - rate_scale * _sos(S, G[rec + R_F1], P, G[rec + R_F1P], flux))
        trk = G[rec + R_TRK]
        if trk < 0:
            return r3
        phi = _sos(S, G[rec + R_F2], P, G[rec + R_F2P], i_m)
        tp = G[rec + R_TRKP]
        lam, prior, low, high = P[tp], P[tp + 1], P[tp + 2], P[tp + 3]
        used = S[trk + 2]
        s = (phi * phi + prior) + lam * S[trk]
        q = phi * r3 + lam * S[trk + 1]
        S[trk] = s
        S[trk + 1] = q
        S[trk + 2] = q / s
        out[c, 5] = r + used
        out[c, 6] = 1.0 if (used < low or used > high) else 0.0
        return r3 - min(max(used, low), high) * phi
    if kind == 3:
        theta_g = x[G[rec + R_TM]] / P[par]
        k_i = P[par + 1]
        i_m = _current(S, P, G, rec, x, theta_g, rate_scale, par)
        return (_rtf(S, G[rec + R_F0], x[G[rec + R_TAU]] - k_i * i_m)
                + _rtf(S, G[rec + R_F1], theta_g))
    # kind 4: motor velocity
    return (_sos(S, G[rec + R_F0], P, G[rec + R_F0P], x[G[rec + R_DTM]])
            - rate_scale * _sos(S, G[rec + R_F1], P, G[rec + R_F1P], x[G[rec + R_TM]]))


def _detect(S, do, P, dp, t, e, invalid, limit, forced, out, c):
    """:meth:`~.detector.Detector.step` on the state at ``S[do:]``; level, fault into ``out``."""
    warn_fraction, min_violation_s, latch, warmup_s = P[dp], P[dp + 1], P[dp + 2], P[dp + 3]
    warmup_end = S[do]
    if not invalid and math.isnan(warmup_end):
        warmup_end = t + warmup_s
    warm = t >= warmup_end
    over = (warm and (e > limit or forced)) or invalid
    run_start = S[do + 2]
    if over:
        if S[do + 1] == 0.0:
            run_start = t
        fault_now = t - run_start >= min_violation_s - _TIME_EPS_S
    else:
        run_start = math.nan
        fault_now = False
    if latch != 0.0:
        fault = fault_now or S[do + 3] != 0.0
    else:
        fault = fault_now
    if fault_now and math.isnan(S[do + 5]):
        S[do + 5] = t
        S[do + 4] = run_start
    if fault:
        level = 2
    elif invalid:
        level = 1
    elif not warm:
        level = 3
    elif e > warn_fraction * limit:
        level = 1
    else:
        level = 0
    if warm and not invalid:
        if not e <= S[do + 6]:
            S[do + 6] = e
        if limit > 0.0 and not e / limit <= S[do + 7]:
            S[do + 7] = e / limit
    if over:
        S[do + 13] = t
    S[do] = warmup_end
    S[do + 1] = 1.0 if over else 0.0
    S[do + 2] = run_start
    S[do + 3] = 1.0 if fault else 0.0
    S[do + 8] = e
    S[do + 9] = limit
    S[do + 10] = 1.0 if forced else 0.0
    S[do + 11] = 1.0 if invalid else 0.0
    S[do + 12] = t
    out[c, 2] = level
    out[c, 3] = 1.0 if fault else 0.0


def _inputs(G, rec, x, have):
    """Return whether the constraint at ``rec`` is given all its inputs, and all finite."""
    given = True
    valid = True
    for k in range(G[rec + R_NIN]):
        i = G[rec + R_IN0 + k]
        if have[i] == 0:
            given = False
        elif not math.isfinite(x[i]):
            valid = False
    return given, valid


def _cusum(S, so, P, po, r, drift):
    """One sample of a :class:`~.sequential.CusumEvaluator` at ``S[so:]``, its allowance given."""
    p = int(P[po])
    mean, sigma, cap, hold = P[po + 1], P[po + 2], P[po + 4], P[po + 5]
    count = S[so]
    w = r
    if count > 0.0:
        gp, gn = S[so + 1], S[so + 2]
        for i in range(p):
            w -= P[po + 7 + i] * S[so + 3 + i]
    else:
        gp, gn = 0.0, 0.0
        for i in range(p):
            w -= P[po + 7 + i] * r
    z = (w - mean) / sigma
    count += 1.0
    if count <= hold:
        gp, gn = 0.0, 0.0
    else:
        gp = min(cap, max(0.0, gp + (z - drift)))
        gn = min(cap, max(0.0, gn + (-z - drift)))
    S[so] = count
    S[so + 1] = gp
    S[so + 2] = gn
    if p > 0:
        if count > 1.0:
            for i in range(p - 1, 0, -1):
                S[so + 3 + i] = S[so + 2 + i]
        else:
            for i in range(p - 1, 0, -1):
                S[so + 3 + i] = r
        S[so + 3] = r
    return gp if gp > gn else gn


def _evaluate(S, P, G, rec, r, x):
    """Return the evaluator's filtered magnitude of residual ``r`` and its limit, for ``x``."""
    evp = G[rec + R_EVK]
    seq = G[rec + R_SEQ]
    if seq >= 0 and G[rec + R_EV] < 0:  # a CUSUM alone
        po = G[rec + R_SEQP]
        drift = P[po + 3]
        if G[rec + R_EX] >= 0:
            drift += P[po + 6] * _sos(S, G[rec + R_EX], P, G[rec + R_EXP],
                                      abs(x[G[rec + R_EXC]]))
        return _cusum(S, seq, P, po, r, drift), P[evp]
    if P[evp + 2] != 0.0:  # abs_then_filter
        ev = _sos(S, G[rec + R_EV], P, G[rec + R_EVP], abs(r))
    else:
        ev = abs(_sos(S, G[rec + R_EV], P, G[rec + R_EVP], r))
    limit = P[evp]
    a = 0.0
    if G[rec + R_EX] >= 0:
        a = _sos(S, G[rec + R_EX], P, G[rec + R_EXP], abs(x[G[rec + R_EXC]]))
        limit = P[evp] + P[evp + 1] * a
    if seq < 0:
        return ev, limit
    # both (sequential.BesideEvaluator): the larger ratio to its limit, against 1
    po = G[rec + R_SEQP]
    drift = P[po + 3]
    if P[evp + 1] > 0.0:
        drift = P[po + 3] + P[po + 6] * a
    g = _cusum(S, seq, P, po, r, drift)
    return max(ev / limit, g / (0.5 * P[po + 4])), 1.0


def _join(S, P, G, rec, t, x, missing, rate_scale, out, c):
    """
    Ready a channel's filters for the valid sample ``x`` (``ConstraintChannel._join``).

    After ``missing`` samples (at most ``max_bridged_gap_s``) the filters are fed the linear
    interpolation between the last valid sample and this one; after a longer gap, an invalid
    sample or at the start, they restart in steady state and a warm-up begins at ``t``.
    """
    ch = G[rec + R_CH]
    if S[ch + CH_LAST] != 0.0:
        if missing < 1:
            return
        if missing <= G[rec + R_GAP]:
            xb = x.copy()
            for m in range(1, missing + 1):
                frac = m / (missing + 1)
                for k in range(G[rec + R_NIN]):
                    col = G[rec + R_IN0 + k]
                    last = S[ch + CH_X + k]
                    xb[col] = last + (x[col] - last) * frac
                _evaluate(S, P, G, rec, _residual(S, P, G, rec, xb, rate_scale, out, c), xb)
            S[ch + CH_BRIDGED] += missing
            return
        S[ch + CH_RESTARTS] += 1.0
    for k in range(3):  # the generator's filters, then the evaluator's
        if G[rec + R_F0 + 2 * k] >= 0:
            S[G[rec + R_F0 + 2 * k]] = 0.0
    if G[rec + R_EV] >= 0:
        S[G[rec + R_EV]] = 0.0
    if G[rec + R_SEQ] >= 0:
        S[G[rec + R_SEQ]] = 0.0
    if G[rec + R_EX] >= 0:
        S[G[rec + R_EX]] = 0.0
    S[G[rec + R_DET] + DET_WARMUP_END] = t + P[G[rec + R_DETP] + 3]


def step_joint(S, P, G, ring, t, x, have, quiet, out):
    """
    One sample of a joint packed by :func:`pack`.

    Parameters
    ----------
    S, P : ndarray of float64
        State (changed in place) and constants.
    G : ndarray of int64
        Program.
    ring : ndarray, shape (size, channels + 1)
        The isolator's buffer (:class:`~.isolation._Ring`).
    t : float
        Stamp [s].
    x : ndarray, shape (inputs,)
        The sample's readings, in the joint's ``inputs`` order.
    have : ndarray of uint8, shape (inputs,)
        1 where the sample carries that reading.
    quiet : int
        1 when the isolator only buffers (not around an alarm).
    out : ndarray, shape (channels, 7)
        Per constraint: ``r, e, level, fault, limit, tracked, evaluated``.

    Returns
    -------
    int
        0: done; 1: refused, nothing changed (the objects take the sample); 2: done, and the
        isolator must take the channels' outputs.

    """
    n_ch = G[G_CHANNELS]
    co, cp = G[G_CLOCK], G[G_CLOCK_P]
    n = S[co]
    if not t > S[co + 1] or n == 0.0:  # a restart, or the first stamp after one
        return 1
    y = (t - S[co + 2]) * P[cp]
    tau, b = S[co + 3], S[co + 4]
    u = (y - tau) / b
    lock = G[G_LOCK]
    if n > lock:
        alpha, beta = P[cp + 1], P[cp + 2]
        d = max(1, math.floor(u + 0.5))
    else:  # acquiring: the Kalman gains of this sample, and the cautious step
        k = cp + 5 + int(n) - 1
        alpha, beta = P[k], P[k + lock]
        d = max(1, min(math.floor(u + 0.5), math.ceil(u - P[k + 2 * lock])))
    if d > _REACQUIRE_STEPS:  # the clock finds its phase again: the objects' case
        return 1
    e = y - tau - d * b
    tau_new = tau + d * b + alpha * e
    b += beta * e / d
    if b > P[cp + 4]:
        b = P[cp + 4]
    elif b < P[cp + 3]:
        b = P[cp + 3]
    rate_scale = 1.0 / b
    # Refuse before changing anything.
    for c in range(n_ch):
        rec = HEADER + c * WIDTH
        given, valid = _inputs(G, rec, x, have)
        if given and valid:
            kind = G[rec + R_KIND]
            if kind == 1 or kind == 3:
                f0, f1 = G[rec + R_F0], G[rec + R_F1]
                if abs(rate_scale / S[f0 + _RTF_RS] - 1.0) > P[G[rec + R_F0P]]:
                    return 1
                if f1 >= 0 and abs(rate_scale / S[f1 + _RTF_RS] - 1.0) > P[G[rec + R_F1P]]:
                    return 1
    S[co] = n + 1.0
    S[co + 1] = t
    S[co + 3] = tau_new
    S[co + 4] = b
    alarm = False
    for c in range(n_ch):
        rec = HEADER + c * WIDTH
        ch = G[rec + R_CH]
        given, valid = _inputs(G, rec, x, have)
        if not given:
            S[ch + CH_UNSEEN] += d  # these samples are missing to the channel's filters
            out[c, 6] = 0.0
            continue
        steps = d + S[ch + CH_UNSEEN]
        S[ch + CH_UNSEEN] = 0.0
        evp = G[rec + R_EVK]
        if valid:
            if S[ch + CH_LAST] == 0.0 or steps > 1.0:
                _join(S, P, G, rec, t, x, int(steps) - 1, rate_scale, out, c)
            r = _residual(S, P, G, rec, x, rate_scale, out, c)
            tracked, forced = out[c, 5], out[c, 6] != 0.0
            ev, limit = _evaluate(S, P, G, rec, r, x)
            S[ch + CH_LAST] = 1.0
            for k in range(G[rec + R_NIN]):
                S[ch + CH_X + k] = x[G[rec + R_IN0 + k]]
        else:
            r = ev = math.nan
            limit = P[evp + 3]  # the channel's limit
            tracked, forced = math.nan, False
            S[ch + CH_LAST] = 0.0
        _detect(S, G[rec + R_DET], P, G[rec + R_DETP], t, ev, not valid, limit, forced, out, c)
        out[c, 0] = r
        out[c, 1] = ev
        out[c, 4] = limit
        out[c, 5] = tracked
        out[c, 6] = 1.0
        if out[c, 3] != 0.0 or out[c, 2] == 1.0 or out[c, 2] == 2.0:
            alarm = True
    if G[G_FROZEN] > 0:
        _frozen(S, P, G, t, x, have, out, n_ch, d)
    if G[G_ISO] == 0:
        return 0
    if alarm or quiet == 0:
        return 2
    held, ro, size = G[G_HELD], G[G_RING], G[G_RING_SIZE]
    for c in range(n_ch):
        if out[c, 6] != 0.0 and out[c, 0] == out[c, 0]:
            S[held + c] = out[c, 0]
    k = int(S[ro])
    ring[k, 0] = t
    for c in range(n_ch):
        ring[k, 1 + c] = S[held + c]
    S[ro] = (k + 1) % size
    S[ro + 1] = min(S[ro + 1] + 1.0, size)
    return 0


def _frozen(S, P, G, t, x, have, out, n_ch, steps):
    """
    Run :meth:`~.frozen.FrozenReadings.step`: each watched sensor's repeats and decision.

    Its detectors' level and fault go to ``out``'s rows after the channels'. Nothing is done
    when the sample lacks one of the check's inputs; after a gap of ``steps`` over the
    bridged ones, the runs begin afresh.
    """
    first = G[G_FROZEN_AT]
    for f in range(G[G_FROZEN]):
        rec = first + f * FROZEN_WIDTH
        for k in (F_COL, F_TM, F_TL, F_TAU):
            if G[rec + k] >= 0 and have[G[rec + k]] == 0:
                return
    for f in range(G[G_FROZEN]):
        rec = first + f * FROZEN_WIDTH
        st, p = G[rec + F_ST], G[rec + F_P]
        if steps > P[p + 7] + 1.0:
            S[st] = math.nan
            S[st + 2] = math.nan
        y = x[G[rec + F_COL]]
        if abs(y - S[st]) <= P[p + 8] and math.isfinite(y):
            S[st + 1] += 1.0
        else:
            S[st + 1] = 0.0
        S[st] = y
        counts = True
        if P[p + 1] > 0.0:
            role, g_r, inv_k = P[p + 2], P[p + 5], P[p + 6]
            if role == 0.0:
                tl = x[G[rec + F_TL]]
                u = g_r * (tl + x[G[rec + F_TAU]] * inv_k) if inv_k != 0.0 else g_r * tl
            elif role == 1.0:
                tm = x[G[rec + F_TM]]
                u = tm / g_r - x[G[rec + F_TAU]] * inv_k if inv_k != 0.0 else tm / g_r
            else:
                u = (x[G[rec + F_TM]] / g_r - x[G[rec + F_TL]]) / inv_k
            if math.isfinite(u):
                prev = S[st + 2] if not math.isnan(S[st + 2]) else u
                S[st + 2] = P[p + 3] * u + P[p + 4] * prev
            else:
                S[st + 2] = math.nan
            if S[st + 1] == 0.0:
                S[st + 3] = S[st + 2]
            counts = abs(S[st + 2] - S[st + 3]) > P[p + 1]
        e = S[st + 1] if counts else 0.0
        _detect(S, G[rec + F_DET], P, G[rec + F_DETP], t, e, False, P[p], False, out,
                n_ch + f)


def available() -> bool:
    """Say whether the compiled step can be used: numba installed and not switched off."""
    return (os.environ.get("SEA_DIAGNOSTICS_JIT", "1") != "0"
            and importlib.util.find_spec("numba") is not None)


_compiled = []


def compiled():
    """
    Return the compiled :func:`step_joint`, or None when :func:`available` says no.

    numba is imported and the step compiled (or loaded from numba's cache, next to this
    file or in the user's cache directory) on the first call only.
    """
    if not _compiled:
        _compiled.append(_compile() if available() else None)
    return _compiled[0]


def _compile():
    import numba
    g = globals()
    for name in ("_sos", "_rtf", "_current", "_residual", "_cusum", "_evaluate", "_detect",
                 "_inputs", "_join", "_frozen", "step_joint"):
        g[name] = numba.njit(cache=True, nogil=True)(g[name])
    g["_steps"] = numba.njit(cache=True, nogil=True)(step_joints)
    g["_frame"] = numba.njit(cache=True, nogil=True)(step_frame)
    chunk = numba.njit(cache=True, nogil=True)(sos_chunk)
    x = np.zeros(1)
    chunk(np.zeros(3), np.array([1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]), x, x.copy())
    use_compiled_chunks(chunk)
    return g["step_joint"]


def compiled_many():
    """Return the compiled :func:`step_joints`, or None (see :func:`compiled`)."""
    return _steps if compiled() is not None else None


def compiled_frame():
    """Return the compiled :func:`step_frame`, or None (see :func:`compiled`)."""
    return _frame if compiled() is not None else None


_steps = _frame = None


def prepare(monitor) -> bool:
    """
    Compile the step now, on a copy of ``monitor``'s packed state, so no sample waits for it.

    Returns
    -------
    bool
        Whether the compiled step is in use.

    """
    step = compiled()
    if step is None or monitor._packed is None:
        return False
    S, P, G, ring = (a.copy() for a in monitor._packed)
    n_in, n_ch = len(monitor.inputs), len(monitor.channels)
    step(S, P, G, ring, 1.0, np.zeros(n_in), np.ones(n_in, dtype=np.uint8), 1,
         np.zeros((n_ch, 7)))
    _steps(S, P, G, np.array([0, G.size]), ring[None].copy(), 1.0, np.zeros((1, n_in)),
           np.ones((1, n_in), dtype=np.uint8), np.ones(1, dtype=np.int64),
           np.zeros((1, n_ch, 7)), np.zeros(1, dtype=np.int64))
    _frame(S, P, G, np.array([0, G.size]), ring[None].copy(), 1.0, np.zeros((1, n_in)),
           np.ones((1, n_in), dtype=np.uint8), np.ones(1, dtype=np.int64),
           np.zeros((1, monitor.out_rows, 7)), np.zeros(1, dtype=np.int64),
           np.zeros(monitor.out_rows), np.zeros((1, n_ch, 7)), np.zeros((1, 4)))
    return True


class _Packer:
    """Gathers state arrays into one vector and constants into another."""

    def __init__(self):
        self.states = []  # (owner, attribute, array)
        self.size = 0
        self.constants = []
        self.csize = 0

    def state(self, owner, attribute: str) -> int:
        a = getattr(owner, attribute)
        self.states.append((owner, attribute, a))
        off, self.size = self.size, self.size + a.size
        return off

    def const(self, values) -> int:
        v = np.asarray(values, dtype=float).ravel()
        self.constants.append(v)
        off, self.csize = self.csize, self.csize + v.size
        return off

    def done(self) -> tuple:
        S = np.empty(self.size)
        off = 0
        for owner, attribute, a in self.states:
            S[off:off + a.size] = a
            setattr(owner, attribute, S[off:off + a.size])
            off += a.size
        P = np.concatenate(self.constants) if self.constants else np.zeros(1)
        return S, P


def _filter(pk: _Packer, f) -> tuple:
    """Offsets of a filter's state and constants; (-1, -1) for no filter."""
    if f is None:
        return -1, -1
    if hasattr(f, "constants"):  # SosFilter
        return pk.state(f, "_st"), pk.const(f.constants())
    if f._order != 2:
        raise ValueError(f"the compiled step runs filters of order 2, got {f._order}")
    return pk.state(f, "_st"), pk.const([f.tolerance])


def pack(monitor) -> tuple:
    """
    Pack a :class:`~.monitor.JointMonitor`'s state into one vector and describe the joint.

    The monitor's components keep views of the returned ``S``, so the objects and
    :func:`step_joint` share one state from then on.

    Returns
    -------
    S, P : ndarray of float64
    G : ndarray of int64
    ring : ndarray, shape (size, channels + 1)

    """
    pk = _Packer()
    G = _program(pk, monitor)
    S, P = pk.done()
    return S, P, G, monitor.isolator._ring.columns


def pack_many(monitors) -> tuple:
    """
    Pack several monitors into one state vector, for :func:`step_joints`.

    Each monitor's own packed arrays (``_packed``) become views of the shared ones, so it can
    still take a sample alone. The monitors' isolators must keep buffers of one size.

    Returns
    -------
    S, P : ndarray of float64
    G : ndarray of int64
        The monitors' programs one after the other.
    starts : ndarray of int64, shape (monitors + 1,)
        Where each program begins in ``G``, and the end.
    rings : ndarray, shape (monitors, size, largest channels + 1)

    """
    sizes = {m.isolator._ring._size for m in monitors}
    if len(sizes) != 1:
        raise ValueError(f"the isolators' buffers must have one size, got {sorted(sizes)}")
    rows = max(m.isolator._ring.columns.shape[1] for m in monitors)
    rings = np.zeros((len(monitors), sizes.pop(), rows))
    for j, m in enumerate(monitors):
        ring = m.isolator._ring
        n = ring.columns.shape[1]
        rings[j, :, :n] = ring.columns
        ring.columns = rings[j, :, :n]
    pk = _Packer()
    programs = [_program(pk, m) for m in monitors]
    S, P = pk.done()
    starts = np.cumsum([0] + [g.size for g in programs])
    G = np.concatenate(programs)
    for j, m in enumerate(monitors):
        # the whole row of the buffer (contiguous, as the compiled step was compiled for);
        # the step writes only this monitor's columns
        m._packed = (S, P, G[starts[j]:starts[j + 1]], rings[j])
    return S, P, G, starts, rings


def step_joints(S, P, G, starts, rings, t, X, HAVE, quiet, OUT, codes):
    """
    :func:`step_joint` for each monitor :func:`pack_many` packed, at one stamp.

    ``X``, ``HAVE`` (shape (monitors, largest inputs)), ``quiet`` (shape (monitors,)) and
    ``OUT`` (shape (monitors, largest channels, 7)) hold each monitor's row; a monitor whose
    ``quiet`` is -1 takes no sample. ``codes`` (shape (monitors,)) receives each one's answer
    (-1 for none).
    """
    for j in range(starts.size - 1):
        if quiet[j] < 0:
            codes[j] = -1
        else:
            codes[j] = step_joint(S, P, G[starts[j]:starts[j + 1]], rings[j], t, X[j],
                                  HAVE[j], quiet[j], OUT[j])


def step_frame(S, P, G, starts, rings, t, X, HAVE, quiet, OUT, codes, before, latest, windows):
    """
    :func:`step_joints`, and what the caller keeps of each sample, at one stamp.

    Besides what :func:`step_joints` does: each stepped monitor's latched flags (its
    constraints' detectors' in channel order, then its frozen check's; one monitor after the
    other) are copied to ``before`` first, and its code gets 4 added
    when one of them changed; the evaluated rows of ``OUT`` (column 6 not 0) are copied
    to ``latest`` (shape (monitors, rows, 7): the first ``rows`` only); and the sample is
    counted in ``windows`` (shape (monitors, 4): first stamp, set when the count is 0, last
    stamp, count). A refused sample (code 1) is counted, not copied: the objects take it.

    Returns
    -------
    int
        How many monitors' codes are not 0 (their sample needs more than this).

    """
    attention = 0
    rows = latest.shape[1]
    a = 0  # where the monitor's flags begin in ``before``
    for j in range(starts.size - 1):
        g = G[starts[j]:starts[j + 1]]
        n_ch, n_fz, fz = g[G_CHANNELS], g[G_FROZEN], g[G_FROZEN_AT]
        if quiet[j] < 0:
            codes[j] = -1
            a += n_ch + n_fz
            continue
        for c in range(n_ch):
            before[a + c] = S[g[HEADER + c * WIDTH + R_DET] + DET_LATCHED]
        for f in range(n_fz):
            before[a + n_ch + f] = S[g[fz + f * FROZEN_WIDTH + F_DET] + DET_LATCHED]
        code = step_joint(S, P, g, rings[j], t, X[j], HAVE[j], quiet[j], OUT[j])
        moved = False
        for c in range(n_ch):
            moved |= S[g[HEADER + c * WIDTH + R_DET] + DET_LATCHED] != before[a + c]
        for f in range(n_fz):
            moved |= S[g[fz + f * FROZEN_WIDTH + F_DET] + DET_LATCHED] != before[a + n_ch + f]
        a += n_ch + n_fz
        if moved:
            code += 4
        codes[j] = code
        if code != 0:
            attention += 1
        if code != 1:
            for c in range(rows):
                if OUT[j, c, 6] != 0.0:
                    for k in range(7):
                        latest[j, c, k] = OUT[j, c, k]
        if windows[j, 2] == 0.0:
            windows[j, 0] = t
        windows[j, 1] = t
        windows[j, 2] += 1.0
    return attention


def _program(pk: _Packer, monitor) -> np.ndarray:
    """Return ``monitor``'s program, its state and constants added to ``pk``."""
    names = list(monitor.channels)
    col = {s: i for i, s in enumerate(monitor.inputs)}
    fz = monitor.frozen
    watched = fz.signals if fz is not None else ()
    G = np.full(HEADER + WIDTH * len(names) + FROZEN_WIDTH * len(watched), -1,
                dtype=np.int64)
    clock = monitor.clock
    G[G_CHANNELS] = len(names)
    G[G_CLOCK] = pk.state(clock, "_st")
    G[G_CLOCK_P] = pk.const(clock.constants())
    G[G_LOCK] = clock._lock
    for c, name in enumerate(names):
        ch = monitor.channels[name]
        gen, ev = ch.generator, ch.evaluator
        rec = HEADER + c * WIDTH
        G[rec + R_KIND] = KINDS.index(name)
        G[rec + R_NIN] = len(ch.inputs)
        for k, s in enumerate(ch.inputs):
            G[rec + R_IN0 + k] = col[s]
        for k, role in enumerate(ROLES):
            if role in col:
                G[rec + R_TM + k] = col[role]
        G[rec + R_CH] = pk.state(ch, "_st")
        G[rec + R_GAP] = ch._max_gap
        det = ch.detector
        G[rec + R_DET] = pk.state(det.state, "values")
        G[rec + R_DETP] = pk.const([det.warn_fraction, det.min_violation_s, float(det.latch),
                                    det.warmup_s])
        if ch.sequential is not None and ch.sequential.beside:
            lp = ev.lowpass
            G[rec + R_EV], G[rec + R_EVP] = _filter(pk, lp._filter)
            G[rec + R_EX], G[rec + R_EXP] = _filter(pk, lp._excitation)
            G[rec + R_EVK] = pk.const([lp.threshold, lp.gain, float(lp._abs_first), ch.limit])
            G[rec + R_SEQ] = pk.state(ev.cusum, "_st")
            G[rec + R_SEQP] = pk.const(ev.cusum.constants())
        elif ch.sequential is None:
            G[rec + R_EV], G[rec + R_EVP] = _filter(pk, ev._filter)
            G[rec + R_EX], G[rec + R_EXP] = _filter(pk, ev._excitation)
            G[rec + R_EVK] = pk.const([ev.threshold, ev.gain, float(ev._abs_first), ch.limit])
        else:
            G[rec + R_SEQ] = pk.state(ev, "_st")
            G[rec + R_SEQP] = pk.const(ev.constants())
            G[rec + R_EX], G[rec + R_EXP] = _filter(pk, ev._excitation)
            G[rec + R_EVK] = pk.const([ev.threshold, 0.0, 0.0, ch.limit])
        G[rec + R_EXC] = col[ch.inputs[ch._excitation]]
        torque = getattr(gen, "_torque", None)
        if name == "torsional_spring":
            par = [gen._k_eq, gen._g_r, gen._half_play, float(len(gen._terms)),
                   float(gen.watches_range), *gen._terms, *(gen.edges or (0.0,) * 6)]
        elif name == "joint_dynamics":
            par = [gen._k_sea, gen._k_i]
            filters = [gen._p, getattr(gen, "_acc", None), torque.velocity]
        elif name == "electrical_motor":
            par = [gen._r, gen._l, gen._k_e, float(gen._measured)]
            filters = [gen._lowpass, gen._derivative, getattr(gen, "_current", None)]
        elif name == "motor_dynamics":
            par = [gen._g_r, gen._k_i]
            filters = [gen._p, gen._acc, torque.velocity]
        else:
            par = []
            filters = [gen._lowpass, gen._derivative, None]
        if torque is not None:
            par += [torque._n, *torque._ripple_a, torque._friction_a, torque._w_c]
            if name == "joint_dynamics":
                par.append(float(gen._rigid))
        if name != "torsional_spring":
            for k, f in enumerate(filters):
                G[rec + R_F0 + 2 * k], G[rec + R_F0P + 2 * k] = _filter(pk, f)
        G[rec + R_PAR] = pk.const(par) if par else 0
        if gen.tracker is not None:
            G[rec + R_TRK] = pk.state(gen.tracker, "_st")
            G[rec + R_TRKP] = pk.const(gen.tracker.constants())
    iso = monitor.isolator
    G[G_ISO] = int(iso.enabled)
    G[G_HELD] = pk.state(iso, "_held")
    G[G_RING] = pk.state(iso._ring, "_st")
    G[G_RING_SIZE] = iso._ring._size
    G[G_FROZEN] = len(watched)
    G[G_FROZEN_AT] = HEADER + WIDTH * len(names)
    if watched:
        st = pk.state(fz, "_st")
        for f, (sensor, det) in enumerate(zip(watched, fz.detectors)):
            rec = G[G_FROZEN_AT] + f * FROZEN_WIDTH
            G[rec + F_COL] = col[sensor]
            G[rec + F_ST] = st + 4 * f
            G[rec + F_DET] = pk.state(det.state, "values")
            G[rec + F_DETP] = pk.const([det.warn_fraction, det.min_violation_s,
                                        float(det.latch), det.warmup_s])
            role = IMPLIED.index(sensor) if sensor in IMPLIED else -1
            G[rec + F_P] = pk.const([fz.max_repeats[f], fz.motion[f], float(role), fz._a,
                                     fz._c, fz._g_r, fz._inv_k, float(fz._max_gap),
                                     fz.tolerance[f]])
            if fz.motion[f] > 0.0:  # the readings its implied value comes from
                for k, other in ((F_TM, "theta_m"), (F_TL, "theta_l"), (F_TAU, "tau_sea")):
                    if other != sensor and other in fz.inputs:
                        G[rec + k] = col[other]
    return G
