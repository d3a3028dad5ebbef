"""
Bulk reading of JointState messages from an indexed MCAP file, a chunk at a time.

Reading an hour of 1 kHz data for 7 joints means 18 million messages. The ``mcap`` reader
yields them one Python object at a time (about 8 µs each here), so this module uses ``mcap``
only for the file's summary (channels, schemas, chunk indexes) and reads the chunks itself,
by the MCAP specification (https://mcap.dev/spec):

* a Chunk record is ``opcode 0x06, u64 length, u64 start, u64 end, u64 uncompressed size,
  u32 crc, u32-prefixed compression, u64-prefixed records``;
* after each chunk, one MessageIndex record per channel (a file without them, or without
  chunk indexes, is read with the ``mcap`` reader instead), ``opcode 0x07, u64 length,
  u16 channel, u32 byte count, (u64 log time, u64 offset)*``, gives where each message of
  that channel starts in the uncompressed records;
* a Message record is ``opcode 0x05, u64 length, u16 channel, u32 sequence, u64 log time,
  u64 publish time, data``.

A channel's messages in one chunk that have the same length and the same bytes outside their
stamp and arrays (same frame_id, names and array sizes: the normal case, one publisher) share
one layout, so their stamps and arrays are gathered with numpy in one go. Any other message
is decoded on its own.
"""
from __future__ import annotations

import math
import struct
import zlib
from dataclasses import dataclass

import numpy as np

from .cdr import JOINT_STATE, decode_joint_state, joint_state_layout
from .recording import RecordingError
from .topics import JOINT_STATE_FIELDS

__all__ = ["MessageBlock", "check_type", "indexed_blocks"]

_CHUNK, _MESSAGE_INDEX, _MESSAGE = 0x06, 0x07, 0x05
_MESSAGE_HEADER = 1 + 8 + 2 + 4 + 8 + 8  # opcode, length, channel, sequence, two times


@dataclass
class MessageBlock:
    """JointState messages of one topic with the same names: stamps (k,), fields (k, names)."""

    topic: str
    stamps_ns: np.ndarray
    names: tuple
    fields: dict


def check_type(path, topic: str, type_name) -> None:
    """Raise :class:`~.recording.RecordingError` unless ``topic`` holds JointState."""
    if type_name != JOINT_STATE:
        raise RecordingError(f"{path}: topic {topic} has type {type_name}, expected "
                             f"{JOINT_STATE}")


def indexed_blocks(f, path, topics, hold_ns: float = math.inf):
    """
    Return an iterator over the chunks of the open MCAP file ``f`` that hold ``topics``.

    Return ``None`` when it has no chunk index (then read it with the ``mcap`` reader
    instead). The chunks are taken in the file's order, as a recorder writes them; but if a
    chunk's messages begin more than ``hold_ns`` before the log time the chunks before it
    reached (a file written topic by topic), in the order of their first message's log time.

    Parameters
    ----------
    f : binary file
        Open for reading; seekable.
    path : Path
        For messages.
    topics : sequence of str
        Recorded topic names; each must hold ``sensor_msgs/msg/JointState``.
    hold_ns : float
        How far back in log time [ns] a chunk may begin for the file's order to stand.

    Yields
    ------
    blocks : list of MessageBlock
        The chunk's messages on ``topics``.
    later : frozenset of str
        The topics with messages in the chunks after it.

    Raises
    ------
    RecordingError
        For a topic of another type, or one of ``topics`` without messages (before the
        iterator is returned).
    ValueError
        For a chunk that is corrupt (bad opcode, CRC, compression or message), when it is
        reached.

    """
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    try:
        summary = make_reader(f).get_summary()
    except (McapError, EOFError, ValueError, struct.error, OSError):
        return None  # truncated or no footer: the stream reader reports what is wrong
    if summary is None or not summary.chunk_indexes \
            or any(not ci.message_index_offsets for ci in summary.chunk_indexes):
        return None  # no chunk index, or chunks without message indexes
    wanted = {}
    for cid, ch in summary.channels.items():
        if ch.topic in topics:
            schema = summary.schemas.get(ch.schema_id)
            check_type(path, ch.topic, schema.name if schema else None)
            wanted[cid] = ch.topic
    # The index in an array (a chunk's offset, length, its message indexes' length and, per
    # wanted channel, its message index's offset, -1 where it has none), not the summary's
    # objects, which grow with the file (8 kB per chunk; an hour holds 4,000 chunks).
    ids = list(wanted)
    table = np.array([[ci.chunk_start_offset, ci.chunk_length, ci.message_index_length]
                      + [ci.message_index_offsets.get(cid, -1) for cid in ids]
                      for ci in _recorded_order(summary.chunk_indexes, hold_ns)],
                     dtype=np.int64).reshape(-1, 3 + len(ids))
    del summary
    table = table[(table[:, 3:] >= 0).any(axis=1)]  # the chunks with a wanted channel
    names = [wanted[cid] for cid in ids]
    last = {}  # topic -> the last row with messages on it
    for k, name in enumerate(names):
        rows = np.flatnonzero(table[:, 3 + k] >= 0)
        if rows.size:
            last[name] = max(last.get(name, -1), int(rows[-1]))
    missing = [t for t in topics if t not in last]
    if missing:
        raise RecordingError(f"{path}: no messages on {', '.join(missing)}")
    return _chunk_blocks(f, table, names, last)


