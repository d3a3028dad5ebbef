"""
Isolation: which sensor's fault explains the residuals (``docs/method.md``, Isolation).

Each residual responds to an additive error on one of its inputs through a linear filter, its
generator's :meth:`fault_response` ``G_js`` (``j`` the residual, ``s`` the sensor). The
*signature* of ``s`` is the set of residuals that read it (:func:`signature`). Which residuals
crossed their thresholds is not enough to tell two sensors apart: a constant load-angle bias
barely moves the dynamics residual, whose response to it dies out, while the same residual
answers a torque bias in full. So for each single-sensor hypothesis ``s``:

1. the residual ``j*`` most sensitive to ``s`` (largest DC gain in units of its threshold, with
   a response that can be inverted) stands for the fault's effect;
2. every other residual is predicted from it through ``H_js = G_js / G_j*s`` (zero for a
   residual that does not read ``s``), all low-passed as the detection's filter does;
3. ``s`` is *contradicted* on a sample where some residual's mismatch ``|LPF(r_j) - LPF(H_js
   r_j*)|`` exceeds what a healthy joint leaves: ``max(limit_j, 2 x`` its healthy peak over the
   ``isolation.baseline_s`` before the alarm) ``+ model_tolerance x |LPF prediction|``; or
   where a statistic of the mismatch over a window (:data:`SUSTAIN_S`: its mean, its RMS, its
   step across the window's middle) stayed over the same allowance made of that statistic
   for as long as the window (the step: half of it; :class:`_Sustained`: a lasting mismatch
   within the noise of one sample, or an onset transient's area); or where a constraint that
   does not read ``s`` has a fault raised. It is *rejected* after ``isolation.reject_s`` of
   contradiction while a fault is raised, or at once on a sustained mismatch (which has
   lasted already).

The suspects are the sensors not rejected that some faulted constraint reads; an invalid
reading (NaN) names its sensor outright. No suspect left is the answer "no single sensor
explains this" (two faults, or a model or plant problem); more than one is an ambiguity.
Rejections are kept until the fault is reset, so the answer narrows as the evidence comes in.

The bank of prediction filters runs only around alarms: while every constraint is under its
WARN level the residuals go into a ring buffer of ``isolation.baseline_s``; at the first
sample at WARN or above the bank is run over the buffer (its healthy levels are the
baseline, but for its last :data:`ONSET_S`, where the fault may have begun: its sustained
mismatch there counts as evidence) and then sample by sample until no fault is raised and
every level is back to OK.
Chunks of any size give the same answers.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from .clock import SampleClock
from .detector import Level
from .filters import SosFilter, butter_lowpass_sos, tustin_sos
from .signals import SIGNALS

__all__ = ["Evidence", "Hypothesis", "IsolationOutput", "IsolationSummary", "Isolator",
           "describe_suspects", "hypotheses", "signature", "summarise"]

BASELINE_FACTOR = 2.0
"""How far over its healthy peak a mismatch must go to contradict a hypothesis."""
BLOCK_S = 0.05
"""While the bank runs, :meth:`Isolator.step` hands it samples in blocks this long [s]."""
ONSET_S = 0.1
"""The buffer's last this long is not taken as healthy [s]: a fault begins before its first
WARN, by up to the detection's delay, and its onset there is evidence, not baseline."""
JUDGE_BLOCK = 4096
"""The bank judges at most this many samples at once [samples] (its memory is bounded)."""
SUSTAIN_S = (
    (("mean", (0.1, 0.25, 0.5), False), ("rms", (0.1, 0.25, 0.5), False)),
    (("mean", (0.01, 0.02, 0.05), True), ("step", (0.01, 0.02, 0.05), True),
     ("rms", (0.1, 0.25, 0.5), False)),
)
"""Per band, the statistics of the mismatch judged too (a sustained mismatch), each over its
windows [s] (:class:`_Sustained`). In the detection's band, the mean (a bias, a drift's
rate) and the RMS, over windows down to the averaging its filter already does. In the wide
band, the mean and the step over short windows, for the area of an onset's transient (a
``theta_m`` step's spike in ``r3``), which is over within 50 ms (over longer windows a model
error that follows the motion changes level too), and the RMS (a noise the detection's band
filters out). Only windows of at most a quarter of ``isolation.baseline_s`` are judged, so
that their healthy peaks over the buffer are peaks (means over 1 and 2 s, their peaks taken
from the 0.5 s one's, rejected the true ``v_m`` of 2 of 440 trials of the paper's
configuration, whose spring residual's mean follows the motion over seconds). The third
field: the test looks for the onset, and is judged only from :data:`ONSET_S` before the alarm
to as long after it (later, the transient is over, and the test would only add chances of a
noise's excursion over 2 s: a step over 50 ms rejected a true ``theta_l`` bias 1.7 s after its
detection, naming ``theta_m`` alone)."""


def signature(channels: Mapping) -> dict:
    """
    Return the fault signature of each signal: the constraints that read it.

    Parameters
    ----------
    channels : Mapping
        Constraint name -> object with ``inputs`` (a joint's enabled channels).

    Returns
    -------
    dict
        Signal -> tuple of constraint names, in the channels' order, for every signal read.

    """
    return {s: tuple(c for c, ch in channels.items() if s in ch.inputs)
            for s in SIGNALS if any(s in ch.inputs for ch in channels.values())}


def _trim(p: np.ndarray) -> np.ndarray:
    nz = np.flatnonzero(np.abs(p) > 1e-12 * max(np.max(np.abs(p)), 1e-300))
    return p[nz[0]:] if nz.size else np.zeros(1)


def _is_zero(p: np.ndarray) -> bool:
    return not np.any(np.abs(p) > 0.0)


def _dc_gain(tf) -> float:
    num, den = tf
    return float(num[-1] / den[-1]) if den[-1] != 0.0 else math.inf


def _invertible(tf) -> bool:
    """Whether ``1 / tf`` is a stable filter with a finite, non-zero DC gain."""
    num, den = (_trim(p) for p in tf)
    if _is_zero(num) or num[-1] == 0.0 or den[-1] == 0.0:
        return False
    zeros = np.roots(num) if num.size > 1 else np.array([])
    return bool(np.all(zeros.real < 0.0))


