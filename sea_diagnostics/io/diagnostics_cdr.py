"""
CDR (little endian) bytes of a ``diagnostic_msgs/msg/DiagnosticArray``, written directly.

The monitor publishes one array of every joint's statuses each diagnostic period. Built as
rclpy message objects (a ``KeyValue`` per value: over 700 at 14 joints) and converted by
rclpy, it took 4-6 ms of the node's only thread each time, during which messages waited
(bench/monitor_throughput.py's latency runs). Written here as bytes and published raw, the
array costs a fraction of that. Tested to read back, through rclpy, as what rclpy itself
writes (rclpy leaves its padding bytes unwritten, so not byte for byte).
"""
from __future__ import annotations

import struct

__all__ = ["DiagnosticArrayEncoder"]

_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")
_CACHE_LIMIT = 8192  # strings whose encoding is kept (the keys, names and repeated values)


class DiagnosticArrayEncoder:
    """
    Encode ``DiagnosticArray`` messages from plain tuples.

    Strings met before (the keys, status names, hardware ids and values that repeat) are
    encoded once; the cache is emptied when it reaches ``_CACHE_LIMIT`` entries, so that
    values that never repeat (numbers) cannot grow it without bound.

    Examples
    --------
    >>> enc = DiagnosticArrayEncoder()
    >>> data = enc.encode(1_500_000_000, [(0, "a", "ok", "j1", [("k", "v")])])
    >>> data[:4].hex(), len(data)  # little-endian CDR
    ('00010000', 70)

    """

    def __init__(self):
        self._strings = {}

    def _string(self, text: str) -> bytes:
        """Return ``text`` as a CDR string: its length with the NUL, its UTF-8, the NUL."""
        raw = self._strings.get(text)
        if raw is None:
            data = text.encode("utf-8")
            raw = _U32.pack(len(data) + 1) + data + b"\0"
            if len(self._strings) >= _CACHE_LIMIT:
                self._strings.clear()
            self._strings[text] = raw
        return raw

    def encode(self, stamp_ns: int, statuses, frame_id: str = "") -> bytes:
        """
        Return the serialised message.

        Parameters
        ----------
        stamp_ns : int
            The header's stamp [ns], >= 0.
        statuses : iterable of tuple
            ``(level, name, message, hardware_id, values)`` per status: ``level`` an int of
            0-255 (``DiagnosticStatus.OK`` ...), ``values`` a sequence of ``(key, value)``
            string pairs.
        frame_id : str
            The header's frame id.

        Returns
        -------
        bytes
            The encapsulation header and the CDR body, as ``rclpy.serialization`` gives it.

        """
        string = self._string
        parts = [b"\0\1\0\0", _STAMP.pack(stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000)]
        head = string(frame_id)
        parts.append(head)
        off = 8 + len(head)  # offset in the body (after the encapsulation), where CDR aligns
        statuses = list(statuses)
        pad = -off % 4
        parts.append(b"\0" * pad + _U32.pack(len(statuses)))
        off += pad + 4
        for level, name, message, hardware_id, values in statuses:
            parts.append(bytes((level,)))
            off += 1
            pad = -off % 4
            if pad:
                parts.append(b"\0" * pad)
                off += pad
            for text in (name, message, hardware_id):
                raw = string(text)
                parts.append(raw)
                off += len(raw)
                pad = -off % 4
                if pad:
                    parts.append(b"\0" * pad)
                    off += pad
            parts.append(_U32.pack(len(values)))
            off += 4
            for key, value in values:
                for text in (key, value):
                    raw = string(text)
                    pad = -off % 4
                    if pad:
                        parts.append(b"\0" * pad)
                        off += pad
                    parts.append(raw)
                    off += len(raw)
        return b"".join(parts)