def _recorded_order(indexes, hold_ns: float) -> list:
    """Order the chunk indexes as the file has them, or by first log time if that is far off."""
    ordered = sorted(indexes, key=lambda c: c.chunk_start_offset)
    reached = -math.inf
    for ci in ordered:
        if ci.message_start_time < reached - hold_ns:
            return sorted(ordered, key=lambda c: c.message_start_time)
        reached = max(reached, ci.message_end_time)
    return ordered


def _chunk_blocks(f, table, names, last):
    reader = _ChunkReader()
    for row in range(table.shape[0]):
        start, length, index_length, *offsets = table[row].tolist()
        f.seek(start)
        records = reader.records(f.read(length))
        index = f.read(index_length)  # the message indexes follow their chunk
        base = start + length
        blocks = []
        for name, off in zip(names, offsets):
            if off >= 0:
                starts = _message_offsets(index, off - base)
                if starts.size:
                    blocks += _decode(records, starts, name)
        yield blocks, frozenset(t for t, k in last.items() if k > row)


class _ChunkReader:
    """
    Decompresses chunks into one reused buffer.

    A fresh megabyte per chunk costs more than the decompression itself (measured 7.6 s
    against 1.8 s for an hour of 7 joints), so every array kept from a chunk is a copy.
    """

    def __init__(self):
        self._buffer = bytearray()
        self._zstd = None

    def records(self, raw: bytes) -> np.ndarray:
        """
        Return the uncompressed records of the Chunk record ``raw``, as uint8.

        The array is valid until the next call.
        """
        if len(raw) < 49 or raw[0] != _CHUNK:
            raise ValueError("chunk index points at no chunk")
        size, crc, clen = struct.unpack_from("<QII", raw, 25)
        compression = bytes(raw[41:41 + clen]).decode("utf-8")
        (dlen,) = struct.unpack_from("<Q", raw, 41 + clen)
        data = memoryview(raw)[49 + clen:49 + clen + dlen]
        if compression not in ("", "zstd", "lz4"):
            raise ValueError(f"unsupported chunk compression {compression!r}")
        try:
            if compression == "zstd":
                data = self._unzstd(data, size)
            elif compression == "lz4":
                import lz4.frame
                data = memoryview(lz4.frame.decompress(data))
        except Exception as exc:  # zstandard.ZstdError, lz4's RuntimeError: a corrupt chunk
            raise ValueError(f"a {compression} chunk does not decompress: {exc}") from None
        if len(data) != size or (crc and zlib.crc32(data) != crc):
            raise ValueError("chunk fails its size or CRC check")
        return np.frombuffer(data, dtype=np.uint8)

    def _unzstd(self, data, size: int) -> memoryview:
        import zstandard

        if self._zstd is None:
            self._zstd = zstandard.ZstdDecompressor()
        if len(self._buffer) < size:
            self._buffer = bytearray(size)
        out = memoryview(self._buffer)[:size]
        reader = self._zstd.stream_reader(data)
        got = 0
        while got < size:
            n = reader.readinto(out[got:])
            if not n:
                break
            got += n
        if got == size and reader.read(1):
            raise ValueError(f"chunk decompresses to more than its {size} bytes")
        return out[:got]


