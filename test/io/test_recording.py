"""Recordings: MCAP and CSV round trips, the record command, and bad files."""
import re

import numpy as np
import pytest

from sea_diagnostics.app.cli import main
from sea_diagnostics.sim.faults import FaultSpec
from sea_diagnostics.core.monitor import JointMonitor
from sea_diagnostics.io.csv_files import read_csv, write_csv
from sea_diagnostics.io.formats import read_recording
from sea_diagnostics.io.mcap_files import read_mcap, write_mcap
from sea_diagnostics.io.recording import JointRecord, Recording, RecordingError
from sea_diagnostics.sim.simulation import Simulation
from conftest import CONFIG
from rounding import assert_close


@pytest.fixture(scope="module")
def recording(simulator_config):
    sim = Simulation(simulator_config)
    js = sim.joints["sea_joint"]
    js.set_fault(FaultSpec("theta_l", "dropout", 1.5, 0.0))  # NaN readings must survive
    c = js.advance(2000)
    return Recording({"sea_joint": JointRecord(t=1000.0 + c.t, signals=c.measured)})


@pytest.mark.parametrize("suffix", [".mcap", ".csv"])
def test_round_trip_keeps_every_reading(tmp_path, recording, suffix):
    path = tmp_path / f"r{suffix}"
    (write_mcap if suffix == ".mcap" else write_csv)(path, recording)
    back = read_recording(path)
    a, b = recording.joints["sea_joint"], back.joints["sea_joint"]
    np.testing.assert_allclose(b.t, a.t, rtol=0, atol=1e-9)  # integer-ns stamps in MCAP
    for s in ("theta_m", "theta_l", "tau_sea", "i_m", "v_m", "dtheta_m"):
        np.testing.assert_array_equal(b.signals[s], a.signals[s])


def test_mcap_and_csv_give_the_monitor_the_same_answers(tmp_path, recording, monitor_config):
    write_mcap(tmp_path / "r.mcap", recording)
    write_csv(tmp_path / "r.csv", recording)
    outs = []
    for rec in (read_mcap(tmp_path / "r.mcap"), read_csv(tmp_path / "r.csv")):
        j = rec.joints["sea_joint"]
        outs.append(JointMonitor(monitor_config.joints[0], monitor_config.settings)
                    .process(j.t, j.signals))
    for c in outs[0]:
        # The two formats round stamps differently (ns, decimal text), and the clock's period
        # estimate, which scales the derivatives, follows the stamps to that rounding.
        assert_close(outs[0][c].e, outs[1][c].e)
        np.testing.assert_array_equal(outs[0][c].fault, outs[1][c].fault)


def test_truncated_and_corrupt_mcap(tmp_path, recording):
    good = tmp_path / "r.mcap"
    write_mcap(good, recording)
    data = good.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    with pytest.raises(RecordingError, match=r"cut\.mcap: "):
        read_mcap(cut)
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(np.random.default_rng(1).bytes(5000))
    with pytest.raises(RecordingError, match=r"junk\.mcap: not a readable MCAP file"):
        read_mcap(junk)
    with pytest.raises(RecordingError, match=r"none\.mcap: no such file"):
        read_mcap(tmp_path / "none.mcap")


def test_missing_topic(tmp_path, recording):
    j = recording.joints["sea_joint"]
    partial = Recording({"sea_joint": JointRecord(t=j.t, signals={
        k: v for k, v in j.signals.items() if k != "v_m"})})
    write_mcap(tmp_path / "p.mcap", partial)
    with pytest.raises(RecordingError, match=r"p\.mcap: no messages on /motor_voltage"):
        read_mcap(tmp_path / "p.mcap")


@pytest.mark.parametrize("text, match", [
    ("a,b\n1,2\n", r"bad\.csv: the header must be t,joint,theta_m"),
    ("t,joint,theta_m,dtheta_m,theta_l,tau_sea,i_m,v_m\n1,j,x,,1,1,1,1\n",
     r"bad\.csv:2: not a number"),
    ("t,joint,theta_m,dtheta_m,theta_l,tau_sea,i_m,v_m\n1,j,1\n", r"bad\.csv:2: 3 columns"),
    ("t,joint,theta_m,dtheta_m,theta_l,tau_sea,i_m,v_m\n", r"bad\.csv: no samples"),
])
def test_bad_csv(tmp_path, text, match):
    f = tmp_path / "bad.csv"
    f.write_text(text)
    with pytest.raises(RecordingError, match=match):
        read_csv(f)


