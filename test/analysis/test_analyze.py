"""analyze: the monitor's pipeline over recordings; same answers as streaming; bad input."""
import copy
import dataclasses
import math

import numpy as np
import pytest
import yaml

from sea_diagnostics.analysis.analyze import analyze
from sea_diagnostics.app.cli import main
from sea_diagnostics.core.monitor import JointMonitor
from sea_diagnostics.io.formats import read_recording
from sea_diagnostics.io.recording import RecordingError

from conftest import CONFIG
from rounding import assert_close

PARAMS = str(CONFIG / "paper_monitor.yaml")


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("rec")
    assert main(["record", str(d / "healthy.mcap"), "--duration-s", "4"]) == 0
    assert main(["record", str(d / "bias.csv"), "--duration-s", "4", "--fault-sensor",
                 "tau_sea", "--fault-start-s", "3", "--fault-magnitude", "15"]) == 0
    return d


def test_healthy_recording_exits_0(files, capsys):
    assert main(["analyze", str(files / "healthy.mcap"), "--params", PARAMS]) == 0
    assert "healthy: no constraint raised a fault" in capsys.readouterr().out


def test_fault_exits_1_with_plots(files, capsys, tmp_path):
    assert main(["analyze", str(files / "bias.csv"), "--params", PARAMS, "--plots",
                 str(tmp_path)]) == 1
    out = capsys.readouterr().out
    assert "| sea_joint | torsional_spring | FAULT | 1003.0" in out
    assert "2 of 3 constraints raised a fault" in out
    assert "| joint | suspects | since [s] |" in out and "| sea_joint | tau_sea | 1003.0" in out
    assert (tmp_path / "sea_joint.png").stat().st_size > 10_000


def test_analyze_gives_the_streaming_answers(files, monitor_config):
    rec = read_recording(files / "bias.csv")
    reports, outputs = analyze(rec, monitor_config)
    j = rec.joints["sea_joint"]
    jm = JointMonitor(monitor_config.joints[0], monitor_config.settings)
    steps = [jm.step(float(t), {k: float(v[i]) for k, v in j.signals.items()})
             for i, t in enumerate(j.t)]
    t, outs = outputs["sea_joint"]
    for r in reports:
        e = np.array([s[r.constraint][1] for s in steps])
        assert_close(e, outs[r.constraint].e)
        streamed = jm.channels[r.constraint].state.detection_s
        assert (math.isnan(streamed) and not r.fault) or streamed == r.detection_s


def test_the_reports_are_the_same_in_blocks_of_any_size_and_without_the_outputs(
        files, monitor_config, monkeypatch):
    from sea_diagnostics.analysis import analyze as module
    rec = read_recording(files / "bias.csv")
    whole, outputs = analyze(rec, monitor_config)
    assert set(outputs) == {"sea_joint"}
    for block in (1, 777, 4096):  # (4,000 samples: one block, and blocks across the fault)
        monkeypatch.setattr(module, "BLOCK_SAMPLES", block if block > 1 else 1 << 20)
        reports, kept = analyze(rec, monitor_config, keep_outputs=block != 777)
        # the same, to the filters' rounding across blocks (NaN as NaN)
        for got, want in zip(reports, whole, strict=True):
            for f in dataclasses.fields(want):
                g, w = getattr(got, f.name), getattr(want, f.name)
                if isinstance(w, float):
                    assert g == pytest.approx(w, rel=1e-9, nan_ok=True), f.name
                else:
                    assert g == w, f.name
        assert bool(kept) == (block != 777)
        if kept:
            for c, o in kept["sea_joint"][1].items():
                assert_close(o.e, outputs["sea_joint"][1][c].e)
    faulted = [r for r in whole if r.fault]
    assert faulted and all(r.suspects == ("tau_sea",) for r in whole)


def _same_reports(got, want):
    """Assert the reports are the same, to the filters' rounding across blocks (NaN as NaN)."""
    for g_r, w_r in zip(got, want, strict=True):
        for f in dataclasses.fields(w_r):
            g, w = getattr(g_r, f.name), getattr(w_r, f.name)
            assert g == (pytest.approx(w, rel=1e-9, nan_ok=True) if isinstance(w, float)
                         else w), f.name


@pytest.mark.parametrize("name", ["bias.csv", "healthy.mcap"])
def test_the_recording_read_block_by_block_gives_the_reports_of_it_read_whole(
        files, monitor_config, name):
    from sea_diagnostics.analysis.analyze import analyze_blocks
    from sea_diagnostics.io.csv_files import iter_csv
    from sea_diagnostics.io.mcap_files import iter_mcap
    path = files / name
    whole, _ = analyze(read_recording(path), monitor_config)
    blocks = (iter_csv(path, block_rows=501) if name.endswith(".csv")
              else iter_mcap(path, block_samples=300))
    done = analyze_blocks(blocks, monitor_config, str(path), columns=50)
    _same_reports(done.reports, whole)
    assert not done.incomplete and done.notes == [] and done.outputs == {}
    n, first, last = done.analysed["sea_joint"]
    assert n == 4000 and (first, last) == pytest.approx((1000.0, 1003.999))
    t, lo, hi = done.envelopes["sea_joint"].columns()
    assert 50 <= t.size <= 100 and set(lo) == {f"{k}:{c}" for k in ("e", "limit")
                                               for c in ("torsional_spring", "joint_dynamics",
                                                         "electrical_motor")}
    peak = next(r.peak for r in whole if r.constraint == "joint_dynamics")
    assert np.nanmax(hi["e:joint_dynamics"]) >= peak


