"""
MCAP recordings, as ``ros2 bag record -s mcap`` writes them, read and written without ROS.

The five input topics of the contract (``/joint_states``, ``/motor_states``, ``/sea_torque``,
``/motor_current``, ``/motor_voltage``) hold ``sensor_msgs/msg/JointState`` in CDR. Samples are
keyed by header stamp; a stamp that one topic lacks gives NaN for that topic's signals.
An indexed file is read chunk by chunk in bulk (:mod:`.mcap_chunks`); any other through the
``mcap`` reader, message by message.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..core.signals import SIGNALS
from .cdr import JOINT_STATE, JOINT_STATE_DEFINITION, decode_joint_state, encode_joint_states
from .mcap_chunks import MessageBlock, check_type, indexed_blocks
from .recording import (BLOCK_SAMPLES, JointRecord, Recording, RecordingDamage,
                        RecordingError, concatenate)
from .topics import JOINT_STATE_FIELDS, SIGNAL_TOPICS, TOPICS, recorded_name

__all__ = ["FILE_ORDER_S", "HOLD_STAMPS", "MCAP_FIELDS", "MCAP_TOPICS", "REORDER_S", "iter_mcap",
           "read_mcap", "write_mcap", "write_mcap_blocks"]

MCAP_FIELDS = tuple((recorded_name(topic), fld, sig)
                    for sig, (topic, fld) in SIGNAL_TOPICS.items())
"""(recorded topic, JointState field, signal) of every signal."""
MCAP_TOPICS = tuple(recorded_name(t) for t in TOPICS)


def write_mcap(path, recording: Recording) -> None:
    """
    Write ``recording`` as MCAP: one JointState per topic per stamp, for all joints.

    Every joint must have the same stamps (one message per cycle for all joints). The file is
    what ``ros2 bag record -s mcap`` writes: profile ``ros2``, schema ``ros2msg``, CDR messages,
    zstd chunks with message indexes and a summary.
    """
    write_mcap_blocks(path, [recording])


def write_mcap_blocks(path, blocks) -> None:
    """
    Write a recording given block by block as MCAP (:func:`write_mcap`), in bounded memory.

    Parameters
    ----------
    path : path-like
        The file to write.
    blocks : iterable of Recording
        Consecutive blocks, each with the joints of the first and, within a block, the same
        stamps for all of them; the first block's signals decide the topics written.

    Raises
    ------
    ValueError
        For a block whose joints differ from the first's, or have other stamps than each
        other.

    """
    from mcap.writer import CompressionType, Writer

    with open(path, "wb") as f:
        writer = Writer(f, compression=CompressionType.ZSTD)
        writer.start(profile="ros2", library="sea_diagnostics")
        schema = writer.register_schema(JOINT_STATE, "ros2msg",
                                        JOINT_STATE_DEFINITION.encode("utf-8"))
        names = channels = None
        sequence = 0
        for recording in blocks:
            if names is None:
                names = list(recording.joints)
                if not names:
                    raise ValueError("a recording to write as MCAP needs at least one joint")
                first = recording.joints[names[0]]
                # a topic none of whose signals is recorded gets no messages
                channels = {t: writer.register_channel(t, "cdr", schema) for t in MCAP_TOPICS
                            if any(tp == t and sig in first.signals
                                   for tp, fld, sig in MCAP_FIELDS)}
            elif list(recording.joints) != names:
                raise ValueError(f"a block has joints {', '.join(recording.joints)}, the first "
                                 f"{', '.join(names)}")
            first = recording.joints[names[0]]
            for n in names[1:]:
                if not np.array_equal(recording.joints[n].t, first.t):
                    raise ValueError(f"joint {n} has other stamps than {names[0]}")
            stamps = np.rint(np.asarray(first.t, dtype=float) * 1e9).astype(np.int64)
            payloads = {}
            for topic in channels:
                payloads[topic] = encode_joint_states(stamps, names, {
                    fld: np.column_stack([recording.joints[n].signals[sig] for n in names])
                    for tp, fld, sig in MCAP_FIELDS if tp == topic and sig in first.signals})
            for k, ns in enumerate(stamps.tolist()):
                for topic, data in payloads.items():
                    writer.add_message(channels[topic], ns, data[k].tobytes(), ns, sequence + k)
            sequence += stamps.size
        writer.finish()


def _streamed_blocks(f, path, batch: int = 1 << 14):
    """
    Every message through the ``mcap`` reader (any MCAP, slower), ``batch`` at a time.

    Yields ``(blocks, None)``: a block per message, and no knowledge of the topics to come.
    """
    from mcap.reader import NonSeekingReader

    blocks = []
    # in the file's order, from its start: a truncated file has no summary to seek by, and
    # log-time order would read the whole file before the first message
    messages = NonSeekingReader(f).iter_messages(topics=list(MCAP_TOPICS), log_time_order=False)
    try:
        for schema, channel, message in messages:
            check_type(path, channel.topic, schema.name if schema else None)
            ns, names, *arrays = decode_joint_state(message.data)
            blocks.append(MessageBlock(
                channel.topic, np.array([ns], dtype=np.int64), tuple(names),
                {k: a[None, :] for k, a in zip(JOINT_STATE_FIELDS, arrays)}))
            if len(blocks) == batch:
                yield _stacked(blocks), None
                blocks = []
    except RecordingError:
        raise
    except Exception:
        yield _stacked(blocks), None  # the messages before the damage, then the damage
        raise
    yield _stacked(blocks), None


def _stacked(blocks) -> list:
    """Join single-message blocks into one per topic, names and array sizes, in order."""
    groups = {}
    for b in blocks:
        sizes = tuple(b.fields[k].shape[1] for k in JOINT_STATE_FIELDS)
        groups.setdefault((b.topic, b.names, sizes), []).append(b)
    return [MessageBlock(topic, np.concatenate([b.stamps_ns for b in group]), names,
                         {k: np.concatenate([b.fields[k] for b in group])
                          for k in JOINT_STATE_FIELDS})
            for (topic, names, _), group in groups.items()]


def _sorted_unique(stamps: np.ndarray, columns: list) -> tuple:
    """
    Make the stamps increasing and unique, with the matching entries of each of ``columns``.

    Of a repeated stamp, the last reading wins. ``columns`` are arrays whose first axis is
    the stamp.
    """
    if (stamps[1:] > stamps[:-1]).all():  # as recorded, they nearly always are
        return stamps, columns
    order = np.argsort(stamps, kind="stable")
    ordered = stamps[order]
    last = np.concatenate([ordered[1:] != ordered[:-1], [True]])
    return ordered[last], [c[order[last]] for c in columns]


def _join_blocks(blocks) -> Recording:
    """Join message blocks per joint by header stamp; a stamp a topic lacks gives NaN."""
    groups = {}  # (topic, names, array sizes) -> blocks, in file order
    for blk in blocks:
        sizes = tuple(blk.fields[f].shape[1] for f in JOINT_STATE_FIELDS)
        groups.setdefault((blk.topic, blk.names, sizes), []).append(blk)
    parts = {}  # (joint, signal) -> list of (stamps, values)
    joints = {}
    for (topic, names, _), group in groups.items():
        fields = [(fld, sig) for tp, fld, sig in MCAP_FIELDS if tp == topic]
        stamps, columns = _sorted_unique(
            np.concatenate([b.stamps_ns for b in group]),
            [np.concatenate([b.fields[fld] for b in group]) for fld, _ in fields])
        for (fld, sig), values in zip(fields, columns):
            for k, name in enumerate(names[:values.shape[1]]):
                joints.setdefault(name, None)
                parts.setdefault((name, sig), []).append(
                    (stamps, np.ascontiguousarray(values[:, k])))
    rec = Recording()
    for name in joints:
        per_signal = {}
        for s in SIGNALS:
            got = parts.get((name, s))
            if got is None:
                continue
            if len(got) == 1:
                per_signal[s] = got[0]
            else:  # the joint in several name lists: join them
                stamps, (values,) = _sorted_unique(np.concatenate([p[0] for p in got]),
                                                   [np.concatenate([p[1] for p in got])])
                per_signal[s] = (stamps, values)
        union = None
        for stamps, _ in per_signal.values():
            if union is None:
                union = stamps
            elif stamps is not union and not np.array_equal(stamps, union):
                union = np.union1d(union, stamps)
        signals = {}
        for s, (stamps, values) in per_signal.items():
            if stamps.size == union.size:  # a subset of the same size: the same stamps
                signals[s] = values
            else:
                out = np.full(union.size, math.nan)
                out[np.searchsorted(union, stamps)] = values
                signals[s] = out
        rec.joints[name] = JointRecord(t=union * 1e-9, signals=signals)
    return rec


REORDER_S = 1.0
"""How far back a topic's header stamps may go in the file's order [s], read block by block."""
FILE_ORDER_S = 60.0
"""How far back in log time [s] a chunk may begin for the file's order to stand."""
HOLD_STAMPS = 1 << 16
"""The most stamps of one topic held back for a topic that lags, or is missing."""


