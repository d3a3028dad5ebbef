"""
The subscriber's JointState reader (io/cdr.py, JointStateReader) against the generic decoder.

The reader caches the last name list it parsed; what could break is the cache: a message whose
names, frame_id (which moves the names) or byte order differ from the previous one must be
parsed afresh, and a message that fails to decode must not spoil the next one. The messages
are serialised by ``mcap-ros2-support``'s generic encoder, an implementation independent of
ours, and each decoding is compared with the generic decoder's.
"""
import struct

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic

from sea_diagnostics.io.cdr import (JOINT_STATE, JOINT_STATE_DEFINITION, JointStateReader,
                                    OversizedMessage, encode_joint_state)

ENCODE = serialize_dynamic(JOINT_STATE, JOINT_STATE_DEFINITION)[JOINT_STATE]
DECODE = generate_dynamic(JOINT_STATE, JOINT_STATE_DEFINITION)[JOINT_STATE]
ERRORS = (ValueError, struct.error, UnicodeDecodeError)
NAME_LISTS = [["j0", "j1", "j2"], ["j0", "j1"], ["shoulder", "elbow", "wrist_2"], [], ["é"]]
FLOATS = st.floats(allow_nan=False, width=64)


def serialise(sec, nanosec, frame_id, names, position, velocity, effort) -> bytes:
    """Return the CDR bytes of one JointState, by the generic encoder."""
    return bytes(ENCODE({"header": {"stamp": {"sec": sec, "nanosec": nanosec},
                                    "frame_id": frame_id}, "name": names,
                         "position": position, "velocity": velocity, "effort": effort}))


MESSAGES = st.builds(
    serialise, st.integers(0, 2**31 - 1), st.integers(0, 999_999_999),
    st.sampled_from(["", "a", "base", "base_link", "frame_id_of_9"]),
    st.sampled_from(NAME_LISTS), st.lists(FLOATS, max_size=4), st.lists(FLOATS, max_size=4),
    st.lists(FLOATS, max_size=4))