def test_a_joint_seen_late_and_an_unknown_one(files, monitor_config):
    from sea_diagnostics.analysis.analyze import analyze_blocks
    from sea_diagnostics.io.recording import JointRecord, Recording
    rec = read_recording(files / "bias.csv").joints["sea_joint"]
    half = [JointRecord(rec.t[s], {k: v[s] for k, v in rec.signals.items()})
            for s in (slice(0, 2000), slice(2000, None))]
    # a block without the joint, then its two halves: the same reports
    done = analyze_blocks([Recording({}), Recording({"sea_joint": half[0]}),
                           Recording({"sea_joint": half[1]})], monitor_config)
    _same_reports(done.reports, analyze(Recording({"sea_joint": rec}), monitor_config)[0])
    with pytest.raises(RecordingError, match=r"r: joints elbow are not in the parameters "
                                             r"\(joints: sea_joint\)"):
        analyze_blocks([Recording({"sea_joint": half[0]}), Recording({"elbow": half[1]})],
                       monitor_config, "r")
    with pytest.raises(ValueError, match=r"resample must be one of auto, on, off, got 'yes'"):
        analyze_blocks([], monitor_config, resample="yes")


def test_a_signal_missing_from_the_first_block_is_looked_for_in_the_first_blocks(
        files, monitor_config):
    from sea_diagnostics.analysis.analyze import analyze_blocks
    from sea_diagnostics.io.recording import JointRecord, Recording
    rec = read_recording(files / "bias.csv").joints["sea_joint"]
    first = JointRecord(rec.t[:500], {k: v[:500] for k, v in rec.signals.items() if k != "v_m"})
    rest = JointRecord(rec.t[500:], {k: v[500:] for k, v in rec.signals.items()})
    done = analyze_blocks([Recording({"sea_joint": first}), Recording({"sea_joint": rest})],
                          monitor_config)
    filled = dict(rec.signals,
                  v_m=np.concatenate([np.full(500, np.nan), rec.signals["v_m"][500:]]))
    _same_reports(done.reports,
                  analyze(Recording({"sea_joint": JointRecord(rec.t, filled)}), monitor_config)[0])
    # a signal none of them holds is the error it was
    no_v = JointRecord(rec.t, {k: v for k, v in rec.signals.items() if k != "v_m"})
    with pytest.raises(RecordingError, match=r"r: joint sea_joint has no v_m"):
        analyze_blocks([Recording({"sea_joint": no_v})], monitor_config, "r")


def test_a_stamp_that_goes_back_after_the_timing_was_judged_is_left_out_of_the_resampling(
        monitor_config, monkeypatch):
    from sea_diagnostics.analysis import analyze as module
    from sea_diagnostics.analysis.analyze import analyze_blocks
    from sea_diagnostics.io.recording import JointRecord, Recording
    monkeypatch.setattr(module, "TIMING_SAMPLES", 1000)
    rng = np.random.default_rng(8)
    t = 1000.0 + np.cumsum(rng.uniform(0.0007, 0.0035, 3000))  # fits no 1 kHz grid
    t[2500] = t[2499]  # a repeated stamp, after the first 1,000
    x = np.sin(t)
    rec = JointRecord(t, {s: x for s in ("theta_m", "theta_l", "tau_sea", "i_m", "v_m")})
    blocks = [Recording({"sea_joint": JointRecord(
        t[a:a + 700], {k: v[a:a + 700] for k, v in rec.signals.items()})})
        for a in range(0, 3000, 700)]
    done = analyze_blocks(blocks, monitor_config, "r")
    (note,) = done.notes
    assert "stamps fit no 1000 Hz grid" in note and note.endswith(
        "; 1 sample whose stamps did not increase left out")
    # the grid's points from the first stamp to the last, none lost
    grid = int(np.floor(t[-1] * 1000.0)) - int(np.ceil(t[0] * 1000.0)) + 1
    assert done.analysed["sea_joint"][0] == grid


def test_unknown_and_missing_joints_are_clear_errors(files, tmp_path, capsys):
    doc = yaml.safe_load(open(PARAMS))
    p = doc["sea_monitor"]["ros__parameters"]
    p["elbow"] = copy.deepcopy(p.pop("sea_joint"))
    p["joints"] = ["elbow"]
    other = tmp_path / "elbow.yaml"
    other.write_text(yaml.safe_dump(doc))
    assert main(["analyze", str(files / "healthy.mcap"), "--params", str(other)]) == 2
    err = capsys.readouterr().err
    assert "healthy.mcap: joints sea_joint are not in the parameters (joints: elbow)" in err
    assert "Traceback" not in err


def test_missing_joint_and_signal(monitor_config):
    from sea_diagnostics.io.recording import JointRecord, Recording
    with pytest.raises(RecordingError, match=r"r: joint sea_joint of the parameters is not in "
                                             r"the recording"):
        analyze(Recording({}), monitor_config, source="r")
    rec = Recording({"sea_joint": JointRecord(t=np.arange(3) * 1e-3, signals={
        "theta_m": np.zeros(3), "theta_l": np.zeros(3)})})
    with pytest.raises(RecordingError, match=r"r: joint sea_joint has no tau_sea, i_m, v_m"):
        analyze(rec, monitor_config, source="r")


def test_bad_recording_file_is_exit_2(tmp_path, capsys):
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap file at all")
    assert main(["analyze", str(junk), "--params", PARAMS]) == 2
    assert "junk.mcap: not a readable MCAP file" in capsys.readouterr().err