class _Joiner:
    """
    Message blocks in, joined blocks of samples out, once no message can come before them.

    A stamp is handed out when every topic with messages still to come has passed it by
    ``reorder_ns``, or when holding it back would hold more than ``hold`` stamps of a topic.
    A message stamped before what has been handed out comes too late to be joined, and is
    counted.
    """

    def __init__(self, reorder_ns: float, hold: float):
        self.reorder_ns, self.hold = reorder_ns, hold
        self.pending = []
        self.held = {}  # topic -> stamps pending
        self.latest = {}  # topic -> its largest stamp [ns]
        self.cut = -math.inf  # stamps up to it have been handed out [ns]
        self.late = self.messages = 0
        self.topics = set()

    def add(self, blocks) -> None:
        for b in blocks:
            self.topics.add(b.topic)
            self.messages += b.stamps_ns.size
            if b.stamps_ns.min() <= self.cut:
                keep = b.stamps_ns > self.cut
                self.late += int(b.stamps_ns.size - np.count_nonzero(keep))
                if not keep.any():
                    continue
                b = _part(b, keep)
            self.latest[b.topic] = max(self.latest.get(b.topic, -math.inf),
                                       int(b.stamps_ns.max()))
            self.held[b.topic] = self.held.get(b.topic, 0) + b.stamps_ns.size
            self.pending.append(b)

    def ready(self, later, least: int) -> float:
        """Return the stamp up to which to hand out, if that is at least ``least`` stamps."""
        if not self.pending:
            return math.nan
        cut = min((self.latest.get(t, -math.inf) for t in (MCAP_TOPICS if later is None
                                                           else later)), default=math.inf)
        cut = max(cut - self.reorder_ns, self.cut)
        most = max(self.held, key=self.held.get)
        if self.held[most] > self.hold:
            # a topic lags or is missing: hand out the oldest of the topic held most, so that
            # `hold` stamps stay (by count, so that a stamp far ahead moves nothing)
            stamps = np.concatenate([b.stamps_ns for b in self.pending if b.topic == most])
            k = int(stamps.size - self.hold) - 1
            cut = max(cut, float(np.partition(stamps, k)[k]))
        if cut == self.cut:
            return math.nan
        counts = {}
        for b in self.pending:
            counts[b.topic] = counts.get(b.topic, 0) + int(np.count_nonzero(b.stamps_ns <= cut))
        return cut if max(counts.values()) >= least else math.nan

    def take(self, cut: float) -> Recording:
        """Hand out the stamps up to ``cut`` [ns], joined."""
        out, keep = [], []
        for b in self.pending:
            now = b.stamps_ns <= cut
            if now.all():
                out.append(b)
            elif now.any():
                out.append(_part(b, now))
                keep.append(_part(b, ~now))
            else:
                keep.append(b)
        self.pending, self.cut = keep, max(self.cut, cut)
        self.held = {}
        for b in keep:
            self.held[b.topic] = self.held.get(b.topic, 0) + b.stamps_ns.size
        return _join_blocks(out)