def _ratio(tf_j, tf_star):
    """``tf_j / tf_star`` as ``(num, den)``, or None when it is not proper."""
    num = _trim(np.polymul(tf_j[0], tf_star[1]))
    den = _trim(np.polymul(tf_j[1], tf_star[0]))
    if num.size > den.size:
        return None
    return num / den[0], den / den[0]


@dataclass
class Hypothesis:
    """
    A fault of one signal, and how it would show in the joint's residuals.

    Attributes
    ----------
    signal : str
    estimator : str or None
        The residual ``j*`` that stands for the fault's effect; None when no residual can be
        inverted (the hypothesis is then judged by which constraints fault only).
    predictions : dict
        Constraint -> ``(num, den)`` of ``LPF H_js`` in s, for every other constraint that
        reads the signal (the others are predicted to stay at zero).

    """

    signal: str
    estimator: str | None
    predictions: dict = field(default_factory=dict)


def hypotheses(channels: Mapping) -> list:
    """
    Build one :class:`Hypothesis` per signal the channels read.

    Parameters
    ----------
    channels : Mapping
        Constraint name -> :class:`~sea_diagnostics.core.monitor.ConstraintChannel`.

    """
    out = []
    for s, reading in signature(channels).items():
        response = {c: channels[c].generator.fault_response(s) for c in reading}
        best, best_gain = None, 0.0
        for c in reading:
            if not _invertible(response[c]):
                continue
            ratios = {j: _ratio(response[j], response[c]) for j in reading if j != c}
            if any(h is None for h in ratios.values()):
                continue
            gain = abs(_dc_gain(response[c])) / max(channels[c].threshold, 1e-300)
            if gain > best_gain:
                best, best_gain, best_ratios = c, gain, ratios
        out.append(Hypothesis(s, best, {j: h for j, h in best_ratios.items()
                                        if not _is_zero(h[0])} if best else {}))
    return out


@dataclass
class Evidence:
    """
    What the residuals said of one hypothesis since the alarm.

    Attributes
    ----------
    signal : str
    rejected_s : float
        Stamp at which it was rejected [s]; NaN while it stands.
    by : str
        The constraint whose residual contradicted it (or ``structure:<constraint>``, a fault
        of a constraint that does not read the signal; ``invalid:<signal>``, another signal's
        invalid reading); empty while it stands.
    worst : float
        Largest mismatch over its allowance while a fault was raised (above 1 contradicts).

    """

    signal: str
    rejected_s: float = math.nan
    by: str = ""
    worst: float = 0.0

    @property
    def rejected(self) -> bool:
        """Whether the hypothesis was rejected."""
        return not math.isnan(self.rejected_s)


@dataclass
class IsolationOutput:
    """
    Per-sample isolation of a chunk.

    Attributes
    ----------
    suspects : ndarray of uint8, shape (n,)
        Bit ``k`` set when :attr:`Isolator.signals` ``[k]`` is suspected; 0 where no fault is
        raised.
    explained : ndarray of bool, shape (n,)
        False where a fault is raised and no single signal explains it.

    """

    suspects: np.ndarray
    explained: np.ndarray

    @classmethod
    def concatenate(cls, parts: list["IsolationOutput"]) -> "IsolationOutput":
        """Join the outputs of consecutive chunks."""
        return cls(np.concatenate([p.suspects for p in parts]),
                   np.concatenate([p.explained for p in parts]))


class IsolationSummary:
    """
    The suspects at the last sample with a fault raised, and since when: chunk by chunk.

    :meth:`add` takes the isolation of consecutive chunks; :meth:`result` gives what
    :func:`summarise` gives for them joined, holding only the run the mask is in.

    Parameters
    ----------
    signals : sequence of str
        :attr:`Isolator.signals`, whose order the bits follow.

    """

    def __init__(self, signals):
        self.signals = tuple(signals)
        self._first_s = math.nan  # stamp of the first sample with a fault raised
        self._final = None  # mask at the last sample with a fault raised, and
        self._since_s = math.nan  # the stamp from which the mask had that value without a break
        self._run = None  # (mask, stamp it began) of the run the last sample is in

    def add(self, t, output: IsolationOutput) -> "IsolationSummary":
        """Take the isolation ``output`` of the samples stamped ``t`` (shape (n,), [s])."""
        mask = output.suspects
        if not mask.size:
            return self
        changes = np.flatnonzero(mask[1:] != mask[:-1]) + 1  # where a new run begins
        faulted = np.flatnonzero((mask != 0) | ~output.explained)
        if faulted.size:
            last = int(faulted[-1])
            final = int(mask[last])
            if math.isnan(self._first_s):
                self._first_s = float(t[faulted[0]])
            before = changes[changes <= last]
            if before.size:  # the run of the last faulted sample begins in this chunk
                self._since_s = float(t[before[-1]])
            elif self._run is not None and self._run[0] == final:  # it runs on from before
                self._since_s = self._run[1]
            else:  # it begins with this chunk
                self._since_s = float(t[0])
            self._final = final
        begins = float(t[changes[-1]]) if changes.size else (
            self._run[1] if self._run is not None and self._run[0] == int(mask[0])
            else float(t[0]))
        self._run = (int(mask[-1]), begins)
        return self

    def result(self) -> tuple:
        """Return ``(suspects, since_s)`` as :func:`summarise` does."""
        if self._final is None:
            return (), math.nan
        since = max(self._since_s, self._first_s)
        return tuple(s for k, s in enumerate(self.signals) if self._final >> k & 1), since


def summarise(t, output: IsolationOutput, signals) -> tuple:
    """
    Return the suspects at the last sample with a fault raised, and the stamp since when.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Stamps of ``output``'s samples [s].
    output : IsolationOutput
        The isolation of those samples, in one piece.
    signals : sequence of str
        :attr:`Isolator.signals`, whose order the bits follow.

    Returns
    -------
    suspects : tuple of str
        Empty when no fault was raised, or when no single signal explained it.
    since_s : float
        From this stamp on the suspects were those [s]; NaN when no fault was raised.

    """
    return IsolationSummary(signals).add(t, output).result()


def describe_suspects(suspects) -> str:
    """Say what isolation found: ``tau_sea``, ``theta_m or theta_l``, or that none did."""
    return " or ".join(suspects) if suspects else "no single sensor explains the faults"