def test_unknown_format(tmp_path):
    with pytest.raises(RecordingError, match=r"r\.bag: unknown recording format '\.bag'"):
        read_recording(tmp_path / "r.bag")


def test_record_command_writes_either_format(tmp_path, capsys):
    assert main(["record", str(tmp_path / "r.mcap"), "--duration-s", "0.5", "--seed", "3",
                 "--fault-sensor", "tau_sea", "--fault-kind", "bias",
                 "--fault-magnitude", "5.0"]) == 0
    assert "1 joints x 500 samples" in capsys.readouterr().out
    rec = read_mcap(tmp_path / "r.mcap")
    assert rec.joints["sea_joint"].t[0] == pytest.approx(1000.0)
    assert main(["record", str(tmp_path / "r.csv"), "--duration-s", "0.5"]) == 0
    assert read_csv(tmp_path / "r.csv").joints["sea_joint"].t.size == 500


@pytest.mark.parametrize("args, match", [
    (["--fault-sensor", "tau_sea", "--fault-kind", "nope"], r"--fault-kind must be one of"),
    (["--params", "/nonexistent.yaml"], r"cannot read parameter file"),
])
def test_record_refuses_bad_options_and_writes_nothing(tmp_path, capsys, args, match):
    out = tmp_path / "r.mcap"
    assert main(["record", str(out), "--duration-s", "0.1", *args]) == 2
    assert re.search(match, capsys.readouterr().err)
    assert not out.exists() and not (tmp_path / "r.mcap.partial").exists()


@pytest.mark.parametrize("frame_id, names, vel", [
    ("", ["a"], []), ("base", ["ab", "joint_7"], [1.5, -2.0]),
    ("xyz", ["abc", "d", "efgh"], [0.1, 0.2, 0.3])])
def test_fast_decoder_agrees_with_the_generic_one(tmp_path, frame_id, names, vel):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    from mcap_ros2.writer import Writer

    from sea_diagnostics.io.cdr import JOINT_STATE, JOINT_STATE_DEFINITION, decode_joint_state
    path = tmp_path / "m.mcap"
    n = len(names)
    with open(path, "wb") as f:
        w = Writer(f)
        schema = w.register_msgdef(JOINT_STATE, JOINT_STATE_DEFINITION)
        w.write_message("/x", schema, {"header": {"stamp": {"sec": 12, "nanosec": 345},
                                                  "frame_id": frame_id}, "name": names,
                                       "position": [float(k) for k in range(n)],
                                       "velocity": vel, "effort": [9.0] * n}, log_time=1)
        w.finish()
    with open(path, "rb") as f:
        (_, _, raw, generic), = make_reader(f, decoder_factories=[DecoderFactory()]) \
            .iter_decoded_messages()
    stamp, got_names, pos, v, eff = decode_joint_state(raw.data)
    assert stamp == 12_000_000_345 and got_names == list(generic.name)
    np.testing.assert_array_equal(pos, generic.position)
    np.testing.assert_array_equal(v, generic.velocity)
    np.testing.assert_array_equal(eff, generic.effort)


# ------------------------------------------------------------- bulk chunk reader vs mcap reader


def _streamed(path):
    from sea_diagnostics.io.mcap_files import _join_blocks, _streamed_blocks
    with open(path, "rb") as f:
        return _join_blocks([b for batch, _ in _streamed_blocks(f, path) for b in batch])


def _assert_same(a, b):
    assert list(a.joints) == list(b.joints)
    for n in a.joints:
        np.testing.assert_array_equal(a.joints[n].t, b.joints[n].t)
        assert a.joints[n].signals.keys() == b.joints[n].signals.keys()
        for s in a.joints[n].signals:
            np.testing.assert_array_equal(a.joints[n].signals[s], b.joints[n].signals[s])


