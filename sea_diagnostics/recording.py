"""Recordings of SEA joints: MCAP (as ``ros2 bag record -s mcap`` writes them) and CSV.

MCAP: the five input topics of the contract (``/joint_states``, ``/motor_states``,
``/sea_torque``, ``/motor_current``, ``/motor_voltage``), ``sensor_msgs/msg/JointState`` in CDR,
read and written with ``mcap-ros2-support`` (no ROS installation needed). Samples are keyed by
header stamp; a stamp that one topic lacks gives NaN for that topic's signals.

CSV: one row per joint and sample, with a header row of the columns
``t,joint,theta_m,dtheta_m,theta_l,tau_sea,i_m,v_m``: ``t`` the stamp [s], then the readings in
SI units (rad, rad/s, rad, N·m, A, V); ``dtheta_m`` may be empty.

Every problem with a file raises :class:`RecordingError` naming the file and what is wrong.
"""
from __future__ import annotations

import csv
import math
import struct
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .signals import SIGNALS

CSV_COLUMNS = ("t", "joint") + SIGNALS

# topic, JointState field, signal (DESIGN section 5; absolute names as ros2 bag records them)
MCAP_FIELDS = (
    ("/joint_states", "position", "theta_l"),
    ("/motor_states", "position", "theta_m"),
    ("/motor_states", "velocity", "dtheta_m"),
    ("/sea_torque", "effort", "tau_sea"),
    ("/motor_current", "effort", "i_m"),
    ("/motor_voltage", "effort", "v_m"),
)
MCAP_TOPICS = tuple(dict.fromkeys(t for t, _, _ in MCAP_FIELDS))

JOINT_STATE = "sensor_msgs/msg/JointState"
JOINT_STATE_DEFINITION = """std_msgs/Header header
string[] name
float64[] position
float64[] velocity
float64[] effort
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""


class RecordingError(ValueError):
    """A recording that cannot be read: the message names the file and the problem."""


@dataclass
class JointRecord:
    """One joint's samples: stamps ``t`` [s], shape (n,), and signal -> readings, shape (n,)."""

    t: np.ndarray
    signals: dict = field(default_factory=dict)


@dataclass
class Recording:
    """Joint name -> :class:`JointRecord`, in the order the joints first appear."""

    joints: dict = field(default_factory=dict)


def write_csv(path, recording: Recording) -> None:
    """Write ``recording`` as CSV (columns :data:`CSV_COLUMNS`)."""
    with open(path, "w", newline="", encoding="utf-8") as f:
        out = csv.writer(f)
        out.writerow(CSV_COLUMNS)
        for name, rec in recording.joints.items():
            cols = [rec.signals.get(s) for s in SIGNALS]
            for k, t in enumerate(rec.t):
                out.writerow([repr(float(t)), name] + [
                    "" if c is None else repr(float(c[k])) for c in cols])


def read_csv(path) -> Recording:
    """Read a CSV recording.

    Raises
    ------
    RecordingError
        For a missing file, a wrong header, or a row that is not numbers.
    """
    path = Path(path)
    rows = {}
    try:
        with open(path, newline="", encoding="utf-8") as f:
            reader = csv.reader(f)
            header = next(reader, None)
            if header is None or tuple(header) != CSV_COLUMNS:
                raise RecordingError(f"{path}: the header must be {','.join(CSV_COLUMNS)}; "
                                     f"got {','.join(header or [])!r}")
            for line, row in enumerate(reader, start=2):
                if len(row) != len(CSV_COLUMNS):
                    raise RecordingError(f"{path}:{line}: {len(row)} columns, expected "
                                         f"{len(CSV_COLUMNS)}")
                try:
                    values = [float(v) if v != "" else math.nan for v in row[2:]]
                    t = float(row[0])
                except ValueError:
                    raise RecordingError(f"{path}:{line}: not a number in {row!r}") from None
                rows.setdefault(row[1], []).append([t] + values)
    except OSError as exc:
        raise RecordingError(f"{path}: cannot read: {exc.strerror}") from None
    if not rows:
        raise RecordingError(f"{path}: no samples")
    rec = Recording()
    for name, data in rows.items():
        a = np.array(data)
        signals = {s: a[:, 1 + k] for k, s in enumerate(SIGNALS)}
        if np.isnan(signals["dtheta_m"]).all():
            del signals["dtheta_m"]  # optional column left empty
        rec.joints[name] = JointRecord(t=a[:, 0], signals=signals)
    return rec


