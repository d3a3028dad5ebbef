"""
A fixed-layout CDR codec for ``sensor_msgs/msg/JointState``, single messages and in bulk.

The generic dynamic decoder of ``mcap-ros2-support`` takes about 20x longer per message, which
matters for hours of 1 kHz data. Tested against it on alignment cases.
"""
from __future__ import annotations

import struct

import numpy as np

from .topics import JOINT_STATE_FIELDS

__all__ = ["JOINT_STATE", "JOINT_STATE_DEFINITION", "JointStateReader", "OversizedMessage",
           "decode_joint_state", "encode_joint_state", "encode_joint_states",
           "joint_state_layout"]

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
"""The message definition as ``ros2 bag`` stores it in an MCAP schema (``ros2msg``)."""


def encode_joint_state(stamp_ns: int, names, fields: dict) -> bytes:
    """
    CDR (little endian) bytes of a ``sensor_msgs/msg/JointState`` with an empty frame_id.

    ``fields`` maps ``position``, ``velocity``, ``effort`` to sequences of floats; absent ones
    are empty.

    Examples
    --------
    >>> data = encode_joint_state(1_500_000_000, ["j1"], {"position": [0.25]})
    >>> stamp, names, position, velocity, effort = decode_joint_state(data)
    >>> stamp, names, position.tolist(), velocity.size
    (1500000000, ['j1'], [0.25], 0)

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
    """
    Many JointStates with the same names at once: shape (k, message bytes), uint8.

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


def _header(data: bytes) -> tuple:
    """
    Check the encapsulation and read the stamp.

    Returns the byte order (``<`` or ``>``), the body (a memoryview after the 4-byte
    encapsulation, from whose start CDR aligns), ``sec``, ``nanosec`` and the body offset of
    the name count.
    """
    if len(data) < 4 or data[0] != 0 or data[1] not in (0, 1):
        # encapsulation: 0x0000 CDR_BE, 0x0001 CDR_LE
        raise ValueError(f"unsupported CDR encapsulation {bytes(data[:2])!r}")
    end = "<" if data[1] == 1 else ">"
    body = memoryview(data)[4:]
    sec, nanosec, n = struct.unpack_from(end + "iII", body, 0)
    start = 12 + n  # after frame_id and its NUL
    return end, body, sec, nanosec, start + -start % 4


def _names(body, end: str, start: int, count: int) -> tuple:
    """
    Parse the ``count`` strings after the count at ``start``.

    Returns the names, the offset after them, and the (offset from ``start``, length) of the
    padding after each.
    """
    names, off, padding = [], start + 4, []
    for _ in range(count):
        (n,) = struct.unpack_from(end + "I", body, off)
        names.append(bytes(body[off + 4:off + 3 + n]).decode("utf-8"))
        off += 4 + n
        padding.append((off - start, -off % 4))
        off += -off % 4
    if off > len(body):
        raise ValueError("JointState message shorter than its names")
    return names, off, padding


def _array(body, end: str, off: int) -> tuple:
    """Return the body offset and length of the float64[] at ``off``, and the offset after."""
    off += -off % 4
    (n,) = struct.unpack_from(end + "I", body, off)
    off += 4
    if n:
        off += -off % 8  # CDR aligns doubles to 8 from the body's start
    if off + 8 * n > len(body):
        raise ValueError("JointState message shorter than its arrays")
    return off, n, off + 8 * n


def joint_state_layout(data: bytes) -> tuple:
    """
    Where the parts of a CDR-encoded ``sensor_msgs/msg/JointState`` are.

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
    end, body, sec, nanosec, start = _header(data)
    (count,) = struct.unpack_from(end + "I", body, start)
    names, off, _ = _names(body, end, start, count)
    arrays = []
    for _ in JOINT_STATE_FIELDS:
        at, n, off = _array(body, end, off)
        arrays.append((4 + at, n))
    return sec * 1_000_000_000 + nanosec, names, arrays, end == "<"


def decode_joint_state(data: bytes):
    """
    Decode a CDR-encoded ``sensor_msgs/msg/JointState`` without a generated type.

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


class OversizedMessage(ValueError):
    """A JointState naming more joints than a reader takes; ``count`` is how many it names."""

    def __init__(self, count: int, limit: int):
        super().__init__(f"a message with {count} names, more than {limit}")
        self.count = count