class _Sustained:
    """
    Sustained mismatches in one band: statistics over windows, against their allowances.

    Each test, a statistic of a pair's mismatch over a window ``W``, is held to the
    per-sample allowance, ``max(limit, 2 x healthy peak) + tolerance x prediction``, made of
    the same statistic: the healthy peak that statistic's over the buffer, the prediction's
    statistic, and the limit scaled by how far the statistic shrinks the healthy peak (as
    averaging a noise shrinks it). The statistics: the mean (a bias the noise of one sample
    hides), the RMS (a noise), and the step, the mean over ``W`` of the means over ``W`` (a
    triangle ``2 W - 1`` samples long): the change of the mismatch's integral across its
    middle, what a step fault leaves where a residual answers it with a transient (its area),
    with its two ends averaged rather than two samples, so that a prediction that
    differentiates a noisy estimator stays quiet. Sustained: a test counts only once it has
    stayed over its allowance for as long as its window (the step: half its window, as a
    transient's triangle stays over for ``2 W (1 - 1 / ratio)``). All the isolator's pairs at
    once, one row each.

    Parameters
    ----------
    pairs : int
        Rows: the (hypothesis, residual) pairs.
    tests : tuple of (str, int, bool)
        The statistics, ``"mean"``, ``"rms"`` or ``"step"``, each with its window [samples]
        and whether it looks for the onset: judged only up to :attr:`onset_until` samples
        since the restart (set after :meth:`learn`).

    """

    def __init__(self, pairs: int, tests: tuple):
        self.tests = tuple((str(st), int(w)) for st, w, _ in tests)
        self._onset = np.array([bool(o) for _, _, o in tests])
        bad = [st for st, _ in self.tests if st not in ("mean", "rms", "step")]
        if bad:
            raise ValueError(f"statistics must be mean, rms or step, got {bad[0]!r}")
        self._w = np.array([w for _, w in self.tests], dtype=np.int64)
        step = np.array([t == "step" for t, _ in self.tests])
        self._stay = np.where(step, np.maximum(self._w // 2, 1), self._w)
        self._span = np.where(step, 2 * self._w - 1, self._w)  # samples a statistic spans
        self._steps = np.flatnonzero(step)
        self._shape = (pairs, len(self.tests))
        self.restart()

    def restart(self) -> None:
        """Forget the healthy peaks and the recent samples (a new alarm)."""
        self.peak = np.full(self._shape[0], np.inf)  # each pair's healthy per-sample peak
        # Per pair and test: the healthy peak, and how many samples in a row the statistic
        # has been over its allowance.
        self.peaks = np.full(self._shape, np.inf)
        self._shrink = np.ones(self._shape)  # how far each statistic shrank the healthy peak
        self.runs = np.zeros(self._shape, dtype=np.int64)
        # Per pair: a test has lasted over its allowance since the restart (the onset
        # before the alarm included).
        self.lasted = np.zeros(self._shape[0], dtype=bool)
        self.onset_until = 0
        self._state = self._empty()

    def _empty(self):
        """
        Return the running sums before the first sample.

        Of each pair's mismatch, prediction and their squares, (pairs, 4, 1); of their means
        over each step's window, (pairs, 2, steps, 1); and the samples seen.
        """
        return (np.zeros((self._shape[0], 4, 1)),
                np.zeros((self._shape[0], 2, len(self._steps), 1)), 0)

    def learn(self, mismatch, prediction) -> None:
        """Take the healthy peaks from the buffer's mismatches and predictions, (pairs, n)."""
        if mismatch.shape[1] == 0:
            return
        self.peak = np.max(np.abs(mismatch), axis=1)
        m, _, full, self._state = self._statistics(self._empty(), mismatch, prediction,
                                                   predicted=False)
        peaks = np.max(np.where(full, m, -np.inf), axis=-1)
        self.peaks = np.where(np.isfinite(peaks), peaks, np.inf)  # (never full: not judged)
        with np.errstate(invalid="ignore", divide="ignore"):  # (no healthy peak: 1)
            shrink = np.minimum(self.peaks / self.peak[:, None], 1.0)
        self._shrink = np.where(np.isfinite(shrink), shrink, 1.0)

    def ratio(self, mismatch, prediction, limit, tolerance):
        """
        Return how far each pair's sustained mismatch is over its allowance, (pairs, n).

        Over 1 only where some test has stayed over its allowance for as long as it must;
        elsewhere at most 1. ``limit``: each pair's threshold, (pairs, n).
        """
        m, pred, full, self._state = self._statistics(self._state, mismatch, prediction)
        peaks = self.peaks[..., None]
        with np.errstate(invalid="ignore", divide="ignore"):  # (no healthy peak: not judged)
            allow = np.maximum(limit[:, None, :] * self._shrink[..., None],
                               BASELINE_FACTOR * peaks) + tolerance * pred
            ratio = np.where(full & np.isfinite(peaks), m / allow, 0.0)
        if self._onset.any():
            late = self._state[2] - mismatch.shape[1] + np.arange(1, mismatch.shape[1] + 1) \
                > self.onset_until
            ratio[:, self._onset] = np.where(late, 0.0, ratio[:, self._onset])
        runs = _runs(ratio > 1.0, self.runs)
        self.runs = runs[..., -1]
        lasting = np.where(runs >= self._stay[:, None], ratio, np.minimum(ratio, 1.0))
        worst = lasting.max(axis=1)
        self.lasted |= (worst > 1.0).any(axis=1)
        return worst

    def _statistics(self, state, mismatch, prediction, predicted=True):
        """
        Continue the running sums ``state`` over the samples; the tests' statistics.

        The prediction's statistics only when ``predicted`` (else ``prediction`` is returned
        unfilled).

        Returns
        -------
        mismatch, prediction : ndarray, shape (pairs, tests, n)
        full : ndarray of bool, shape (tests, n): the test's window is full.
        state : tuple
            The running sums to continue from: their last ``longest window + 1``, the means'
            sums their last ``longest step window + 1``.

        """
        held_sums, held_box, seen = state
        pairs, n, held = mismatch.shape[0], mismatch.shape[1], held_sums.shape[2]
        # (add.accumulate adds in order: chunks give the sums of one pass, to the last bit)
        rows = np.stack([mismatch, prediction, mismatch * mismatch, prediction * prediction],
                        axis=1)
        new = np.add.accumulate(np.concatenate([held_sums[:, :, -1:], rows], axis=2), axis=2)
        sums = np.concatenate([held_sums[:, :, :-1], new], axis=2)
        # Padded in front with the first sums where the history is shorter than a window, so
        # that every window is a slice (those not full yet are masked out).
        pad = max(0, int(self._w.max()) - held)
        at = pad + held
        padded = np.concatenate([np.repeat(sums[:, :, :1], pad, axis=2), sums], axis=2) \
            if pad else sums
        count = seen + np.arange(1, n + 1)  # samples seen up to each one
        full = count[None, :] >= self._span[:, None]
        m = np.empty((pairs, len(self.tests), n))
        pred = np.empty_like(m)
        means = np.empty((pairs, 2, len(self._steps), n))  # the steps' means over W
        i = 0
        for k, (stat, w) in enumerate(self.tests):
            rows = slice(2, 4) if stat == "rms" else slice(0, 2)
            x = (padded[:, rows, at:] - padded[:, rows, at - w:at - w + n]) / w
            if stat == "step":
                means[:, :, i] = np.where(count >= w, x, 0.0)  # (not full yet: none)
                i += 1
                continue
            if stat == "rms":
                np.sqrt(np.maximum(x[:, 0], 0.0), out=m[:, k])
                if predicted:
                    np.sqrt(np.maximum(x[:, 1], 0.0), out=pred[:, k])
                continue
            np.abs(x[:, 0], out=m[:, k])
            if predicted:
                np.abs(x[:, 1], out=pred[:, k])
        boxes = held_box
        if self._steps.size:
            # A running sum of the means over W, whose windows of W are the triangles.
            new = np.add.accumulate(np.concatenate([held_box[..., -1:], means], axis=3),
                                    axis=3)
            boxes = np.concatenate([held_box[..., :-1], new], axis=3)
            lead = max(0, int(self._w[self._steps].max()) - held_box.shape[3])
            padded = np.concatenate([np.repeat(boxes[..., :1], lead, axis=3), boxes], axis=3) \
                if lead else boxes
            start = lead + held_box.shape[3]
            for i, k in enumerate(self._steps):
                w = self._w[k]
                x = (padded[:, :, i, start:] - padded[:, :, i, start - w:start - w + n]) / w
                np.abs(x[:, 0], out=m[:, k])
                if predicted:
                    np.abs(x[:, 1], out=pred[:, k])
        keep = int(self._w.max()) + 1
        keep_box = int(self._w[self._steps].max()) + 1 if self._steps.size else 1
        # (copies: views would keep the whole chunk's sums alive with the state)
        return m, pred, full, (sums[:, :, -keep:].copy(), boxes[..., -keep_box:].copy(),
                               seen + n)


class _Pair:
    """
    The prediction of one residual under one hypothesis, low-passed in each band.

    ``filters[b]`` is ``None`` for a prediction of zero; ``baseline[b]`` the healthy peak of
    the mismatch in band ``b``.
    """

    def __init__(self, tf, lowpass_sos: list, fs: float):
        self.filters = [SosFilter(np.vstack([tustin_sos(tf[0], tf[1], fs), sos]))
                        if tf is not None else None for sos in lowpass_sos]
        self.baseline = [0.0] * len(lowpass_sos)

    def restart(self) -> None:
        """Restart the prediction filters and forget the baselines (a new alarm)."""
        for f in self.filters:
            if f is not None:
                f.restart()
        self.baseline = [0.0] * len(self.filters)

    def predict(self, b: int, x, n: int):
        """Return the prediction in band ``b`` from the estimator's residual ``x``."""
        f = self.filters[b]
        return f(x) if f is not None else np.zeros(n)


class Isolator:
    """
    Single-sensor fault isolation of one joint, fed each sample's residuals and decisions.

    Parameters
    ----------
    channels : Mapping
        Constraint name -> :class:`~sea_diagnostics.core.monitor.ConstraintChannel`, the
        joint's enabled constraints.
    settings : MonitorSettings

    """

    def __init__(self, channels: Mapping, settings):
        fs = settings.sample_rate_hz
        self._names = tuple(channels)
        self._inputs = {c: channels[c].inputs for c in self._names}
        # A constraint evaluated by a CUSUM is held to h, in SDs: its mismatches are compared
        # with its threshold in the residual's unit instead.
        self._allowance = {c: channels[c].threshold for c in self._names
                           if getattr(channels[c], "sequential", None) is not None}
        self.enabled = settings.isolation_enabled
        self.hypotheses = hypotheses(channels) if self.enabled else []
        self.signals = tuple(h.signal for h in self.hypotheses)
        self._tolerance = settings.isolation_model_tolerance
        self._reject_n = max(1, round(settings.isolation_reject_s * fs))
        self._window_s = settings.isolation_window_s
        size = max(1, round(settings.isolation_baseline_s * fs))
        self._ring = _Ring(len(self._names) + 1, size)
        # The detection's band, where means are compared, and a wider one for the onset
        # transients it removes (a theta_m step's spike in r3, a theta_l step's ringing in r2).
        cutoffs = [settings.filter_cutoff_hz]
        if settings.isolation_transient_cutoff_hz > settings.filter_cutoff_hz:
            cutoffs.append(settings.isolation_transient_cutoff_hz)
        lowpass = [butter_lowpass_sos(fc, fs) for fc in cutoffs]
        self._lowpass = [{c: SosFilter(sos) for c in self._names} for sos in lowpass]
        # Under each hypothesis, each other constraint: predicted from the estimator where it
        # reads the signal (not at all without an estimator), else predicted to stay at zero.
        self._pairs = {h.signal: {c: _Pair(h.predictions.get(c), lowpass, fs)
                                  for c in self._names if c != h.estimator
                                  and (h.estimator or h.signal not in channels[c].inputs)}
                       for h in self.hypotheses}
        # The sustained mismatch of every pair, per band: its mean and RMS in the detection's
        # band (a bias, a noise); in the wider one the onset's mean and step, and the RMS (a
        # noise the first filters out).
        # Windows of at most a quarter of the buffer, so that their healthy peaks there are
        # peaks (SUSTAIN_S).
        self._rows = [(s, c) for s, pairs in self._pairs.items() for c in pairs]
        self._row_of = {sc: k for k, sc in enumerate(self._rows)}
        self._lasting = []
        for b in range(len(lowpass)) if self._rows else ():
            tests = tuple((stat, round(x * fs), onset)
                          for stat, windows, onset in SUSTAIN_S[min(b, 1)]
                          for x in windows if 1 < round(x * fs) <= size // 4)
            if not tests:
                self._lasting = []  # (too short a buffer to learn a healthy peak from)
                break
            self._lasting.append(_Sustained(len(self._rows), tests))
        self._estimator = {h.signal: h.estimator for h in self.hypotheses}
        self._reads = {s: {c for c in self._names if s in self._inputs[c]}
                       for s in self.signals}
        self._col = {c: i for i, c in enumerate(self._names)}
        # The last finite residual of each constraint, for gaps; shared with the compiled step.
        self._held = np.zeros(len(self._names))
        self._block = max(1, round(BLOCK_S * fs))
        self._onset = round(ONSET_S * fs)
        # The grid behind the stamps the bank judges: lost samples are filled in for its
        # filters as far as the channels bridge them for theirs (max_bridged_gap_s).
        self._clock = SampleClock(fs)
        self._bridged = round(settings.max_bridged_gap_s * fs)
        self._last = None  # the last sample judged: stamp and residuals
        self._gap_s = math.nan  # since the activation, the last sample before a long gap
        self._pending = []  # samples step() holds for the next block
        self._unheard()
        self.active = False
        self._clear()

    # -- state --------------------------------------------------------------------------------

    def _clear(self) -> None:
        self.evidence = {s: Evidence(s) for s in self.signals}
        self._run = dict.fromkeys(self.signals, 0)
        self._invalid = set()
        self._faulted = set()
        # Per constraint: the stamp it was last evaluated at since the activation [s].
        self._evaluated_s = np.full(len(self._names), math.nan)
        self._current = 0  # suspects bit mask at the last sample
        self._fault_now = False
        self._first_fault_s = math.nan  # stamp of the first sample with a fault raised
        self.frozen = False  # the window is over: the answer is kept until a reset

    def clear(self) -> None:
        """Forget the evidence (a reset): the next alarm starts from the buffer again."""
        self.flush()
        self._deactivate()
        self._unheard()

    def _unheard(self) -> None:
        """Forget each constraint's last decision (:meth:`step` holds it over samples)."""
        nan = math.nan
        self._decided = [(nan, nan, Level.OK, False, nan, nan) for _ in self._names]

    def _deactivate(self) -> None:
        self.active = False
        self._last = None
        self._gap_s = math.nan
        self._clear()

    def restart(self) -> None:
        """Start afresh: buffer emptied, evidence forgotten (a restart of the joint)."""
        self._pending = []
        self._ring.clear()
        self._held[:] = 0.0
        self.clear()

    @property
    def suspects(self) -> tuple:
        """Return the signals suspected now, in :data:`~.signals.SIGNALS` order."""
        return tuple(s for s, bit in zip(self.signals, self._mask_bits()) if self._current & bit)

    @property
    def mask(self) -> int:
        """Return the suspects as bits: bit ``k`` for :attr:`signals` ``[k]``."""
        return self._current

    @property
    def explained(self) -> bool:
        """Say whether a single signal explains the raised faults (True while none is raised)."""
        return not self._fault_now or bool(self._current)

    def _mask_bits(self):
        return [1 << k for k in range(len(self.signals))]

    # -- processing ---------------------------------------------------------------------------

    def process(self, t, r: Mapping, limit: Mapping, level: Mapping, fault: Mapping,
                invalid: Mapping) -> IsolationOutput:
        """
        Isolate over a chunk of ``n`` samples.

        Parameters
        ----------
        t : ndarray, shape (n,)
            Stamps [s].
        r, limit, level, fault : Mapping
            Constraint -> array of shape (n,): residual (NaN where not evaluated), the
            threshold it was held to, :class:`~sea_diagnostics.core.detector.Level`, whether
            a fault is raised.
        invalid : Mapping
            Signal -> bool array of shape (n,), True where its reading was not finite.

        """
        self.flush()  # samples step() held come first
        t = np.atleast_1d(np.asarray(t, dtype=float))
        n = t.size
        suspects = np.zeros(n, dtype=np.uint8)
        explained = np.ones(n, dtype=bool)
        if n == 0 or not self.enabled:
            return IsolationOutput(suspects, explained)
        rr = np.vstack([self._fill(c, np.asarray(r[c], dtype=float)) for c in self._names])
        lv = np.vstack([np.asarray(level[c]) for c in self._names])
        fl = np.vstack([np.asarray(fault[c], dtype=bool) for c in self._names])
        lim = np.vstack([np.broadcast_to(np.asarray(self._allowance.get(c, limit[c]),
                                                    dtype=float), (n,))
                         for c in self._names])
        inv = np.vstack([np.asarray(invalid.get(s, np.zeros(n, bool)), dtype=bool)
                         for s in self.signals]) if self.signals else np.zeros((0, n), bool)
        alarm = ((lv == Level.WARN) | (lv == Level.FAULT) | fl).any(axis=0)
        calm = ~fl.any(axis=0) & ((lv == Level.OK) | (lv == Level.WARMUP)).all(axis=0)
        k = 0
        while k < n:
            if not self.active:
                on = np.flatnonzero(alarm[k:])
                stop = k + int(on[0]) if on.size else n
                self._ring.append(np.vstack([t[k:stop], rr[:, k:stop]]))
                if stop < n:
                    self._activate(lim[:, stop])
                k = stop
                continue
            off = np.flatnonzero(calm[k:])
            stop = k + int(off[0]) if off.size else n
            # Lost samples filled in; the bank's answers are those of the samples given.
            m = len(self._names)
            both, held, real = self._filled(
                np.vstack([t[k:stop], rr[:, k:stop]]),
                np.vstack([lim[:, k:stop], fl[:, k:stop], inv[:, k:stop]]))
            self._note_restart(t[k:stop], np.vstack([np.asarray(r[c], dtype=float)[k:stop]
                                                     for c in self._names]))
            te, rre, lime = both[0], both[1:], held[:m]
            fle, inve = held[m:2 * m] != 0.0, held[2 * m:] != 0.0
            sus, exp = np.zeros(te.size, dtype=np.uint8), np.ones(te.size, dtype=bool)
            # In pieces: the bank's arrays grow with the samples judged at once (an alarm
            # can last minutes of a recording), and pieces give the answers of one pass.
            for a in range(0, te.size, JUDGE_BLOCK):
                b = min(te.size, a + JUDGE_BLOCK)
                sus[a:b], exp[a:b] = self._active(te[a:b], rre[:, a:b], lime[:, a:b],
                                                  fle[:, a:b], inve[:, a:b])
            suspects[k:stop], explained[k:stop] = sus[real], exp[real]
            self._ring.append(np.vstack([t[k:stop], rr[:, k:stop]]))
            if stop < n:
                self._deactivate()
            k = stop
        return IsolationOutput(suspects, explained)

    def step(self, t: float, out: Mapping, values: Mapping = MappingProxyType({})) -> tuple:
        """
        Isolate one sample: the rules of :meth:`process` for floats.

        Parameters
        ----------
        t : float
            Stamp [s].
        out : Mapping
            Constraint -> ``(r, e, level, fault, limit, tracked)`` of the constraints
            evaluated at ``t`` (:meth:`~sea_diagnostics.core.monitor.JointMonitor.step`).
        values : Mapping
            The sample's readings, signal -> value: a value that is not finite is an invalid
            reading.

        Returns
        -------
        tuple
            The suspects: while the bank runs, as of the last block of ``BLOCK_S``
            (:meth:`flush`), so at most that late; the samples' answers are those of
            :meth:`process`.

        """
        if not self.enabled:
            return ()
        # A constraint not evaluated at t (a frame some topics did not come for) keeps its
        # last decision: the joint is not calm because the message that says so was lost.
        decided = self._decided
        alarm = False
        for i, c in enumerate(self._names):
            o = out.get(c)
            if o is not None:
                decided[i] = (math.nan, math.nan, o[2], o[3], o[4], math.nan)
            o = decided[i]
            if o[3] or o[2] == 1 or o[2] == 2:  # a fault, WARN or FAULT
                alarm = True
        if self.frozen and not self._pending:
            # The answer is kept: only the buffer, and whether the joint is calm again.
            self._hold(out)
            self._ring.append_one(t, self._held)
            fault = any(o[3] for o in decided)
            if not fault and all(o[2] == 0 or o[2] == 3 for o in decided):
                self._deactivate()
                return ()
            self._current = self._kept if fault else 0
            self._fault_now = fault
            return self.suspects
        if not alarm and not self.active and not self._pending:
            # The common case, kept cheap: into the buffer.
            self._hold(out)
            self._ring.append_one(t, self._held)
            return ()
        # Around an alarm, in blocks: the bank's cost is per call, not per sample.
        self._pending.append((t, [out.get(c, decided[i]) for i, c in enumerate(self._names)],
                              tuple(s for s in self.signals
                                    if s in values and not math.isfinite(values[s]))))
        if len(self._pending) >= self._block:
            self.flush()
        return self.suspects

    def _hold(self, out: Mapping) -> None:
        """Keep each evaluated constraint's residual where it is finite (not NaN)."""
        held = self._held
        for i, c in enumerate(self._names):
            o = out.get(c)
            if o is not None and o[0] == o[0]:
                held[i] = o[0]

    def flush(self) -> None:
        """Process the samples :meth:`step` holds back (done every ``BLOCK_S`` of them)."""
        if not self._pending:
            return
        t = np.array([p[0] for p in self._pending])
        cols = list(zip(*(p[1] for p in self._pending)))  # per constraint: the samples' tuples
        values = {c: np.array(cols[i], dtype=float).reshape(len(t), -1)
                  for i, c in enumerate(self._names)}
        bad = {s: np.array([s in p[2] for p in self._pending]) for s in self.signals}
        self._pending = []
        self.process(t, {c: v[:, 0] for c, v in values.items()},
                     {c: v[:, 4] for c, v in values.items()},
                     {c: v[:, 2].astype(np.int8) for c, v in values.items()},
                     {c: v[:, 3] != 0.0 for c, v in values.items()}, bad)

    # -- internals ----------------------------------------------------------------------------

    def _fill(self, c: str, x: np.ndarray) -> np.ndarray:
        """``x`` with each non-finite value replaced by the last finite one before it."""
        good = np.isfinite(x)
        if good.all():
            if x.size:
                self._held[self._col[c]] = x[-1]
            return x
        idx = np.where(good, np.arange(x.size), -1)
        np.maximum.accumulate(idx, out=idx)
        out = np.where(idx >= 0, x[np.maximum(idx, 0)], self._held[self._col[c]])
        if x.size:
            self._held[self._col[c]] = out[-1]
        return out

    def _filled(self, rows: np.ndarray, held=None) -> tuple:
        """
        Return the samples with lost ones filled in.

        The stamps are placed on the sample grid by the bank's clock (continued from the last
        call since the activation). Where samples are missing between two, as many as the
        channels bridge (``max_bridged_gap_s``), the stamps and residuals are interpolated
        linearly between the samples either side (the samples given are kept exactly), and
        ``held`` (limits, faults, invalid readings) takes the later sample's, so that the
        bank's filters see one sample per period, as the channels' filters do.

        Parameters
        ----------
        rows : ndarray, shape (1 + constraints, n)
            Stamps [s] and residuals.
        held : ndarray, shape (k, n), optional
            Rows taken from the later sample where one is filled in.

        Returns
        -------
        rows : ndarray, shape (1 + constraints, n + filled)
        held : ndarray, shape (k, n + filled), or None
        real : ndarray of bool, shape (n + filled,)
            True at the samples given.

        """
        n = rows.shape[1]
        if n == 0:
            return rows, held, np.ones(0, dtype=bool)
        steps, _ = self._clock.process(rows[0])
        miss = np.where((steps > 1) & (steps - 1 <= self._bridged), steps - 1, 0)
        last, self._last = self._last, rows[:, -1].copy()
        if last is None:
            miss[0] = 0
        # A gap longer than the channels bridge restarts their filters: from it on their
        # residuals are not to be trusted as evidence (their restart's transient).
        restart = np.flatnonzero(steps - 1 > self._bridged)
        if restart.size and held is not None and math.isnan(self._gap_s):
            k = int(restart[0])  # (the gap's last sample before it: the filled ones are not)
            before_gap = rows[0, k - 1] if k else (rows[0, 0] if last is None else last[0])
            self._gap_s = float(before_gap)
        if not miss.any():
            return rows, held, np.ones(n, dtype=bool)
        before = np.concatenate([(last if last is not None else rows[:, 0])[:, None],
                                 rows[:, :-1]], axis=1)
        size = miss + 1
        at = np.repeat(np.arange(n), size)  # each output column's sample
        # Where in its gap an output column is: its sample itself at the gap's size.
        pos = np.arange(at.size) - np.repeat(np.cumsum(size) - size, size) + 1
        real = pos == size[at]
        out = rows[:, at]  # (the samples given exactly as given: chunks change nothing)
        fill = ~real
        out[:, fill] = before[:, at[fill]] + (rows[:, at[fill]] - before[:, at[fill]]) \
            * (pos[fill] / size[at[fill]])
        return out, None if held is None else held[:, at], real

    def _note_restart(self, t, r) -> None:
        """
        End the evidence where a channel restarted its filters over a gap in its own inputs.

        A channel restarts when its inputs were missing for longer than it bridges, which the
        samples' stamps do not show when only some topics were lost (frames incomplete about
        a gap): a constraint evaluated again that long after it last was, since the
        activation. ``t`` (n,) the stamps [s], ``r`` (constraints, n) the residuals as given
        (NaN: not evaluated).
        """
        seen = np.isfinite(r)
        fs = self._clock.rate_hz
        gap_s = math.inf
        for i in range(r.shape[0]):
            at = np.flatnonzero(seen[i])
            if not at.size:
                continue
            prev = np.concatenate([[self._evaluated_s[i]], t[at[:-1]]])
            # (not evaluated before, since the activation: nothing to have restarted over)
            over = np.flatnonzero(np.round((t[at] - prev) * fs) - 1 > self._bridged)
            if over.size:  # the evidence ends with the last sample it was evaluated at
                gap_s = min(gap_s, float(prev[over[0]]))
            self._evaluated_s[i] = t[at[-1]]
        if gap_s < math.inf and math.isnan(self._gap_s):
            self._gap_s = gap_s

    def _activate(self, limit) -> None:
        """
        Run the bank over the buffer from steady state; its peaks are the baseline.

        The buffer's last :data:`ONSET_S` is left out of the baseline, and its sustained
        statistics are carried on (held to ``limit``, each constraint's threshold), so that
        the mismatch of a fault's onset just before the alarm counts as evidence.
        """
        self.active = True
        self._clear()
        past = self._ring.ordered()
        for band in self._lowpass:
            for f in band.values():
                f.restart()
        for pairs in self._pairs.values():
            for p in pairs.values():
                p.restart()
        for lasting in self._lasting:
            lasting.restart()
        self._clock.restart()
        self._gap_s = math.nan
        self._last = None
        if past.shape[1] == 0:
            return
        past, _, _ = self._filled(past)
        rr = past[1:]
        healthy = max(0, rr.shape[1] - self._onset)
        for b, lr, preds in self._predictions(rr):
            for (s, c), pred in zip(self._rows, preds):
                miss = np.abs(lr[c][:healthy] - pred[:healthy])
                self._pairs[s][c].baseline[b] = float(np.max(miss, initial=0.0))
            if self._lasting:
                mismatch = self._rows_of(lr) - preds
                self._lasting[b].learn(mismatch[:, :healthy], preds[:, :healthy])
                self._lasting[b].onset_until = rr.shape[1] + self._onset
                if healthy < rr.shape[1]:
                    rest = preds.shape[1] - healthy
                    limits = self._rows_of({c: np.full(rest, limit[i])
                                            for i, c in enumerate(self._names)})
                    self._lasting[b].ratio(mismatch[:, healthy:], preds[:, healthy:], limits,
                                           self._tolerance)

    def _rows_of(self, by_constraint):
        """Stack a constraint -> array mapping into the pairs' rows, shape (pairs, n)."""
        return np.array([by_constraint[c] for _, c in self._rows])

    def _predictions(self, rr):
        """
        Yield, per band, the low-passed residuals and every pair's prediction.

        Yields
        ------
        b : int
        lr : dict
            Constraint -> the residual low-passed in band ``b``, shape (n,).
        preds : ndarray, shape (pairs, n)
            The predictions, in the order of ``self._rows``.

        """
        n = rr.shape[1]
        for b, band in enumerate(self._lowpass):
            lr = {c: band[c](rr[i]) for i, c in enumerate(self._names)}
            preds = np.empty((len(self._rows), n))
            for k, (s, c) in enumerate(self._rows):
                star = self._estimator[s]
                preds[k] = self._pairs[s][c].predict(
                    b, rr[self._names.index(star)] if star else None, n)
            yield b, lr, preds

    def _active(self, t, rr, lim, fl, inv):
        """Judge the hypotheses over the window after the first fault; then keep the answer."""
        n = t.size
        faulted = fl.any(axis=0)
        if math.isnan(self._first_fault_s) and faulted.any():
            self._first_fault_s = float(t[int(np.argmax(faulted))])
        cut = n
        if not self.frozen and not math.isnan(self._first_fault_s):
            cut = int(np.searchsorted(t, self._first_fault_s + self._window_s))
        if self.frozen:
            cut = 0
        if cut >= n:
            return self._judge(t, rr, lim, fl, inv)
        suspects = np.zeros(n, dtype=np.uint8)
        if cut > 0:
            suspects[:cut], _ = self._judge(t[:cut], rr[:, :cut], lim[:, :cut], fl[:, :cut],
                                            inv[:, :cut])
        if not self.frozen:
            self.frozen = True
            self._kept = self._current
        suspects[cut:] = self._kept
        suspects[~faulted] = 0
        self._current = int(suspects[-1])
        self._fault_now = bool(faulted[-1])
        return suspects, ~faulted | (suspects != 0)

    def _judge(self, t, rr, lim, fl, inv):
        n = t.size
        # Residual mismatches are evidence up to a gap the channels restarted over.
        trusted = t <= self._gap_s if not math.isnan(self._gap_s) else np.ones(n, dtype=bool)
        lrs, preds, lasting, before = [], [], [], []
        if self._lasting:
            limits = self._rows_of({c: lim[i] for i, c in enumerate(self._names)})
        for b, lr, pred in self._predictions(rr):
            lrs.append(lr)
            preds.append(pred)
            if self._lasting:
                held = self._lasting[b]
                before.append(held.lasted.copy())
                lasting.append(held.ratio(self._rows_of(lr) - pred, pred, limits,
                                          self._tolerance))
                held.lasted = before[-1] | ((lasting[-1] > 1.0) & trusted).any(axis=1)
        faulted = fl.any(axis=0)
        # Since the alarm: which constraints faulted, which signals read invalid, per sample.
        ever = np.vstack([np.logical_or.accumulate(fl[i]) | (c in self._faulted)
                          for i, c in enumerate(self._names)])
        self._faulted |= {c for i, c in enumerate(self._names) if ever[i, -1]}
        bad_reading = np.vstack([np.logical_or.accumulate(inv[k]) | (s in self._invalid)
                                 for k, s in enumerate(self.signals)]) \
            if self.signals else np.zeros((0, n), dtype=bool)
        self._invalid |= {s for k, s in enumerate(self.signals) if bad_reading[k, -1]}
        if self._invalid:
            # A failed reading is its own evidence: it names its sensor, and no other.
            first = int(np.argmax(bad_reading.any(axis=0)))
            named = next(s for k, s in enumerate(self.signals) if bad_reading[k, first])
            for s in self.signals:
                ev = self.evidence[s]
                if s not in self._invalid and not ev.rejected:
                    ev.rejected_s, ev.by = float(t[first]), f"invalid:{named}"
        suspects = np.zeros(n, dtype=np.uint8)
        tol = self._tolerance
        for bit, s in zip(self._mask_bits(), self.signals):
            ev = self.evidence[s]
            bad = np.zeros(n, dtype=bool)
            # Since the restart, a sustained mismatch has lasted (kept until a fault is raised:
            # the onset's comes before it).
            lasted = np.zeros(n, dtype=bool)
            culprit = np.full(n, -1)
            # A fault of a constraint that does not read s: s cannot have caused it.
            for i, c in enumerate(self._names):
                if c not in self._reads[s]:
                    culprit = np.where(fl[i] & (culprit < 0), len(self._names) + i, culprit)
                    bad |= fl[i]
            for c, p in self._pairs[s].items():
                i = self._names.index(c)
                k = self._row_of[(s, c)]
                for b, lr in enumerate(lrs):
                    pred = preds[b][k]
                    # A model error leaves a share of the predicted response unexplained (not
                    # of the measured one: that would excuse a response s cannot make).
                    allow = np.maximum(lim[i], BASELINE_FACTOR * p.baseline[b]) \
                        + tol * np.abs(pred)
                    ratio = np.abs(lr[c] - pred) / allow
                    if lasting:
                        # (a lasting after a gap the channels restarted over is not kept)
                        pair = np.logical_or.accumulate((lasting[b][k] > 1.0) & trusted) \
                            | before[b][k]
                        culprit = np.where(pair & (culprit < 0), i, culprit)
                        lasted |= pair
                        np.fmax(ratio, lasting[b][k], out=ratio)
                    over = (ratio > 1.0) & trusted
                    if faulted.any():
                        ev.worst = max(ev.worst, float(np.max(ratio[faulted & trusted],
                                                              initial=0.0)))
                    culprit = np.where(over & (culprit < 0), i, culprit)
                    bad |= over
            bad &= faulted  # judged only while a fault is raised
            alive = np.zeros(n, dtype=bool)
            if not ev.rejected:
                runs = _runs(bad, self._run[s])
                self._run[s] = int(runs[-1])
                # (a sustained mismatch has lasted its window: it needs no more)
                hit = np.flatnonzero((runs >= self._reject_n) | (lasted & faulted))
                alive[:int(hit[0]) if hit.size else n] = True
                if hit.size:
                    k = int(hit[0])
                    ev.rejected_s = float(t[k])
                    j = int(culprit[k])
                    ev.by = (self._names[j] if j < len(self._names)
                             else f"structure:{self._names[j - len(self._names)]}")
            # A suspect must be read by a constraint that faulted.
            reads = [i for i, c in enumerate(self._names) if c in self._reads[s]]
            alive &= ever[reads].any(axis=0)
            suspects |= np.where(alive, bit, 0).astype(np.uint8)
        named = np.zeros(n, dtype=np.uint8)
        for bit, k in zip(self._mask_bits(), range(len(self.signals))):
            named |= np.where(bad_reading[k], bit, 0).astype(np.uint8)
        suspects = np.where(named != 0, named, suspects).astype(np.uint8)
        suspects[~faulted] = 0
        self._current = int(suspects[-1])
        self._fault_now = bool(faulted[-1])
        return suspects, ~faulted | (suspects != 0)


def _runs(bad: np.ndarray, start) -> np.ndarray:
    """
    Length of the run of True ending at each sample, continuing a run of ``start``.

    Along the last axis of ``bad``; ``start`` is an int, or an array of the other axes' shape.
    """
    n = bad.shape[-1]
    idx = np.arange(n)
    last_false = np.where(~bad, idx, -1)
    np.maximum.accumulate(last_false, axis=-1, out=last_false)
    runs = idx - last_false
    runs = np.where(last_false < 0, runs + np.asarray(start)[..., None], runs)
    return np.where(bad, runs, 0)


class _Ring:
    """
    The last ``size`` columns of a ``(rows, n)`` stream.

    Held as the rows of :attr:`columns`, shape ``(size, rows)``, written in a circle, with
    ``[next slot, columns held]`` in a float array: the compiled step appends to both.
    """

    def __init__(self, rows: int, size: int):
        self._rows, self._size = rows, size
        self.columns = np.zeros((size, rows))
        self._st = np.zeros(2)

    def clear(self) -> None:
        self._st[:] = 0.0

    def append_one(self, t: float, column) -> None:
        """Append one column: stamp ``t`` [s] and ``rows - 1`` values."""
        k = int(self._st[0])
        row = self.columns[k]
        row[0] = t
        row[1:] = column
        self._st[0] = (k + 1) % self._size
        self._st[1] = min(self._st[1] + 1.0, self._size)

    def append(self, block: np.ndarray) -> None:
        """Append the columns of ``block``, shape ``(rows, n)``."""
        block = block[:, -self._size:]
        n = block.shape[1]
        k = int(self._st[0])
        self.columns[(k + np.arange(n)) % self._size] = block.T
        self._st[0] = (k + n) % self._size
        self._st[1] = min(self._st[1] + n, self._size)

    def ordered(self) -> np.ndarray:
        """Return the columns held, oldest first, shape ``(rows, n)``."""
        m, k = int(self._st[1]), int(self._st[0])
        return self.columns[(k - m + np.arange(m)) % self._size].T.copy()