@settings(derandomize=True, deadline=None, max_examples=150,
          suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.one_of(MESSAGES, MESSAGES.map(lambda b: b[:len(b) // 2]),
                          st.binary(max_size=60)), min_size=1, max_size=12))
def test_a_stream_of_messages_decodes_as_the_generic_decoder_says(stream):
    reader = JointStateReader(max_names=8)
    for data in stream:
        try:
            expected = DECODE(data)
        except Exception:  # noqa: BLE001 - the generic decoder's errors are its own
            expected = None
        try:
            stamp_s, names, arrays = reader.read(data)
        except ERRORS:
            assert expected is None or not all(isinstance(n, str) for n in expected.name)
            continue
        assert expected is not None
        assert stamp_s == expected.header.stamp.sec + expected.header.stamp.nanosec * 1e-9
        assert names == list(expected.name)
        for got, want in zip(arrays, (expected.position, expected.velocity, expected.effort)):
            assert isinstance(got, tuple)
            np.testing.assert_array_equal(np.array(got, dtype=float),
                                          np.array(want, dtype=float))


def test_unchanged_names_are_the_same_list_and_changed_ones_a_new_one():
    reader = JointStateReader(max_names=8)
    first = reader.read(serialise(1, 0, "", ["a", "b"], [1.0, 2.0], [], []))[1]
    assert reader.read(serialise(2, 0, "", ["a", "b"], [3.0, 4.0], [], []))[1] is first
    moved = reader.read(serialise(3, 0, "base", ["a", "b"], [5.0, 6.0], [], []))[1]
    assert moved == ["a", "b"]  # same names, moved by the frame_id: parsed afresh
    other = reader.read(serialise(4, 0, "base", ["a", "c"], [], [], []))[1]
    assert other == ["a", "c"] and other is not moved


def test_big_endian_messages_decode():
    little = encode_joint_state(1_500_000_000, ["j1"], {"position": [0.25]})
    _, names, arrays = JointStateReader(4).read(little)
    assert names == ["j1"] and arrays == ((0.25,), (), ())
    big = b"\0\0\0\0" + struct.pack(">iII", 1, 500_000_000, 1) + b"\0" + bytes(3) \
        + struct.pack(">I", 1) + struct.pack(">I", 3) + b"j1\0" + bytes(1) \
        + struct.pack(">I", 1) + struct.pack(">d", 0.25) + bytes(8)
    stamp_s, names, arrays = JointStateReader(4).read(big)
    assert (stamp_s, names, arrays) == (1.5, ["j1"], ((0.25,), (), ()))


def test_too_many_names_are_refused_from_the_count():
    data = serialise(1, 0, "", [f"j{k}" for k in range(5)], [], [], [])
    with pytest.raises(OversizedMessage, match="a message with 5 names, more than 4") as e:
        JointStateReader(max_names=4).read(data)
    assert e.value.count == 5
    # The count is all it reads: a message cut right after it is refused the same way.
    with pytest.raises(OversizedMessage, match="5 names"):
        JointStateReader(max_names=4).read(data[:24])


@pytest.mark.parametrize("data, match", [
    (b"", "unsupported CDR encapsulation"),
    (b"\0\2\0\0" + bytes(16), "unsupported CDR encapsulation"),
    (b"\0\1\0\0" + bytes(6), "unpack_from requires a buffer"),
])
def test_bytes_that_are_not_a_joint_state(data, match):
    with pytest.raises(ERRORS, match=match):
        JointStateReader(max_names=4).read(data)


def with_padding(names, position, pad: int) -> bytes:
    """
    Return a little-endian JointState whose alignment padding holds ``pad``, not zeros.

    Serialisers leave whatever was in memory in the padding (rclpy's does); the bytes
    between the strings are the ones the reader's cache must not compare.
    """
    body = bytearray(struct.pack("<iII", 7, 0, 1) + b"\0")

    def align(n):
        body.extend(bytes([pad]) * (-len(body) % n))
    align(4)
    body += struct.pack("<I", len(names))
    for name in names:
        raw = name.encode() + b"\0"
        align(4)
        body += struct.pack("<I", len(raw)) + raw
    align(4)
    body += struct.pack("<I", len(position))
    align(8)
    body += struct.pack(f"<{len(position)}d", *position) + bytes(8)
    return b"\0\1\0\0" + bytes(body)


def test_padding_between_names_is_not_compared():
    names = ["a", "bb", "ccc", "dddd", "shoulder_pitch"]  # every amount of padding
    reader = JointStateReader(max_names=8)
    first = reader.read(with_padding(names, [1.0] * 5, 0x00))
    for pad, value in ((0xAA, 2.0), (0x55, 3.0), (0xFF, 4.0)):
        _, got, arrays = reader.read(with_padding(names, [value] * 5, pad))
        assert got is first[1] and arrays[0] == (value,) * 5
    # A name one character longer fills what was padding: a different name list.
    _, got, _ = reader.read(with_padding(["ax", "bb", "ccc", "dddd", "shoulder_pitch"], [], 0))
    assert got == ["ax", "bb", "ccc", "dddd", "shoulder_pitch"]


def test_the_byte_order_is_part_of_what_is_recognised():
    reader = JointStateReader(max_names=1 << 20)
    little = encode_joint_state(1_000_000_000, ["j"] * 256, {})
    assert len(reader.read(little)[1]) == 256
    # The same bytes read big endian count 65,536 names: a different message, parsed afresh
    # (and too short for them).
    with pytest.raises(struct.error):
        reader.read(b"\0\0" + little[2:])


def test_the_arrays_of_the_last_layout_are_read_at_once_and_a_change_is_seen():
    # The reader unpacks the arrays of a message laid out as the last one in one call; other
    # counts with the same names, or a message cut short, go the general way.
    reader = JointStateReader(max_names=4)
    names = ["j0", "j1"]
    for position, effort in (([1.0, 2.0], []), ([3.0, 4.0], []), ([], [5.0, 6.0]),
                             ([7.0, 8.0], [9.0, 10.0]), ([11.0], [12.0, 13.0, 14.0])):
        data = serialise(3, 0, "", names, position, [], effort)
        assert reader.read(data) == (3.0, names, (tuple(position), (), tuple(effort)))
    with pytest.raises(ValueError, match="shorter than its arrays"):
        reader.read(data[:-8])
    assert reader.read(data)[2] == ((11.0,), (), (12.0, 13.0, 14.0))
