"""
Joining one joint's readings from several topics by header stamp.

Each topic brings some of a joint's signals for a stamp (``motor_states`` brings ``theta_m`` and
perhaps ``dtheta_m``, ``sea_torque`` brings ``tau_sea``, ...). :class:`StampJoiner` collects them
into frames of one stamp, within a tolerance, and hands frames on in stamp order: a frame as soon
as it holds every signal the joint needs, together with any older frame still waiting (which will
never complete: its missing signals are reported as such). The number of waiting frames is
bounded, so memory stays flat whatever inputs go missing.

Topics stamped by different clocks drift apart (a torque-sensor board that stamps with its own
clock, 50 ppm off: half a millisecond in 10 s). The joiner therefore tracks, for each source
(topic), how far its stamps are from the frames of the *reference* source, the first one heard
from, and matches the source's stamps after taking that offset off. The offset starts at 0 (a
source's first stamps must be within the tolerance of the reference's) and follows with the
average of the matches, then an exponential average over :data:`OFFSET_MEMORY` matches, which
follows a drift of 200 ppm (2e-4 s per second) at 500 Hz with a lag of 8 µs: far inside the
tolerance, which must stay below the closest two cycles' stamps come (a tenth of a period for
jitter of +-45 %). Frames carry the reference's stamps.

Readings that cannot be placed are refused with a reason, never silently:

- ``zero_stamp``: a stamp of 0 (a driver that does not stamp its messages);
- ``repeated_stamp``: a signal already received for that stamp;
- ``late``: older than the last frame handed on (within ``restart_jump_s``);
- ``stamp_backwards``: more than ``restart_jump_s`` older than the last frame handed on, as when
  a simulator or a driver restarts; the joiner starts afresh and the caller should too.
"""
from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["Frame", "JoinResult", "OFFSET_MEMORY", "StampJoiner"]

OFFSET_MEMORY = 20
"""Matches over which a source's stamp offset is averaged."""


@dataclass
class Frame:
    """The readings of one joint at one stamp [s]; ``values`` maps signal name to float."""

    stamp_s: float
    values: dict = field(default_factory=dict)
    source: object = None  # the source whose reading opened the frame


@dataclass
class JoinResult:
    """What one call of :meth:`StampJoiner.add` produced."""

    frames: list = field(default_factory=list)
    refused: str | None = None
    repeated: tuple = ()


class StampJoiner:
    """
    Joins readings of one joint by stamp.

    Parameters
    ----------
    signals : tuple of str
        The signals a frame needs to be complete.
    tolerance_s : float
        Readings whose stamps differ by at most this much belong to one frame [s].
    max_pending : int
        Frames waiting for their other signals at most; the oldest is handed on beyond that.
    restart_jump_s : float
        A stamp this much older than the last frame handed on is a restart [s].

    """

    def __init__(self, signals, tolerance_s: float, max_pending: int,
                 restart_jump_s: float = 1.0):
        self.signals = frozenset(signals)
        self.tolerance_s = float(tolerance_s)
        self.max_pending = int(max_pending)
        self.restart_jump_s = float(restart_jump_s)
        self._pending: list[Frame] = []  # sorted by stamp
        self.last_stamp_s: float | None = None
        self._offsets: dict = {}  # source -> (offset [s], matches)
        self._reference = None

    @property
    def pending(self) -> int:
        """Return the number of frames waiting for signals."""
        return len(self._pending)

    def restart(self) -> None:
        """
        Forget waiting frames and the last stamp.

        The sources' offsets and the reference stay: they describe the clocks, which a
        publisher's restart (or one stale message) does not change, and a source whose offset
        has grown beyond the tolerance could not be matched again from 0.
        """
        self._pending.clear()
        self.last_stamp_s = None

    def offset_s(self, source) -> float:
        """Return how far ``source``'s stamps are tracked from the reference's [s]."""
        return self._offsets.get(source, (0.0, 0))[0]

    def add(self, stamp_s: float, readings: dict, source=None) -> JoinResult:
        """
        Add the readings of one message for this joint.

        Parameters
        ----------
        stamp_s : float
            Header stamp [s].
        readings : dict
            Signal name -> value.
        source : hashable, optional
            Where the readings come from (the topic), for the offset between sources' clocks.

        Returns
        -------
        JoinResult
            The frames handed on (oldest first), or why the readings were refused.

        """
        if stamp_s <= 0.0:
            return JoinResult(refused="zero_stamp")
        if self._reference is None:
            self._reference = source
        stamp_s -= self.offset_s(source)
        tol = self.tolerance_s
        last = self.last_stamp_s
        if last is not None and stamp_s <= last + tol:
            if stamp_s < last - self.restart_jump_s:
                self.restart()
                return JoinResult(refused="stamp_backwards")
            return JoinResult(refused="repeated_stamp" if stamp_s >= last - tol else "late")
        frame = self._find(stamp_s)
        if frame is None:
            frame = Frame(stamp_s, source=source)
            self._insert(frame)
        elif source != self._reference and frame.source == self._reference:
            self._track(source, stamp_s - frame.stamp_s)
        elif source == self._reference and frame.source != self._reference:
            # The reference's stamp is the frame's; the source that opened it learns from it.
            self._track(frame.source, frame.stamp_s - stamp_s)
            frame.stamp_s, frame.source = stamp_s, source
        repeated = tuple(k for k in readings if k in frame.values)
        for k, v in readings.items():
            frame.values.setdefault(k, v)
        result = JoinResult(repeated=repeated)
        if self.signals <= frame.values.keys():
            idx = self._pending.index(frame)
            result.frames = self._pending[:idx + 1]
            del self._pending[:idx + 1]
            self.last_stamp_s = frame.stamp_s
        while len(self._pending) > self.max_pending:
            oldest = self._pending.pop(0)
            result.frames.append(oldest)
            self.last_stamp_s = oldest.stamp_s
        return result

    def _track(self, source, error_s: float) -> None:
        """Move ``source``'s offset towards a match ``error_s`` [s] away from the reference."""
        offset, matches = self._offsets.get(source, (0.0, 0))
        matches += 1
        self._offsets[source] = (offset + error_s / min(matches, OFFSET_MEMORY), matches)

    def _find(self, stamp_s: float) -> Frame | None:
        # Newest first: readings nearly always belong to one of the latest frames.
        for frame in reversed(self._pending):
            if abs(frame.stamp_s - stamp_s) <= self.tolerance_s:
                return frame
        return None

    def _insert(self, frame: Frame) -> None:
        k = len(self._pending)
        while k > 0 and self._pending[k - 1].stamp_s > frame.stamp_s:
            k -= 1
        self._pending.insert(k, frame)
