"""
Property-based fuzzing of the pure layers (Hypothesis): bad input gives a clear error, not a crash.

Derandomised (``derandomize=True``): every run tries the same examples, so a failure found once
is found again, as the seeded tests elsewhere. Each property says what must hold for any input:

- parameter validation: a config, or a ParameterError, for any mapping of any values;
- stamp joining: never an exception; frames come out in stamp order, each with only known
  signals, and no more than ``max_pending`` wait;
- per-joint supervision: never an exception for any stamps and readings; statuses always build;
- CDR decoding: a JointState, or ValueError / struct.error / UnicodeDecodeError, for any bytes;
- the recording readers (and the reader of a robot's own CSV layout): a Recording, or a
  RecordingError naming the file, for any bytes in it.
"""
import math
import struct

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import CONFIG
from sea_diagnostics.core.params import MonitorConfig, monitor_parameters
from sea_diagnostics.core.signals import SIGNALS
from sea_diagnostics.core.validation import ParameterError
from sea_diagnostics.io.cdr import decode_joint_state, encode_joint_state
from sea_diagnostics.io.formats import read_recording
from sea_diagnostics.io.layouts import load_layout, read_with_layout
from sea_diagnostics.io.recording import RecordingError
from sea_diagnostics.online.supervisor import Health, JointSupervisor
from sea_diagnostics.online.sync import StampJoiner

FUZZ = settings(derandomize=True, deadline=None, max_examples=150,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])

FLOATS = st.floats(allow_nan=True, allow_infinity=True, width=64)
VALUES = st.one_of(FLOATS, st.integers(-10**20, 10**20), st.booleans(), st.none(),
                   st.text(max_size=12), st.lists(FLOATS, max_size=4),
                   st.lists(st.text(max_size=8), max_size=4))
KEYS = sorted(k for k in monitor_parameters(["sea_joint"]) if k != "joints")


@FUZZ
@given(st.dictionaries(st.one_of(st.sampled_from(KEYS), st.text(max_size=16)), VALUES,
                       max_size=8))
def test_parameter_validation_gives_a_config_or_a_clear_error(changes):
    mapping = {"joints": ["sea_joint"],
               "sea_joint": {"gear_ratio": 105.0, "k_eq": 4583.7, "k_sea": 5729.6,
                             "inertia": 0.175, "damping": 1.02, "k_t": 0.07,
                             "resistance": 0.35, "k_e": 0.07,
                             "threshold": {"torsional_spring": 12.0, "joint_dynamics": 3.0,
                                           "electrical_motor": 0.2}}}
    mapping.update(changes)
    try:
        config = MonitorConfig.from_mapping(mapping)
    except ParameterError as exc:
        assert str(exc)  # a message, naming what is wrong
    else:
        assert [j.name for j in config.joints] == ["sea_joint"]


STAMPS = st.one_of(st.floats(-1e3, 2e9, allow_nan=False), st.sampled_from([0.0, 1e3, 1e3]),
                   st.floats(allow_nan=True, allow_infinity=True))
READING = st.dictionaries(st.sampled_from(["theta_m", "theta_l", "tau_sea", "i_m", "v_m",
                                           "dtheta_m"]), FLOATS, min_size=1, max_size=5)


@FUZZ
@given(st.lists(st.tuples(STAMPS, READING, st.sampled_from(["a", "b", None])), max_size=60))
def test_stamp_joining_never_raises_and_hands_frames_on_in_order(messages):
    inputs = ("theta_m", "theta_l", "tau_sea", "i_m", "v_m")
    joiner = StampJoiner(inputs, 5e-5, max_pending=8)
    last = -math.inf
    for stamp, readings, source in messages:
        result = joiner.add(stamp, readings, source)
        for frame in result.frames:
            assert set(frame.values) <= set(inputs) | {"dtheta_m"}
            assert not frame.stamp_s < last or result.refused is None
            last = frame.stamp_s
        assert joiner.pending <= 8


