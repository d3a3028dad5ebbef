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
import struct
from pathlib import Path

import numpy as np

from ..core.signals import SIGNALS
from .cdr import JOINT_STATE, JOINT_STATE_DEFINITION, decode_joint_state, encode_joint_states
from .mcap_chunks import MessageBlock, check_type, indexed_blocks
from .recording import JointRecord, Recording, RecordingError
from .topics import JOINT_STATE_FIELDS, SIGNAL_TOPICS, TOPICS, recorded_name

__all__ = ["MCAP_FIELDS", "MCAP_TOPICS", "read_mcap", "write_mcap"]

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
    from mcap.writer import CompressionType, Writer

    names = list(recording.joints)
    first = recording.joints[names[0]]
    for n in names[1:]:
        if not np.array_equal(recording.joints[n].t, first.t):
            raise ValueError(f"joint {n} has other stamps than {names[0]}")
    stamps = np.rint(np.asarray(first.t, dtype=float) * 1e9).astype(np.int64)
    payloads = {}
    for topic in MCAP_TOPICS:
        fields = {fld: np.column_stack([recording.joints[n].signals[sig] for n in names])
                  for tp, fld, sig in MCAP_FIELDS if tp == topic and sig in first.signals}
        if fields:  # no signal of this topic recorded: no messages on it
            payloads[topic] = encode_joint_states(stamps, names, fields)
    with open(path, "wb") as f:
        writer = Writer(f, compression=CompressionType.ZSTD)
        writer.start(profile="ros2", library="sea_diagnostics")
        schema = writer.register_schema(JOINT_STATE, "ros2msg",
                                        JOINT_STATE_DEFINITION.encode("utf-8"))
        channels = {t: writer.register_channel(t, "cdr", schema) for t in payloads}
        times = stamps.tolist()
        for k, ns in enumerate(times):
            for topic, data in payloads.items():
                writer.add_message(channels[topic], ns, data[k].tobytes(), ns, k)
        writer.finish()


def _streamed_blocks(f, path):
    """Every message through the ``mcap`` reader, one block each (any MCAP, slower)."""
    from mcap.reader import make_reader

    for schema, channel, message in make_reader(f).iter_messages(topics=list(MCAP_TOPICS)):
        check_type(path, channel.topic, schema.name if schema else None)
        ns, names, *arrays = decode_joint_state(message.data)
        yield MessageBlock(channel.topic, np.array([ns], dtype=np.int64), tuple(names),
                           {k: a[None, :] for k, a in zip(JOINT_STATE_FIELDS, arrays)})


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


def _join_blocks(blocks, path) -> Recording:
    """Join message blocks per joint by header stamp; a stamp a topic lacks gives NaN."""
    groups = {}  # (topic, names, array sizes) -> blocks, in file order
    for blk in blocks:
        sizes = tuple(blk.fields[f].shape[1] for f in JOINT_STATE_FIELDS)
        groups.setdefault((blk.topic, blk.names, sizes), []).append(blk)
    parts = {}  # (joint, signal) -> list of (stamps, values)
    joints = {}
    seen = set()
    for (topic, names, _), group in groups.items():
        seen.add(topic)
        fields = [(fld, sig) for tp, fld, sig in MCAP_FIELDS if tp == topic]
        stamps, columns = _sorted_unique(
            np.concatenate([b.stamps_ns for b in group]),
            [np.concatenate([b.fields[fld] for b in group]) for fld, _ in fields])
        for (fld, sig), values in zip(fields, columns):
            for k, name in enumerate(names[:values.shape[1]]):
                joints.setdefault(name, None)
                parts.setdefault((name, sig), []).append(
                    (stamps, np.ascontiguousarray(values[:, k])))
    missing = [t for t in MCAP_TOPICS if t not in seen]
    if missing:
        raise RecordingError(f"{path}: no messages on {', '.join(missing)}")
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


def read_mcap(path) -> Recording:
    """
    Read the five input topics of an MCAP recording, joined per joint by header stamp.

    An indexed file (a summary with chunk and message indexes, as ``ros2 bag record`` and
    ``mcap`` write them) is read chunk by chunk with :mod:`.mcap_chunks`, which decodes the
    messages of a chunk in bulk; any other is read message by message with ``mcap``.

    Raises
    ------
    RecordingError
        For a missing, truncated or corrupt file, a topic missing from it, or a topic whose
        messages are not JointState.

    """
    from mcap.exceptions import McapError

    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"{path}: no such file")
    try:
        with open(path, "rb") as f:
            blocks = indexed_blocks(f, path, MCAP_TOPICS)
            if blocks is None:
                f.seek(0)
                blocks = list(_streamed_blocks(f, path))
        return _join_blocks(blocks, path)
    except RecordingError:
        raise
    except (McapError, EOFError, ValueError, KeyError, IndexError, struct.error,
            UnicodeDecodeError) as exc:
        raise RecordingError(f"{path}: not a readable MCAP file ({type(exc).__name__}: "
                             f"{exc})") from None
