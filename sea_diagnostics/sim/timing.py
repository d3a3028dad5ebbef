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

__all__ = ["DRIFT_TOPICS", "StampTiming", "TimingParams", "timing_seed"]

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
