"""
How a real driver's messages come: stamp jitter, lost cycles, a topic whose clock drifts.

The simulator samples its joints on an exact grid, ``k / rate_hz``. A driver on a robot does
too (a bus cycle) but stamps its messages from a software loop that runs late or early, loses
cycles, and may publish some topics from another board whose clock gains on the first.
:class:`StampTiming` turns the grid into such stamps, seeded, for the simulator node:

- ``jitter_periods``: each cycle's stamp moves by a uniform amount within ``+-jitter_periods``
  of a period, the same for every topic of the cycle (one loop stamps them all); the readings
  stay those of the grid time. A non-real-time Linux loop at 500 Hz to 1 kHz jitters by tens
  of percent of a period (cyclictest latencies of 0.1 to 1 ms without PREEMPT_RT);
- ``loss_probability`` and ``loss_burst``: each cycle starts, with that probability, a burst of
  ``loss_burst`` lost cycles (no topic published), as a congested network loses messages;
- ``drift_ppm`` and ``drift_topic``: the stamps of that topic gain ``drift_ppm`` millionths of
  the elapsed time on the others', as a second board's crystal does (tens of ppm).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.spec import parameter

__all__ = ["DRIFT_TOPICS", "StampTiming", "TimingParams", "irregular_picks", "irregular_stamps",
           "timing_seed"]

_STREAM = 1 << 20
"""Spawn key of the timing's random stream: apart from the joints' (0, 1, ...)."""


def timing_seed(seed: int) -> np.random.SeedSequence:
    """Return the seed sequence of the timing of a simulator seeded with ``seed``."""
    return np.random.SeedSequence(seed, spawn_key=(_STREAM,))


DRIFT_TOPICS = ("none", "joint_states", "motor_states", "sea_torque", "motor_current",
                "motor_voltage")
"""What ``timing.drift_topic`` may name: none, or one of the monitor's input topics."""


@dataclass(frozen=True)
class TimingParams:
    """The simulator node's timing nuisances (``timing.*``); the defaults add none."""

    jitter_periods: float = parameter(
        0.0, key="timing.jitter_periods", low=0.0, low_inclusive=True, high=0.5,
        high_inclusive=False, read_only=True,
        description="(node) stamps jitter uniformly within +- this fraction of a period, the "
                    "same for every topic of a cycle")
    loss_probability: float = parameter(
        0.0, key="timing.loss_probability", low=0.0, low_inclusive=True, high=1.0,
        high_inclusive=False, read_only=True,
        description="(node) probability that a cycle starts a burst of lost cycles")
    loss_burst: int = parameter(1, kind="int", key="timing.loss_burst", low=1, read_only=True,
                                description="(node) cycles lost in each burst")
    drift_ppm: float = parameter(0.0, key="timing.drift_ppm", unit="ppm", low=-1e4, high=1e4,
                                 low_inclusive=True, high_inclusive=True, read_only=True,
                                 description="(node) how fast the stamps of timing.drift_topic "
                                             "gain on the others")
    drift_topic: str = parameter("none", kind="choice", key="timing.drift_topic",
                                 choices=DRIFT_TOPICS, read_only=True,
                                 description="(node) the topic whose clock drifts")