class JointStateReader:
    """
    Decode one CDR-encoded ``sensor_msgs/msg/JointState`` after another, as a subscriber does.

    A driver sends the same name list in every message, so the reader keeps the last name list
    it parsed and, when the next message holds the same bytes at the same place, reuses the
    parsed names (the same list object) instead of parsing them again. The CDR encoding of a
    ``string[]`` is self-delimiting (a count, then length-prefixed strings), so equal bytes
    mean equal names; the padding between strings is left out of the comparison, because
    serialisers leave whatever was in memory there (rclpy's does). A message naming more than
    ``max_names`` joints is refused after reading only its count.

    Parameters
    ----------
    max_names : int
        The most names a message may carry.

    """

    def __init__(self, max_names: int):
        self.max_names = int(max_names)
        self._names_at = -1  # offset in the body of the cached name list, or -1
        self._names_order = -1  # its byte order: data[1] (1 little endian)
        self._names_len = 0  # its length [bytes]
        self._names_mask = 0  # its bytes as a little-endian integer with padding bits 0 ...
        self._names_key = 0  # ... and the bytes themselves so masked
        self._names: list = []
        # The arrays' layout after the cached names, as the last message had them: where they
        # begin, one struct for the three counts and their values, where each lies in its
        # answer, and the counts. A message of the same counts is decoded in one call.
        self._arrays = None

    def read(self, data: bytes) -> tuple:
        """
        Decode ``data``.

        Returns
        -------
        stamp_s : float
            ``header.stamp`` as ``sec + nanosec * 1e-9`` [s].
        names : list of str
            The joint names; the same object as the previous call's while they do not
            change, so callers must not modify it.
        arrays : tuple of 3 tuples of float
            ``position``, ``velocity``, ``effort``.

        Raises
        ------
        OversizedMessage
            For more than ``max_names`` names.
        ValueError, struct.error, UnicodeDecodeError
            For bytes that are not such a message.

        """
        end, body, sec, nanosec, start = _header(data)
        (count,) = struct.unpack_from(end + "I", body, start)
        if count > self.max_names:
            raise OversizedMessage(count, self.max_names)
        size = self._names_len
        if start == self._names_at and data[1] == self._names_order and int.from_bytes(
                data[4 + start:4 + start + size], "little") & self._names_mask == self._names_key:
            off = start + size
            layout = self._arrays
            if layout is not None and layout[0] == off:
                _, fixed, cuts, counts = layout
                try:
                    got = fixed.unpack_from(body, off)
                except struct.error:  # shorter than the last one: the general way says how
                    got = None
                if got is not None and (got[cuts[0]], got[cuts[2]], got[cuts[4]]) == counts:
                    return sec + nanosec * 1e-9, self._names, (
                        got[cuts[0] + 1:cuts[1]], got[cuts[2] + 1:cuts[3]],
                        got[cuts[4] + 1:cuts[5]])
        else:
            names, off, padding = _names(body, end, start, count)
            mask = bytearray(b"\xff" * (off - start))
            for at, n in padding:
                mask[at:at + n] = bytes(n)
            self._names_mask = int.from_bytes(mask, "little")
            self._names_key = int.from_bytes(body[start:off], "little") & self._names_mask
            self._names_at, self._names_len, self._names = start, off - start, names
            self._names_order = data[1]
        arrays, first = [], off
        for _ in JOINT_STATE_FIELDS:
            at, n, off = _array(body, end, off)
            arrays.append(struct.unpack_from(f"{end}{n}d", body, at) if n else ())
        self._arrays = (first, *_arrays_struct(end, first, [len(a) for a in arrays]))
        return sec + nanosec * 1e-9, self._names, tuple(arrays)


def _arrays_struct(end: str, off: int, counts: list) -> tuple:
    """
    Return one struct for the three float64[] from body offset ``off``, of these ``counts``.

    With where, in what it unpacks, each count and the end of its values lie, and the counts.
    """
    fmt, cuts, at, k = [end], [], off, 0
    for n in counts:
        pad = -at % 4
        fmt.append(f"{pad}xI")
        at += pad + 4
        cuts.append(k)
        k += 1
        if n:
            pad = -at % 8  # CDR aligns doubles to 8 from the body's start
            fmt.append(f"{pad}x{n}d")
            at += pad + 8 * n
            k += n
        cuts.append(k)
    return struct.Struct("".join(fmt)), tuple(cuts), tuple(counts)