def _message_offsets(index: bytes, at: int) -> np.ndarray:
    """Offsets, in time order, from the MessageIndex record at byte ``at`` of ``index``."""
    if index[at] != _MESSAGE_INDEX:
        raise ValueError("message index offset points at no message index")
    (n,) = struct.unpack_from("<I", index, at + 11)
    pairs = np.frombuffer(index, dtype="<u8", count=n // 16 * 2, offset=at + 15).reshape(-1, 2)
    return pairs[:, 1].astype(np.int64)


def _take(records: np.ndarray, starts: np.ndarray, width: int) -> np.ndarray:
    """
    Bytes ``[s, s + width)`` of ``records`` for every start ``s``: shape (k, width).

    Evenly spaced starts (one publisher's messages between the same others, the usual case)
    give a strided view without copying; others are gathered.
    """
    step = np.diff(starts)
    if starts.size > 1 and (step == step[0]).all() and step[0] > 0:
        return np.lib.stride_tricks.as_strided(records[starts[0]:], shape=(starts.size, width),
                                               strides=(int(step[0]), 1), writeable=False)
    if starts.size == 1:
        return records[starts[0]:starts[0] + width][None, :]
    return records[starts[:, None] + np.arange(width)]


def _decode(records: np.ndarray, starts: np.ndarray, topic: str) -> list:
    if starts.min() < 0 or starts.max() + _MESSAGE_HEADER > records.size:
        raise ValueError("message index points outside its chunk")
    if (records[starts] != _MESSAGE).any():
        raise ValueError("message index points at no message")
    lengths = _take(records, starts + 1, 8).view("<u8")[:, 0].astype(np.int64)
    payload_len = lengths - (_MESSAGE_HEADER - 9)
    if (payload_len <= 0).any() or (starts + _MESSAGE_HEADER + payload_len > records.size).any():
        raise ValueError("message runs past its chunk")
    first = starts[0] + _MESSAGE_HEADER
    width = int(payload_len[0])
    _, names, arrays, little = joint_state_layout(records[first:first + width].tobytes())
    same = little and (payload_len == width).all()
    if same:
        data = _take(records, starts + _MESSAGE_HEADER, width)
        # bytes outside the stamp [4, 12) and the arrays must be the first message's
        edges = [(0, 4), (12, arrays[0][0])] + [
            (a + 8 * n, b) for (a, n), (b, _) in zip(arrays, arrays[1:] + [(width, 0)])]
        same = all((data[:, a:b] == data[0, a:b]).all() for a, b in edges if b > a)
    if not same:
        return [_single(records, s, n, topic) for s, n in zip(starts, payload_len)]
    sec = np.ascontiguousarray(data[:, 4:8]).view("<i4")[:, 0].astype(np.int64)
    nanosec = np.ascontiguousarray(data[:, 8:12]).view("<u4")[:, 0].astype(np.int64)
    # copies: the chunk's buffer is reused
    fields = {k: np.array(data[:, off:off + 8 * n], copy=True).view("<f8")
              for k, (off, n) in zip(JOINT_STATE_FIELDS, arrays)}
    return [MessageBlock(topic, sec * 1_000_000_000 + nanosec, tuple(names), fields)]


def _single(records, start, n, topic) -> MessageBlock:
    a = int(start) + _MESSAGE_HEADER
    stamp, names, *arrays = decode_joint_state(records[a:a + int(n)].tobytes())
    return MessageBlock(topic, np.array([stamp], dtype=np.int64), tuple(names),
                        {k: v[None, :] for k, v in zip(JOINT_STATE_FIELDS, arrays)})