def _part(b: MessageBlock, mask: np.ndarray) -> MessageBlock:
    return MessageBlock(b.topic, b.stamps_ns[mask], b.names,
                        {k: v[mask] for k, v in b.fields.items()})


def iter_mcap(path, block_samples: int = BLOCK_SAMPLES, reorder_s: float | None = REORDER_S,
              notes=None):
    """
    Read the five input topics of an MCAP recording block by block, joined by header stamp.

    An indexed file (a summary with chunk and message indexes, as ``ros2 bag record`` and
    ``mcap`` write them) is read chunk by chunk with :mod:`.mcap_chunks`, which decodes the
    messages of a chunk in bulk; any other is read message by message with ``mcap``.

    Parameters
    ----------
    path : path-like
        The ``.mcap`` file.
    block_samples : int
        Stamps per block, about: a block is handed out once it holds that many of a topic.
    reorder_s : float or None
        How far back a topic's stamps may go in the file's order [s]: a stamp is joined once
        every topic still to come has passed it by this much (:data:`REORDER_S`), or once a
        topic that lags or is missing holds back :data:`HOLD_STAMPS` of another. A message
        stamped earlier than what was handed out is left out (``notes`` tells how many).
        None: the whole file in one block, every message joined.
    notes : list, optional
        Receives a line if messages were left out.

    Yields
    ------
    Recording
        Each joint's samples of the block, stamps increasing and unique (of a stamp repeated
        within the reorder window the last message wins; a repeat that comes later is left
        out).

    Raises
    ------
    RecordingDamage
        For a file that breaks off or is corrupt after the first messages: the blocks before
        the damage have been handed out, and it says how far the file was read.
    RecordingError
        For a missing file, one corrupt from its start, a topic missing from it, or a topic
        whose messages are not JointState.

    """
    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"{path}: no such file")
    whole = reorder_s is None
    joiner = _Joiner(0.0 if whole else reorder_s * 1e9, math.inf if whole else HOLD_STAMPS)
    damage = None
    with open(path, "rb") as f:
        batches = None
        while True:
            try:  # only the file's reading: what goes wrong in it is the file's damage
                if batches is None:
                    batches = indexed_blocks(f, path, MCAP_TOPICS,
                                             math.inf if whole else FILE_ORDER_S * 1e9)
                    if batches is None:
                        f.seek(0)
                        batches = _streamed_blocks(f, path)
                blocks, later = next(batches, (None, None))
            except (RecordingError, MemoryError):
                raise
            except Exception as exc:  # mcap's, zstandard's, lz4's, numpy's, struct's errors
                damage = f"{type(exc).__name__}: {exc}", f.tell()
                break
            if blocks is None:
                break
            joiner.add(blocks)
            cut = math.nan if whole else joiner.ready(later, block_samples)
            if not math.isnan(cut):
                yield joiner.take(cut)
    if joiner.late and notes is not None:
        notes.append(f"{path}: {joiner.late} messages came after stamps later than theirs had "
                     f"been joined (more than {reorder_s:g} s out of order, or behind a topic "
                     f"that held the others back), and were left out")
    if damage is not None:
        what, at = damage
        if not joiner.messages:
            raise RecordingError(f"{path}: not a readable MCAP file ({what})")
        # what was read before the damage, but for stamps a topic had not reached yet (their
        # messages on it were in what could not be read)
        top = max(min(joiner.latest.values()), joiner.cut)
        if joiner.pending:
            block = joiner.take(top)
            if block.joints:
                yield block
        size = path.stat().st_size
        where = f"truncated: the file ends at byte {size} inside a record" if at >= size \
            else f"not a readable MCAP file past byte {at} of {size}"
        unseen = [t for t in MCAP_TOPICS if t not in joiner.topics]
        raise RecordingDamage(
            f"{path}: {where} ({what}); read {joiner.messages} messages before it, stamps up "
            f"to {top * 1e-9:.3f} s on every topic"
            + (f" (none yet on {', '.join(unseen)})" if unseen else ""))
    missing = [t for t in MCAP_TOPICS if t not in joiner.topics]
    if missing:
        raise RecordingError(f"{path}: no messages on {', '.join(missing)}")
    if joiner.pending:
        yield joiner.take(math.inf)


def read_mcap(path) -> Recording:
    """
    Read the five input topics of an MCAP recording whole, joined per joint by header stamp.

    :func:`iter_mcap` with every message joined, in one block.

    Raises
    ------
    RecordingError
        For a missing, truncated or corrupt file, a topic missing from it, or a topic whose
        messages are not JointState.

    """
    return concatenate(iter_mcap(path, reorder_s=None))