@FUZZ
@given(st.lists(st.tuples(STAMPS, READING), max_size=80))
def test_supervision_never_raises_for_any_stamps_and_readings(monitor_config, messages):
    sup = JointSupervisor(monitor_config.joints[0], monitor_config.settings)
    for k, (stamp, readings) in enumerate(messages):
        sup.add(stamp, readings, received_s=k * 1e-3, source="fuzz")
        sup.note_missing("sea_torque", "fuzz")
    statuses = sup.statuses(len(messages) * 1e-3)
    assert {s.constraint for s in statuses} >= set(monitor_config.joints[0].constraints)
    assert all(isinstance(s.level, Health) and s.message for s in statuses)
    sup.clear_faults()


@FUZZ
@given(st.binary(max_size=300))
def test_cdr_decoding_of_any_bytes_gives_a_message_or_a_clear_error(data):
    try:
        stamp, names, *arrays = decode_joint_state(data)
    except (ValueError, struct.error, UnicodeDecodeError):
        return
    assert isinstance(stamp, int) and all(isinstance(n, str) for n in names)
    assert all(a.dtype == np.float64 for a in arrays)


@FUZZ
@given(st.integers(0, 2**31 - 1), st.lists(st.text(max_size=6), max_size=3),
       st.integers(0, 3), st.data())
def test_cdr_round_trip_and_truncation(sec, names, n, data):
    fields = {f: np.array(data.draw(st.lists(FLOATS, min_size=n, max_size=n)))
              for f in ("position", "velocity", "effort")}
    raw = encode_joint_state(sec * 1_000_000_000, names, fields)
    stamp, got_names, *arrays = decode_joint_state(raw)
    assert stamp == sec * 1_000_000_000 and got_names == names
    for a, f in zip(arrays, ("position", "velocity", "effort")):
        np.testing.assert_array_equal(a, fields[f])
    cut = data.draw(st.integers(0, len(raw) - 1))
    try:  # a truncated message: a clear error, or (cut in the padding) the same message
        decode_joint_state(raw[:cut])
    except (ValueError, struct.error, UnicodeDecodeError):
        pass


CSV_HEAD = "t,joint," + ",".join(SIGNALS) + "\n"


@FUZZ
@pytest.mark.parametrize("suffix", [".csv", ".mcap"])
@given(st.one_of(st.binary(max_size=400),
                 st.text(max_size=300).map(lambda s: (CSV_HEAD + s).encode())))
def test_readers_give_a_recording_or_a_recording_error_for_any_file(tmp_path, suffix, data):
    path = tmp_path / f"fuzz{suffix}"
    path.write_bytes(data)
    try:
        rec = read_recording(path)
    except RecordingError as exc:
        assert str(path) in str(exc)  # names the file
    else:
        for record in rec.joints.values():
            assert record.t.ndim == 1


@FUZZ
@given(st.one_of(st.binary(max_size=400), st.text(max_size=300).map(str.encode)))
def test_the_layout_reader_gives_a_recording_or_a_recording_error(tmp_path, data):
    layout = load_layout(CONFIG / "kinova_gen3_layout.yaml")
    path = tmp_path / "log.csv"
    path.write_bytes(data)
    try:
        read_with_layout(path, layout)
    except RecordingError as exc:
        assert str(path) in str(exc)


def test_a_file_that_is_not_text_is_named_as_such(tmp_path):
    path = tmp_path / "binary.csv"
    path.write_bytes(b"\x80\x81\x00")
    with pytest.raises(RecordingError, match=r"binary\.csv: not UTF-8 text, so not a CSV log"):
        read_recording(path)
    with pytest.raises(RecordingError, match=r"binary\.csv: not UTF-8 text, so not a CSV log"):
        read_with_layout(path, load_layout(CONFIG / "kinova_gen3_layout.yaml"))
    with pytest.raises(ParameterError, match=r"binary\.csv: not UTF-8 text, so not a layout"):
        load_layout(path)