class StampTiming:
    """
    Stamps and losses of the cycles of a simulator, in order.

    Parameters
    ----------
    params : TimingParams
    rate_hz : float
        The grid's rate [Hz].
    seed_sequence : numpy.random.SeedSequence
        The stream of this timing, apart from every joint's.

    Examples
    --------
    >>> import numpy as np
    >>> timing = StampTiming(TimingParams(jitter_periods=0.45, drift_ppm=100.0,
    ...                                   drift_topic="sea_torque"), 1000.0,
    ...                      timing_seed(1))
    >>> offsets, kept = timing.cycles(np.arange(3), ["joint_states", "sea_torque"])
    >>> bool(np.all(np.abs(offsets["joint_states"] - np.arange(3) * 1_000_000) <= 450_000))
    True
    >>> (offsets["sea_torque"] - offsets["joint_states"]).tolist(), kept.tolist()
    ([0, 100, 200], [True, True, True])

    """

    def __init__(self, params: TimingParams, rate_hz: float, seed_sequence):
        self.params = params
        self._period_ns = 1e9 / float(rate_hz)
        # One stream each, so that chunks of any size draw the same numbers.
        self._jitter_rng, self._loss_rng = (np.random.default_rng(s)
                                            for s in seed_sequence.spawn(2))
        self._burst_left = 0

    def cycles(self, index: np.ndarray, topics) -> tuple[dict, np.ndarray]:
        """
        Stamps of the next cycles, whose grid indices are ``index`` (shape (n,), from 0).

        Returns
        -------
        offsets_ns : dict
            Topic -> int64 array (n,): each cycle's stamp after the first cycle's [ns].
        kept : ndarray of bool, shape (n,)
            Whether the cycle is published.

        """
        p = self.params
        index = np.asarray(index)
        n = index.size
        grid_ns = index * self._period_ns
        jitter = self._jitter_rng.uniform(-p.jitter_periods, p.jitter_periods, n) if \
            p.jitter_periods else np.zeros(n)
        stamp_ns = grid_ns + jitter * self._period_ns
        kept = np.ones(n, dtype=bool)
        if p.loss_probability:
            starts = self._loss_rng.random(n) < p.loss_probability
            # A burst may run on from the last call; a start inside a burst is no new one.
            end = min(self._burst_left, n)
            kept[:end] = False
            for k in np.flatnonzero(starts).tolist():
                if k >= end:
                    kept[k:k + p.loss_burst] = False
                    end = k + p.loss_burst
            self._burst_left = max(self._burst_left - n, end - n, 0)
        offsets = {}
        for topic in topics:
            drift = p.drift_ppm * 1e-6 * grid_ns if topic == p.drift_topic else 0.0
            offsets[topic] = np.rint(stamp_ns + drift).astype(np.int64)
        return offsets, kept


def irregular_stamps(duration_s: float, rng, mean_rate_hz: float = 550.0,
                     min_interval_s: float = 0.7e-3, max_interval_s: float = 16e-3,
                     long_share: float = 0.07, pause_s: float = 0.2,
                     pauses_per_s: float = 0.05) -> np.ndarray:
    """
    Sample times of an irregular logger over ``[0, duration_s)``, increasing [s].

    The defaults are a microcontroller logging over a serial or CAN bus: about 550 Hz on
    average, intervals from 0.7 to 16 ms, and a 200 ms pause every 20 s on average. An
    interval is uniform from ``min_interval_s`` to a knee (the loop's ordinary period,
    jittered), or, with probability ``long_share``, from the knee to ``max_interval_s`` (the
    loop held up); the knee is where the mean interval is ``1 / mean_rate_hz``. Pauses of
    ``pause_s`` come as a Poisson process of ``pauses_per_s``.

    Parameters
    ----------
    duration_s : float
        Length of the log [s].
    rng : numpy.random.Generator
        Draws the intervals and the pauses.
    mean_rate_hz : float
        Samples per second, pauses aside [Hz].
    min_interval_s, max_interval_s : float
        Shortest and longest interval, pauses aside [s].
    long_share : float
        Share of the intervals above the knee, in [0, 1).
    pause_s : float
        Length of each pause [s].
    pauses_per_s : float
        Their rate [1/s].

    Raises
    ------
    ValueError
        When no knee between the bounds gives that mean.

    """
    p = long_share
    knee = 2.0 / mean_rate_hz - (1.0 - p) * min_interval_s - p * max_interval_s
    if not min_interval_s < knee < max_interval_s:
        raise ValueError(f"intervals from {min_interval_s} to {max_interval_s} s, "
                         f"{long_share:.0%} of them long, cannot average 1 / {mean_rate_hz} Hz")
    n = int(duration_s * mean_rate_hz * 1.2) + 16
    dt = np.where(rng.random(n) < p, rng.uniform(knee, max_interval_s, n),
                  rng.uniform(min_interval_s, knee, n))
    t = np.concatenate([[0.0], np.cumsum(dt)])
    while t[-1] < duration_s:  # (rarely: the draw ran short)
        t = np.concatenate([t, t[-1] + np.cumsum(rng.uniform(min_interval_s, knee, n))])
    for start in rng.uniform(0.0, duration_s, rng.poisson(pauses_per_s * duration_s)):
        t[t > start] += pause_s
    return t[t < duration_s]


def irregular_picks(n: int, rate_hz: float, rng, **logger) -> np.ndarray:
    """
    Return the indices into ``n`` samples on a fine grid of ``rate_hz`` a logger would take.

    Each of :func:`irregular_stamps`'s times (``logger`` its keyword arguments) takes the
    sample nearest to it, so that a recording simulated at a fast rate gives readings taken at
    their own stamps, to within half a fine period. Shape (m,), increasing.
    """
    picks = np.unique(np.rint(irregular_stamps(n / rate_hz, rng, **logger) * rate_hz))
    return picks[picks < n].astype(np.int64)