def write_mcap(path, recording: Recording) -> None:
    """Write ``recording`` as MCAP: one JointState per topic per stamp, for all joints.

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


def encode_joint_state(stamp_ns: int, names, fields: dict) -> bytes:
    """CDR (little endian) bytes of a ``sensor_msgs/msg/JointState`` with an empty frame_id.

    ``fields`` maps ``position``, ``velocity``, ``effort`` to sequences of floats; absent ones
    are empty.
    """
    body = bytearray(struct.pack("<iII", stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000,
                                 1) + b"\0")

    def align(n):
        body.extend(bytes(-len(body) % n))
    align(4)
    body += struct.pack("<I", len(names))
    for name in names:
        raw = name.encode("utf-8") + b"\0"
        align(4)
        body += struct.pack("<I", len(raw)) + raw
    for fld in JOINT_STATE_FIELDS:
        values = list(fields.get(fld, ()))
        align(4)
        body += struct.pack("<I", len(values))
        if values:
            align(8)
            body += struct.pack(f"<{len(values)}d", *values)
    return b"\0\1\0\0" + bytes(body)


def encode_joint_states(stamps_ns: np.ndarray, names, fields: dict) -> np.ndarray:
    """Many JointStates with the same names at once: shape (k, message bytes), uint8.

    ``fields`` maps field names to arrays of shape (k, len(names)).
    """
    k = stamps_ns.size
    if k == 0:
        return np.empty((0, 0), dtype=np.uint8)
    template = encode_joint_state(0, names, {f: v[0] for f, v in fields.items()})
    _, _, arrays, _ = joint_state_layout(template)
    out = np.tile(np.frombuffer(template, dtype=np.uint8), (k, 1))
    out[:, 4:8] = (stamps_ns // 1_000_000_000).astype("<i4")[:, None].view(np.uint8)
    out[:, 8:12] = (stamps_ns % 1_000_000_000).astype("<u4")[:, None].view(np.uint8)
    for fld, (off, n) in zip(JOINT_STATE_FIELDS, arrays):
        if fld in fields:
            out[:, off:off + 8 * n] = np.ascontiguousarray(fields[fld], dtype="<f8").view(
                np.uint8)
    return out


JOINT_STATE_FIELDS = ("position", "velocity", "effort")


def joint_state_layout(data: bytes) -> tuple:
    """Where the parts of a CDR-encoded ``sensor_msgs/msg/JointState`` are.

    Returns
    -------
    stamp_ns : int
    names : list of str
    arrays : list of (offset, count)
        Byte offset in ``data`` and length of ``position``, ``velocity``, ``effort``.
    little_endian : bool

    Raises
    ------
    ValueError, struct.error, UnicodeDecodeError
        For bytes that are not such a message.
    """
    if len(data) < 4 or data[0] != 0 or data[1] not in (0, 1):
        # encapsulation: 0x0000 CDR_BE, 0x0001 CDR_LE
        raise ValueError(f"unsupported CDR encapsulation {bytes(data[:2])!r}")
    end = "<" if data[1] == 1 else ">"
    body = memoryview(data)[4:]
    sec, nanosec, n = struct.unpack_from(end + "iII", body, 0)
    off = 12 + n  # frame_id bytes incl. its NUL
    off += -off % 4
    (count,) = struct.unpack_from(end + "I", body, off)
    off += 4
    names = []
    for _ in range(count):
        (n,) = struct.unpack_from(end + "I", body, off)
        names.append(bytes(body[off + 4:off + 3 + n]).decode("utf-8"))
        off += 4 + n
        off += -off % 4
    arrays = []
    for _ in JOINT_STATE_FIELDS:
        off += -off % 4
        (n,) = struct.unpack_from(end + "I", body, off)
        off += 4
        if n:
            off += -off % 8  # CDR aligns doubles to 8 from the body's start
        if off + 8 * n > len(body):
            raise ValueError("JointState message shorter than its arrays")
        arrays.append((4 + off, n))
        off += 8 * n
    return sec * 1_000_000_000 + nanosec, names, arrays, end == "<"


def decode_joint_state(data: bytes):
    """Decode a CDR-encoded ``sensor_msgs/msg/JointState`` without a generated type.

    A fixed-layout decoder: about 20x faster than a generic dynamic decoder, which matters for
    hours of 1 kHz data.

    Returns
    -------
    stamp_ns : int
    names : list of str
    position, velocity, effort : ndarray
    """
    stamp, names, arrays, little = joint_state_layout(data)
    dtype = "<f8" if little else ">f8"
    return (stamp, names, *(np.frombuffer(data, dtype=dtype, count=n, offset=off)
                            for off, n in arrays))


@dataclass
class MessageBlock:
    """JointState messages of one topic with the same names: stamps (k,), fields (k, names)."""

    topic: str
    stamps_ns: np.ndarray
    names: tuple
    fields: dict


def _streamed_blocks(f, path):
    """Every message through the ``mcap`` reader, one block each (any MCAP, slower)."""
    from mcap.reader import make_reader

    for schema, channel, message in make_reader(f).iter_messages(topics=list(MCAP_TOPICS)):
        _check_type(path, channel.topic, schema.name if schema else None)
        ns, names, *arrays = decode_joint_state(message.data)
        yield MessageBlock(channel.topic, np.array([ns], dtype=np.int64), tuple(names),
                           {k: a[None, :] for k, a in zip(JOINT_STATE_FIELDS, arrays)})


def _check_type(path, topic, type_name) -> None:
    if type_name != JOINT_STATE:
        raise RecordingError(f"{path}: topic {topic} has type {type_name}, expected "
                             f"{JOINT_STATE}")


def _sorted_unique(stamps: np.ndarray, columns: list) -> tuple:
    """Stamps increasing and unique (a repeated stamp: the last reading wins), with the
    matching entries of each of ``columns`` (arrays whose first axis is the stamp)."""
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
    """Read the five input topics of an MCAP recording, joined per joint by header stamp.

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

    from .mcap_chunks import indexed_blocks

    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"{path}: no such file")
    try:
        with open(path, "rb") as f:
            blocks = indexed_blocks(f, path, JOINT_STATE, MCAP_TOPICS, _check_type)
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


def read_recording(path) -> Recording:
    """Read an MCAP (``.mcap``) or CSV (``.csv``) recording."""
    suffix = Path(path).suffix.lower()
    if suffix == ".mcap":
        return read_mcap(path)
    if suffix == ".csv":
        return read_csv(path)
    raise RecordingError(f"{path}: unknown recording format {suffix!r}; use .mcap or .csv")