def test_bulk_reader_equals_the_mcap_reader_and_the_file_decodes_generically(
        tmp_path, recording):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    path = tmp_path / "r.mcap"
    write_mcap(path, recording)
    _assert_same(read_mcap(path), _streamed(path))
    # what ros2 bag / mcap-ros2-support make of the file: the same values
    j = recording.joints["sea_joint"]
    with open(path, "rb") as f:
        msgs = [(c.topic, m) for _, c, _, m in make_reader(
            f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                topics=["/sea_torque"])]
    assert len(msgs) == j.t.size
    assert [m.name for _, m in msgs[:1]] == [["sea_joint"]]
    np.testing.assert_array_equal([m.effort[0] for _, m in msgs], j.signals["tau_sea"])


def _write_ros2(path, frames, compression):
    """
    Write ``frames`` to an MCAP with mcap-ros2-support's own writer (small chunks).

    For ``compression`` None, write instead an unchunked one without a chunk index, with
    mcap's writer. ``frames`` are (topic, stamp_ns, names, position, velocity, effort).
    """
    from mcap.writer import CompressionType
    from mcap.writer import Writer as McapWriter
    from mcap_ros2.writer import Writer

    from sea_diagnostics.io.cdr import JOINT_STATE, JOINT_STATE_DEFINITION, encode_joint_state
    with open(path, "wb") as f:
        if compression is None:
            w = McapWriter(f, use_chunking=False)
            w.start("ros2", "test")
            sid = w.register_schema(JOINT_STATE, "ros2msg", JOINT_STATE_DEFINITION.encode())
            cids = {}
            for topic, ns, names, pos, vel, eff in frames:
                cid = cids.setdefault(topic, w.register_channel(topic, "cdr", sid))
                w.add_message(cid, ns, encode_joint_state(ns, names, {
                    "position": pos, "velocity": vel, "effort": eff}), ns)
            w.finish()
            return
        w = Writer(f, chunk_size=4096, compression=getattr(CompressionType, compression))
        schema = w.register_msgdef(JOINT_STATE, JOINT_STATE_DEFINITION)
        for topic, ns, names, pos, vel, eff in frames:
            w.write_message(topic, schema, {
                "header": {"stamp": {"sec": ns // 10**9, "nanosec": ns % 10**9},
                           "frame_id": "base"}, "name": names, "position": pos,
                "velocity": vel, "effort": eff}, log_time=ns, publish_time=ns)
        w.finish()


def _frames(n=300):
    """
    Two joints; names change order at k = 100 and a third joint joins at k = 200.

    The torque topic skips every 7th stamp.
    """
    out = []
    for k in range(n):
        ns = 5 * 10**9 + k * 10**6
        names = ["a", "b"] if k < 100 else (["b", "a"] if k < 200 else ["b", "a", "c"])
        vals = {"a": k * 1.0, "b": -k * 1.0, "c": 0.5 * k}
        v = [vals[x] for x in names]
        out += [("/joint_states", ns, names, v, [], []),
                ("/motor_states", ns, names, [x * 100 for x in v], [x * 2 for x in v], []),
                ("/motor_current", ns, names, [], [], [x + 1 for x in v]),
                ("/motor_voltage", ns, names, [], [], [x + 2 for x in v])]
        if k % 7:
            out.append(("/sea_torque", ns, names, [], [], [x + 3 for x in v]))
    return out


@pytest.mark.parametrize("compression", ["ZSTD", "LZ4", "NONE", None])
def test_bulk_reader_on_files_of_the_ros2_writer(tmp_path, compression):
    path = tmp_path / "w.mcap"
    _write_ros2(path, _frames(), compression)
    rec = read_mcap(path)
    _assert_same(rec, _streamed(path))
    a = rec.joints["a"]
    assert a.t.size == 300
    np.testing.assert_array_equal(a.signals["theta_l"], np.arange(300.0))
    np.testing.assert_array_equal(a.signals["dtheta_m"], 2.0 * np.arange(300.0))
    tau = a.signals["tau_sea"]
    assert np.isnan(tau[::7]).all() and (tau[1::7] == np.arange(1, 300, 7) + 3.0).all()
    c = rec.joints["c"]
    assert c.t.size == 100 and c.t[0] == pytest.approx(5.2)


def test_corrupt_chunk_with_intact_index(tmp_path, recording):
    path = tmp_path / "r.mcap"
    write_mcap(path, recording)
    data = bytearray(path.read_bytes())
    mid = len(data) // 3
    data[mid:mid + 64] = bytes(64)
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(RecordingError, match=r"bad\.mcap: not a readable MCAP file"):
        read_mcap(bad)


@pytest.mark.parametrize("compression", ["ZSTD", None])
def test_repeated_and_out_of_order_stamps(tmp_path, compression):
    # /joint_states: stamp 3 comes twice (the second reading wins) and stamp 1 comes last
    frames = _frames(6)
    js = [f for f in frames if f[0] == "/joint_states"]
    rest = [f for f in frames if f[0] != "/joint_states"]
    t3 = js[3]
    again = (t3[0], t3[1], t3[2], [99.0, -99.0], [], [])
    reordered = [js[0], js[2], js[3], again, js[4], js[5], js[1]]
    path = tmp_path / "o.mcap"
    _write_ros2(path, rest + reordered, compression)
    rec = read_mcap(path)
    _assert_same(rec, _streamed(path))
    np.testing.assert_array_equal(rec.joints["a"].signals["theta_l"], [0, 1, 2, 99, 4, 5])
    assert (np.diff(rec.joints["a"].t) > 0).all()


def test_chunks_without_message_indexes_and_varying_array_sizes(tmp_path):
    # ros2 bag's noMessageIndex: chunk indexes but no message indexes -> the mcap reader path
    from mcap.writer import IndexType
    from mcap.writer import Writer as McapWriter

    from sea_diagnostics.io.cdr import JOINT_STATE, JOINT_STATE_DEFINITION, encode_joint_state
    path = tmp_path / "nomi.mcap"
    with open(path, "wb") as f:
        w = McapWriter(f, index_types=IndexType.CHUNK)
        w.start("ros2", "test")
        sid = w.register_schema(JOINT_STATE, "ros2msg", JOINT_STATE_DEFINITION.encode())
        cids = {}
        for topic, ns, names, pos, vel, eff in _frames(50):
            if topic == "/motor_states" and (ns // 10**6) % 2:
                vel = []  # every other message without the velocity array
            cid = cids.setdefault(topic, w.register_channel(topic, "cdr", sid))
            w.add_message(cid, ns, encode_joint_state(ns, names, {
                "position": pos, "velocity": vel, "effort": eff}), ns)
        w.finish()
    rec = read_mcap(path)
    _assert_same(rec, _streamed(path))
    a = rec.joints["a"]
    assert a.t.size == 50 and np.isfinite(a.signals["dtheta_m"]).sum() == 25
    # the same file through the bulk path (message indexes on) gives the same
    path2 = tmp_path / "mi.mcap"
    with open(path2, "wb") as f:
        w = McapWriter(f)
        w.start("ros2", "test")
        sid = w.register_schema(JOINT_STATE, "ros2msg", JOINT_STATE_DEFINITION.encode())
        cids = {}
        for topic, ns, names, pos, vel, eff in _frames(50):
            if topic == "/motor_states" and (ns // 10**6) % 2:
                vel = []
            cid = cids.setdefault(topic, w.register_channel(topic, "cdr", sid))
            w.add_message(cid, ns, encode_joint_state(ns, names, {
                "position": pos, "velocity": vel, "effort": eff}), ns)
        w.finish()
    _assert_same(read_mcap(path2), rec)


def test_record_refuses_an_unwritable_output_and_writes_an_empty_recording(tmp_path, capsys):
    assert main(["record", str(tmp_path / "no" / "r.mcap"), "--duration-s", "0.1"]) == 2
    err = capsys.readouterr().err
    assert "r.mcap: cannot write: No such file or directory" in err and "Traceback" not in err
    assert main(["record", str(tmp_path / "empty.mcap"), "--duration-s", "0"]) == 0
    assert "1 joints x 0 samples" in capsys.readouterr().out


def test_a_message_index_pointing_outside_its_chunk(tmp_path, recording):
    import struct

    from mcap.reader import make_reader
    path = tmp_path / "r.mcap"
    write_mcap(path, recording)
    with open(path, "rb") as f:
        ci = make_reader(f).get_summary().chunk_indexes[0]
    at = next(iter(ci.message_index_offsets.values()))
    data = bytearray(path.read_bytes())
    # MessageIndex: opcode, u64 length, u16 channel, u32 byte count, then (time, offset) pairs
    struct.pack_into("<Q", data, at + 15 + 8, 1 << 40)
    bad = tmp_path / "badindex.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(RecordingError, match=r"badindex\.mcap: not a readable MCAP file .*"
                                             r"outside its chunk"):
        read_mcap(bad)


# ------------------------------------------------------------------------------ blocks


def _in_order(blocks):
    """Check that each joint's blocks follow one another; return them put end to end."""
    from sea_diagnostics.io.recording import concatenate
    last = {}
    for b in blocks:
        for n, r in b.joints.items():
            assert r.t.size and (np.diff(r.t) > 0).all()
            assert r.t[0] > last.get(n, -np.inf)
            last[n] = r.t[-1]
    return concatenate(blocks)


@pytest.mark.parametrize("compression", ["ZSTD", None])
def test_the_blocks_of_an_mcap_put_end_to_end_are_the_recording(tmp_path, compression):
    from sea_diagnostics.io.mcap_files import iter_mcap
    # /sea_torque written 0.3 s (300 stamps) behind the others in the file: the blocks wait
    # for it
    frames = _frames(2000)
    tau = [f for f in frames if f[0] == "/sea_torque"]
    rest = [f for f in frames if f[0] != "/sea_torque"]
    ordered = []
    for k in range(0, len(rest), 4):
        ordered += rest[k:k + 4]
        ordered += [f for f in tau if f[1] == rest[k][1] - 300 * 10**6]
    ordered += [f for f in tau if f[1] > rest[-1][1] - 300 * 10**6]
    path = tmp_path / "lag.mcap"
    _write_ros2(path, ordered, compression)
    notes = []
    blocks = list(iter_mcap(path, block_samples=150, notes=notes))
    assert notes == []
    assert len(blocks) > (5 if compression else 0)
    _assert_same(_in_order(blocks), read_mcap(path))


def test_a_message_later_than_the_reorder_window_is_left_out_and_counted(tmp_path):
    from sea_diagnostics.io.mcap_files import REORDER_S, iter_mcap
    from sea_diagnostics.io.recording import concatenate
    frames = _frames(3000)
    late = next(f for f in frames if f[0] == "/joint_states" and f[1] == 5 * 10**9 + 10**6)
    frames.remove(late)
    frames.append(late)  # 3 s later in the file than its stamp's others: > REORDER_S
    assert REORDER_S < 2.9
    path = tmp_path / "late.mcap"
    _write_ros2(path, frames, "ZSTD")
    notes = []
    a = concatenate(iter_mcap(path, block_samples=100, notes=notes)).joints["a"]
    assert notes == [f"{path}: 1 messages came after stamps later than theirs had been "
                     f"joined (more than 1 s out of order, or behind a topic that held the "
                     f"others back), and were left out"]
    assert np.isnan(a.signals["theta_l"][1]) and a.signals["tau_sea"][1] == 4.0
    assert read_mcap(path).joints["a"].signals["theta_l"][1] == 1.0  # whole: joined


def test_a_truncated_mcap_hands_out_what_it_holds_then_says_how_far_it_read(
        tmp_path, monitor_config, capsys):
    from sea_diagnostics.io.mcap_files import iter_mcap
    good = tmp_path / "r.mcap"
    assert main(["record", str(good), "--duration-s", "20"]) == 0
    data = good.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 6 // 10])
    got = []
    with pytest.raises(RecordingError, match=r"cut\.mcap: truncated: the file ends at byte "
                                             r"\d+ inside a record \(.*\); read \d+ messages "
                                             r"before it, stamps up to 10\d\d\.\d+ s on every "
                                             r"topic"):
        for b in iter_mcap(cut):
            got.append(b)
    part = _in_order(got).joints["sea_joint"]
    whole = read_mcap(good).joints["sea_joint"]
    assert 8000 < part.t.size < 14000
    np.testing.assert_array_equal(part.t, whole.t[:part.t.size])
    np.testing.assert_array_equal(part.signals["tau_sea"],
                                  whole.signals["tau_sea"][:part.t.size])
    # analyze reports what it read, marked incomplete, exit 2
    params = str(CONFIG / "paper_monitor.yaml")
    capsys.readouterr()
    assert main(["analyze", str(cut), "--params", params]) == 2
    out, err = capsys.readouterr()
    assert "healthy: no constraint raised a fault" in out
    assert "INCOMPLETE: " in out and "cut.mcap: truncated: the file ends at" in err
    assert re.search(rf"analysed: sea_joint {part.t.size} samples, 1000\.000 to "
                     rf"10\d\d\.\d+ s", out)
    # with others: counted apart from the bad inputs
    assert main(["analyze", str(good), str(cut), "--params", params, "--jobs", "1"]) == 2
    out, err = capsys.readouterr()
    assert out.rstrip().endswith("2 recordings: 1 healthy, 0 with a fault, 0 not analysed (bad "
                                 "input), 1 analysed only up to damage in the file")
    assert "error: " in err and "cut.mcap: truncated" in err


def test_the_blocks_of_a_csv_are_the_recording_and_a_bad_row_comes_after_them(tmp_path,
                                                                              recording):
    from sea_diagnostics.io.csv_files import iter_csv
    two = Recording({"a": recording.joints["sea_joint"], "b": recording.joints["sea_joint"]})
    path = tmp_path / "r.csv"
    write_csv(path, two)
    blocks = list(iter_csv(path, block_rows=333))
    assert len(blocks) == -(-4000 // 333)
    _assert_same(_in_order(blocks), read_csv(path))
    with open(path, "a") as f:
        f.write("1.0,a,1,2\n")
    got = iter_csv(path, block_rows=1000)
    assert [next(got).joints["a"].t.size for _ in range(2)] == [1000, 1000]
    with pytest.raises(RecordingError, match=r"r\.csv:4002: 4 columns, expected 8"):
        list(got)


def test_a_stamp_far_ahead_holds_nothing_back_and_a_lagging_topic_is_held_by_count(
        tmp_path, monkeypatch):
    from sea_diagnostics.io import mcap_files
    from sea_diagnostics.io.mcap_files import iter_mcap
    # one torque message stamped 10^6 s ahead, in the middle of the file: the blocks are the
    # recording read whole (that stamp too, at its end)
    frames = _frames(3000)
    at = len(frames) // 2
    frames.insert(at, ("/sea_torque", 10**15, ["a", "b"], [], [], [7.0, 7.0]))
    path = tmp_path / "ahead.mcap"
    _write_ros2(path, frames, "ZSTD")
    notes = []
    _assert_same(_in_order(list(iter_mcap(path, block_samples=100, notes=notes))),
                 read_mcap(path))
    assert notes == []
    # a topic 500 stamps behind the others, holding at most 200: held by count, its
    # messages behind the hold left out and counted
    monkeypatch.setattr(mcap_files, "HOLD_STAMPS", 200)
    frames = _frames(2000)
    volt = [f for f in frames if f[0] == "/motor_voltage"]
    rest = [f for f in frames if f[0] != "/motor_voltage"]
    lagging = []
    for f in rest:
        lagging.append(f)
        lagging += [v for v in volt if f[0] == "/joint_states" and v[1] == f[1] - 500 * 10**6]
    lagging += volt[-500:]
    path = tmp_path / "lag.mcap"
    _write_ros2(path, lagging, "ZSTD")
    notes = []
    a = _in_order(list(iter_mcap(path, block_samples=100, notes=notes))).joints["a"]
    assert len(notes) == 1 and "messages came after stamps later than theirs" in notes[0]
    late = int(notes[0].split(": ")[1].split(" ")[0])
    v = a.signals["v_m"]
    assert np.isfinite(a.signals["theta_l"]).all() and a.t.size == 2000
    assert late == np.count_nonzero(np.isnan(v)) and 1000 < late < 1900
    assert np.isfinite(v[-100:]).all()  # behind the last stamps nothing held back


def test_damage_keeps_the_notes_and_a_missing_topic_is_no_damage(tmp_path):
    from sea_diagnostics.io.mcap_files import iter_mcap
    from sea_diagnostics.io.recording import RecordingDamage
    # (8,000 stamps: the file without its summary is read in batches of 16,384 messages)
    frames = _frames(8000)
    late = next(f for f in frames if f[0] == "/joint_states" and f[1] == 5 * 10**9 + 10**6)
    frames.remove(late)
    frames.insert(len(frames) // 2, late)
    path = tmp_path / "late.mcap"
    _write_ros2(path, frames, "ZSTD")
    data = path.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:len(data) * 3 // 4])
    notes = []
    with pytest.raises(RecordingDamage, match=r"cut\.mcap: truncated"):
        list(iter_mcap(cut, block_samples=100, notes=notes))
    assert len(notes) == 1 and notes[0].startswith(f"{cut}: 1 messages came after")
    # a file without chunk indexes and without /motor_voltage: the blocks, then a plain error
    unchunked = tmp_path / "nov.mcap"
    _write_ros2(unchunked, [f for f in _frames(300) if f[0] != "/motor_voltage"], None)
    with pytest.raises(RecordingError, match=r"nov\.mcap: no messages on /motor_voltage") as e:
        list(iter_mcap(unchunked, block_samples=50))
    assert not isinstance(e.value, RecordingDamage)


def test_a_corrupt_chunk_in_a_file_without_its_summary_is_a_clear_error(tmp_path, recording):
    from mcap.reader import make_reader
    good = tmp_path / "r.mcap"
    write_mcap(good, recording)
    with open(good, "rb") as f:
        ci = make_reader(f).get_summary().chunk_indexes[0]
    data = bytearray(good.read_bytes()[:-2000])  # no summary: read from the start
    mid = ci.chunk_start_offset + ci.chunk_length // 2
    data[mid:mid + 64] = bytes(64)  # the first chunk's compressed records
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    with pytest.raises(RecordingError, match=r"bad\.mcap: not a readable MCAP file "
                                             r"\(ZstdError: "):
        read_mcap(bad)


def test_a_csv_stamp_that_is_not_finite_names_its_line(tmp_path):
    from sea_diagnostics.io.recording import RecordingDamage
    path = tmp_path / "inf.csv"
    path.write_text("t,joint,theta_m,dtheta_m,theta_l,tau_sea,i_m,v_m\n"
                    "0.0,a,1,,1,1,1,1\ninf,a,1,,1,1,1,1\n")
    with pytest.raises(RecordingDamage, match=r"inf\.csv:3: the stamp t must be a finite "
                                              r"number of seconds, got 'inf'"):
        read_csv(path)


def test_a_csv_damaged_part_way_hands_out_every_row_before_the_damage(tmp_path, recording):
    from sea_diagnostics.io.csv_files import iter_csv
    from sea_diagnostics.io.recording import RecordingDamage, concatenate
    path = tmp_path / "r.csv"
    write_csv(path, recording)
    lines = path.read_bytes().split(b"\n")
    for name, bad, match in (("row.csv", b"1.0,sea_joint,x", r"row\.csv:1202: 3 columns"),
                             ("bytes.csv", b"\xff\xfe", r"bytes\.csv: not UTF-8 text after "
                                                        r"line \d+")):
        damaged = tmp_path / name
        damaged.write_bytes(b"\n".join(lines[:1201] + [bad] + lines[1201:]))
        got = []
        with pytest.raises(RecordingDamage, match=match):
            for b in iter_csv(damaged, block_rows=500):
                got.append(b)
        n = concatenate(got).joints["sea_joint"].t.size
        # every row before the bad one (a decoding error loses at most the text buffer's)
        assert n == 1200 if name == "row.csv" else 1000 <= n <= 1200
