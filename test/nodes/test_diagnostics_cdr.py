"""
The DiagnosticArray the monitor writes as bytes (io/diagnostics_cdr.py) against rclpy's own.

rclpy's serialiser (Fast CDR) leaves alignment padding unwritten, so the bytes are compared by
length and by what rclpy reads back from them, not byte for byte.
"""
import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.serialization import deserialize_message, serialize_message

from sea_diagnostics.io import diagnostics_cdr
from sea_diagnostics.io.diagnostics_cdr import DiagnosticArrayEncoder

# One to four bytes of UTF-8 each, so that every alignment case occurs.
ALPHABET = list("ab·µé€x😀")


def _text(rng) -> str:
    return "".join(rng.choice(ALPHABET, int(rng.integers(0, 9))))


def _message(stamp_ns: int, statuses, frame_id: str) -> DiagnosticArray:
    arr = DiagnosticArray()
    arr.header.stamp.sec, arr.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    arr.header.frame_id = frame_id
    for level, name, message, hardware_id, values in statuses:
        arr.status.append(DiagnosticStatus(
            level=bytes((level,)), name=name, message=message, hardware_id=hardware_id,
            values=[KeyValue(key=k, value=v) for k, v in values]))
    return arr


def _check(enc, stamp_ns, statuses, frame_id=""):
    data = enc.encode(stamp_ns, statuses, frame_id)
    want = _message(stamp_ns, statuses, frame_id)
    assert len(data) == len(serialize_message(want))
    assert deserialize_message(data, DiagnosticArray) == want


def test_random_arrays_read_back_as_rclpy_writes_them():
    rng = np.random.default_rng(20261220)
    enc = DiagnosticArrayEncoder()
    for _ in range(400):
        statuses = [(int(rng.integers(0, 4)), _text(rng), _text(rng), _text(rng),
                     [(_text(rng), _text(rng)) for _ in range(int(rng.integers(0, 4)))])
                    for _ in range(int(rng.integers(0, 5)))]
        stamp_ns = int(rng.integers(0, 2**31)) * 1_000_000_000 + int(rng.integers(0, 10**9))
        _check(enc, stamp_ns, statuses, _text(rng))


def test_empty_array_and_status_without_values():
    enc = DiagnosticArrayEncoder()
    _check(enc, 0, [])
    _check(enc, 1_700_000_000_123_456_789, [(3, "", "", "", [])] * 3)


def test_the_string_cache_stays_bounded_and_right(monkeypatch):
    monkeypatch.setattr(diagnostics_cdr, "_CACHE_LIMIT", 8)
    enc = DiagnosticArrayEncoder()
    for k in range(50):  # values that never repeat, as numbers do
        _check(enc, k, [(0, "a: j0/spring", "ok", "j0", [("residual [N·m]", f"{k * 0.1:.6g}")])])
        assert len(enc._strings) <= 8


def test_a_level_outside_a_byte_is_refused():
    with pytest.raises(ValueError, match="bytes must be in range"):
        DiagnosticArrayEncoder().encode(0, [(256, "a", "b", "c", [])])
