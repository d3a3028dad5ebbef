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
- ``bad_stamp``: a stamp that is not a finite number (a recording's empty cell);
- ``repeated_stamp``: a signal already received for that stamp;
- ``late``: older than the last frame handed on (within ``restart_jump_s``);
- ``stamp_backwards``: more than ``restart_jump_s`` older than the last frame handed on, as when
  a simulator or a driver restarts; the joiner starts afresh and the caller should too.
"""
from __future__ import annotations

import math

__all__ = ["Frame", "JoinResult", "OFFSET_MEMORY", "StampJoiner"]

OFFSET_MEMORY = 20
"""Matches over which a source's stamp offset is averaged."""


class Frame:
    """The readings of one joint at one stamp [s]; ``values`` maps signal name to float."""

    __slots__ = ("stamp_s", "values", "source")

    def __init__(self, stamp_s: float, values: dict | None = None, source=None):
        self.stamp_s = stamp_s
        self.values = {} if values is None else values
        self.source = source  # the source whose reading opened the frame

    def __repr__(self) -> str:
        return f"Frame({self.stamp_s!r}, {self.values!r}, source={self.source!r})"


class JoinResult:
    """What one call of :meth:`StampJoiner.add` produced."""

    __slots__ = ("frames", "refused", "repeated")

    def __init__(self, frames: list | None = None, refused: str | None = None,
                 repeated: tuple = ()):
        self.frames = [] if frames is None else frames
        self.refused = refused
        self.repeated = repeated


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
        self._needed = len(self.signals)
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

    def copy(self, values=dict) -> "StampJoiner":
        """
        Return a joiner in this one's state, each waiting frame's values mapped by ``values``.

        ``values`` takes a frame's ``values`` and returns the copy's (a new dict).
        """
        other = StampJoiner(self.signals, self.tolerance_s, self.max_pending,
                            self.restart_jump_s)
        other._pending = [Frame(f.stamp_s, values(f.values), f.source) for f in self._pending]
        other.last_stamp_s = self.last_stamp_s
        other._offsets = dict(self._offsets)
        other._reference = self._reference
        return other

    def same_state(self, other: "StampJoiner") -> bool:
        """
        Say whether ``other`` is in step with this one: it decides readings as this one does.

        The same signals, tolerances, last stamp, reference, sources, and waiting frames of
        the same stamps, sources and signals (their values aside); each source's offset within
        a thousandth of the tolerance of this one's. Offsets describe the topics' clocks, so a
        joiner that missed one message of a source (and so one step of its average) follows
        the same clock, a few nanoseconds apart.
        """
        tiny = 1e-3 * self.tolerance_s
        return (self.signals == other.signals and self.tolerance_s == other.tolerance_s
                and self.max_pending == other.max_pending
                and self.restart_jump_s == other.restart_jump_s
                and self.last_stamp_s == other.last_stamp_s
                and self._reference == other._reference
                and self._offsets.keys() == other._offsets.keys()
                and all(abs(a[0] - other._offsets[k][0]) <= tiny
                        for k, a in self._offsets.items())
                and len(self._pending) == len(other._pending)
                and all(a.stamp_s == b.stamp_s and a.source == b.source
                        and a.values.keys() == b.values.keys()
                        for a, b in zip(self._pending, other._pending)))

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
        if not math.isfinite(stamp_s):
            return JoinResult(refused="bad_stamp")
        if stamp_s <= 0.0:
            return JoinResult(refused="zero_stamp")
        if self._reference is None:
            self._reference = source
        offset = self._offsets.get(source)
        if offset is not None:
            stamp_s -= offset[0]
        tol = self.tolerance_s
        last = self.last_stamp_s
        if last is not None and stamp_s <= last + tol:
            if stamp_s < last - self.restart_jump_s:
                self.restart()
                return JoinResult(refused="stamp_backwards")
            return JoinResult(refused="repeated_stamp" if stamp_s >= last - tol else "late")
        pending = self._pending
        # Newest first: readings nearly always belong to the latest frame.
        frame = pending[-1] if pending and abs(pending[-1].stamp_s - stamp_s) <= tol \
            else self._find(stamp_s)
        repeated = ()
        if frame is None:
            frame = Frame(stamp_s, dict(readings), source)
            self._insert(frame)
        else:
            if source != self._reference and frame.source == self._reference:
                self._track(source, stamp_s - frame.stamp_s)
            elif source == self._reference and frame.source != self._reference:
                # The reference's stamp is the frame's; the source that opened it learns.
                self._track(frame.source, frame.stamp_s - stamp_s)
                frame.stamp_s, frame.source = stamp_s, source
            values = frame.values
            if values.keys().isdisjoint(readings):  # (the usual case)
                values.update(readings)
            else:
                repeated = tuple(k for k in readings if k in values)
                for k, v in readings.items():
                    values.setdefault(k, v)
        result = JoinResult(repeated=repeated)
        values = frame.values
        if len(values) >= self._needed and self.signals <= values.keys():
            if frame is pending[-1]:
                result.frames, self._pending = pending, []
            else:
                idx = pending.index(frame)
                result.frames = pending[:idx + 1]
                del pending[:idx + 1]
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
        for frame in reversed(self._pending):
            if abs(frame.stamp_s - stamp_s) <= self.tolerance_s:
                return frame
        return None

    def _insert(self, frame: Frame) -> None:
        k = len(self._pending)
        while k > 0 and self._pending[k - 1].stamp_s > frame.stamp_s:
            k -= 1
        self._pending.insert(k, frame)
