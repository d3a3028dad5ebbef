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

    Every joint must have the same stamps (one message per cycle for all joints).
    """
    from mcap_ros2.writer import Writer

    names = list(recording.joints)
    first = recording.joints[names[0]]
    for n in names[1:]:
        if not np.array_equal(recording.joints[n].t, first.t):
            raise ValueError(f"joint {n} has other stamps than {names[0]}")
    with open(path, "wb") as f:
        writer = Writer(f)
        schema = writer.register_msgdef(JOINT_STATE, JOINT_STATE_DEFINITION)
        for k, t in enumerate(first.t):
            ns = int(round(float(t) * 1e9))
            stamp = {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}
            for topic in MCAP_TOPICS:
                if not any(tp == topic and sig in first.signals for tp, _, sig in MCAP_FIELDS):
                    continue  # no signal of this topic recorded: no messages on it
                msg = {"header": {"stamp": stamp, "frame_id": ""}, "name": names,
                       "position": [], "velocity": [], "effort": []}
                for tp, fld, sig in MCAP_FIELDS:
                    if tp == topic and sig in first.signals:
                        msg[fld] = [float(recording.joints[n].signals[sig][k]) for n in names]
                writer.write_message(topic, schema, msg, log_time=ns, publish_time=ns)
        writer.finish()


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
    if data[1] not in (0, 1):  # encapsulation: 0x0000 CDR_BE, 0x0001 CDR_LE
        raise ValueError(f"unsupported CDR encapsulation {data[:2]!r}")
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
    for _ in range(3):
        off += -off % 4
        (n,) = struct.unpack_from(end + "I", body, off)
        off += 4
        if n:
            off += -off % 8
        arrays.append(np.frombuffer(body, dtype=end + "f8", count=n, offset=off))
        off += 8 * n
    return sec * 1_000_000_000 + nanosec, names, *arrays


def read_mcap(path) -> Recording:
    """Read the five input topics of an MCAP recording, joined per joint by header stamp.

    Raises
    ------
    RecordingError
        For a missing, truncated or corrupt file, a topic missing from it, or a topic whose
        messages are not JointState.
    """
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"{path}: no such file")
    per_signal = {}  # (joint, signal) -> {stamp_ns: value}
    joints = {}
    seen = set()
    try:
        with open(path, "rb") as f:
            for schema, channel, message in make_reader(f).iter_messages(
                    topics=list(MCAP_TOPICS)):
                topic = channel.topic
                if schema is None or schema.name != JOINT_STATE:
                    raise RecordingError(f"{path}: topic {topic} has type "
                                         f"{schema.name if schema else None}, expected "
                                         f"{JOINT_STATE}")
                seen.add(topic)
                ns, names, *fields = decode_joint_state(message.data)
                arrays = dict(zip(("position", "velocity", "effort"), fields))
                for tp, fld, sig in MCAP_FIELDS:
                    if tp != topic:
                        continue
                    arr = arrays[fld]
                    for k, name in enumerate(names):
                        if k < len(arr):
                            joints.setdefault(name, None)
                            per_signal.setdefault((name, sig), {})[ns] = float(arr[k])
    except RecordingError:
        raise
    except (McapError, EOFError, ValueError, KeyError, IndexError, struct.error,
            UnicodeDecodeError) as exc:
        raise RecordingError(f"{path}: not a readable MCAP file ({type(exc).__name__}: "
                             f"{exc})") from None
    missing = [t for t in MCAP_TOPICS if t not in seen]
    if missing:
        raise RecordingError(f"{path}: no messages on {', '.join(missing)}")
    rec = Recording()
    for name in joints:
        stamps = sorted(set().union(*(per_signal.get((name, s), {}) for s in SIGNALS)))
        t_ns = np.array(stamps, dtype=np.int64)
        signals = {}
        for s in SIGNALS:
            d = per_signal.get((name, s))
            if d is None:
                continue
            signals[s] = np.array([d.get(ns, math.nan) for ns in stamps])
        rec.joints[name] = JointRecord(t=t_ns * 1e-9, signals=signals)
    return rec


def read_recording(path) -> Recording:
    """Read an MCAP (``.mcap``) or CSV (``.csv``) recording."""
    suffix = Path(path).suffix.lower()
    if suffix == ".mcap":
        return read_mcap(path)
    if suffix == ".csv":
        return read_csv(path)
    raise RecordingError(f"{path}: unknown recording format {suffix!r}; use .mcap or .csv")
