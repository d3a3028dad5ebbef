"""
Irregularly sampled recordings through ``calibrate`` and ``analyze`` (issue 15, part 2).

One run of the paper's plant is simulated at 5 kHz and logged twice: every fifth sample (a
1 kHz driver) and at the times of an irregular logger (about 550 Hz, intervals 0.7-16 ms,
200 ms pauses; ``sim.timing.irregular_stamps``), each reading at its own stamp. Whatever
differs between the two answers is the sampling's doing.
"""
import dataclasses

import numpy as np
import pytest
import yaml

import sea_diagnostics as sd
from conftest import CONFIG
from sea_diagnostics.analysis.analyze import analyze, on_grid
from sea_diagnostics.app.cli import main
from sea_diagnostics.core.params import MonitorConfig
from sea_diagnostics.io.formats import write_recording
from sea_diagnostics.io.param_files import load_node_parameters
from sea_diagnostics.io.recording import JointRecord, Recording
from sea_diagnostics.sim.faults import FaultSpec
from sea_diagnostics.sim.timing import irregular_picks

FINE = 5


def _logged(seed: int, duration_s: float, fault=FaultSpec()) -> tuple:
    """Return (regular, irregular) recordings of one run."""
    sim = sd.load_simulation_config(sd.config_dir() / "paper_simulator.yaml")
    sim = dataclasses.replace(
        sim, rate_hz=1000.0 * FINE, internal_rate_hz=1000.0 * FINE, seed=seed,
        joints=tuple(dataclasses.replace(j, fault=fault) for j in sim.joints))
    c = sd.Simulation(sim).run(duration_s)["sea_joint"]
    picks = irregular_picks(c.t.size, 1000.0 * FINE, np.random.default_rng(seed))
    return tuple(Recording({"sea_joint": JointRecord(
        1000.0 + c.t[i], {k: v[i] for k, v in c.measured.items()})})
        for i in (slice(None, None, FINE), picks))


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("irregular")
    for name, rec in zip(("regular", "irregular"), _logged(41, 60.0)):
        write_recording(d / f"{name}.csv", rec)
    fault = FaultSpec("tau_sea", "bias", 10.0, 3.0)
    for name, rec in zip(("regular_fault", "irregular_fault"), _logged(42, 16.0, fault)):
        write_recording(d / f"{name}.mcap", rec)
    return d


@pytest.fixture(scope="module")
def calibrated(logs):
    """Each log calibrated, with the paper's filter and, as ``signed_<log>``, the signed one."""
    doc = yaml.safe_load((CONFIG / "paper_monitor.yaml").read_text(encoding="utf-8"))
    doc["sea_monitor"]["ros__parameters"]["filter"]["mode"] = "filter_then_abs"
    (logs / "signed.yaml").write_text(yaml.safe_dump(doc), encoding="utf-8")
    out = {}
    for name in ("regular", "irregular"):
        for prefix, params in (("", []), ("signed_", ["--params", str(logs / "signed.yaml")])):
            path = logs / f"{prefix}{name}.yaml"
            assert main(["calibrate", str(logs / f"{name}.csv"), "--out", str(path), "--fix",
                         "inductance", *params]) == 0
            out[prefix + name] = path
    return out


def test_without_resampling_an_irregular_log_cannot_be_calibrated(logs, tmp_path, capsys):
    out = tmp_path / "j.yaml"
    assert main(["calibrate", str(logs / "irregular.csv"), "--out", str(out), "--fix",
                 "inductance", "--resample", "off"]) == 2
    assert "s of finite, gap-free data" in capsys.readouterr().err
    assert not out.exists()


def test_calibrate_resamples_an_irregular_log_and_says_so(logs, calibrated, capsys):
    assert main(["calibrate", str(logs / "irregular.csv"), "--out",
                 str(logs / "again.yaml"), "--fix", "inductance"]) == 0
    text = capsys.readouterr().out
    assert "stamps fit no 1000 Hz grid" in text and "resampled onto 1000 Hz" in text
    assert "left as gaps" in text and "filter.mode filter_then_abs would filter out" in text
    # a regular log is left as it is
    assert main(["calibrate", str(logs / "regular.csv"), "--out", str(logs / "again.yaml"),
                 "--fix", "inductance"]) == 0
    assert "Resampled" not in capsys.readouterr().out


def test_the_irregular_calibration_agrees_with_the_regular_within_its_intervals(
        logs, calibrated, capsys):
    """Every identified parameter within the two 95 % intervals combined."""
    opts = sd.CalibrationOptions(fixed=("inductance",))
    config = sd.load_monitor_config(sd.config_dir() / "paper_monitor.yaml")
    fits = {}
    for name in ("regular", "irregular"):
        rec = sd.read_recording(logs / f"{name}.csv")
        (res,) = sd.calibrate([(name, rec)], config, opts)
        fits[name] = {p: e for f in res.fits.values() for p, e in f.estimates.items()
                      if not e.fixed}
    assert set(fits["regular"]) == set(fits["irregular"]) and len(fits["regular"]) >= 6
    for p, reg in fits["regular"].items():
        irr = fits["irregular"][p]
        assert abs(irr.value - reg.value) <= np.hypot(irr.ci95, reg.ci95), p
        # half the readings: intervals wider, but not by more than the data lost explains
        assert reg.ci95 <= irr.ci95 * 1.25 and irr.ci95 <= 4.0 * reg.ci95, p


def test_analyze_gives_the_same_answers_on_both_logs(logs, calibrated, capsys):
    for name in ("regular", "irregular"):
        # healthy where it was calibrated
        assert main(["analyze", str(logs / f"{name}.csv"), "--params",
                     str(calibrated[name])]) == 0, capsys.readouterr()
    detected = {}
    for name in ("regular", "irregular", "signed_regular", "signed_irregular"):
        config = MonitorConfig.from_mapping(load_node_parameters(calibrated[name],
                                                                 "sea_monitor"))
        notes = []
        log = name.removeprefix("signed_")
        reports, _ = analyze(sd.read_recording(logs / f"{log}_fault.mcap"), config,
                             notes=notes)
        assert bool(notes) == (log == "irregular")
        detected[name] = {r.constraint: r.detection_s - 1010.0 for r in reports}
    # the 3 N·m torque bias from 10 s: both logs raise the constraints it is in, within 20 ms
    # (the electrical one, which it is not in, is left out: on this run's start from rest
    # the irregular log's 10-15 ms intervals, seven in 0.12 s while the motor accelerates at
    # ~1000 rad/s², put a 0.1 V bump into its residual; docs/recordings.md, Irregular stamps)
    for c in ("torsional_spring", "joint_dynamics"):
        assert 0.0 < detected["regular"][c] < 0.5
        assert abs(detected["irregular"][c] - detected["regular"][c]) < 0.02, detected
    assert np.isnan(detected["regular"]["electrical_motor"])
    # With the signed filter, which filters out the interpolation's fast errors instead of
    # rectifying them, all three answers are the same, the electrical one included.
    for c in ("torsional_spring", "joint_dynamics"):
        assert 0.0 < detected["signed_regular"][c] < 0.5
        assert abs(detected["signed_irregular"][c] - detected["signed_regular"][c]) < 0.02
    assert np.isnan(detected["signed_regular"]["electrical_motor"])
    assert np.isnan(detected["signed_irregular"]["electrical_motor"]), detected


def test_on_grid_modes(logs):
    config = sd.load_monitor_config(sd.config_dir() / "paper_monitor.yaml")
    reg, irr = (sd.read_recording(logs / f"{n}.csv").joints["sea_joint"]
                for n in ("regular", "irregular"))
    assert on_grid(reg, config.settings, "auto", "x") == (reg, "")
    assert on_grid(irr, config.settings, "off", "x") == (irr, "")
    again, note = on_grid(reg, config.settings, "on", "x")
    assert note.startswith("x: resampling asked for: resampled onto 1000 Hz")
    assert np.array_equal(again.signals["tau_sea"], reg.signals["tau_sea"])
    with pytest.raises(ValueError, match="resample must be one of auto, on, off, got 'yes'"):
        on_grid(reg, config.settings, "yes", "x")
    with pytest.raises(sd.ParameterError, match="resample must be one of auto, on, off"):
        dataclasses.replace(sd.CalibrationOptions(), resample="never").validate(1000.0)


def test_an_irregular_log_analysed_block_by_block_is_resampled_as_when_read_whole(logs):
    """The resampler carries across blocks: the reports are those of the whole log."""
    from sea_diagnostics.analysis.analyze import analyze_blocks
    from sea_diagnostics.io.csv_files import iter_csv
    config = sd.load_monitor_config(sd.config_dir() / "paper_monitor.yaml")
    path = logs / "irregular.csv"
    notes = []
    whole, _ = analyze(sd.read_recording(path), config, str(path), notes=notes)
    done = analyze_blocks(iter_csv(path, block_rows=4099), config, str(path))
    assert done.notes == notes and len(notes) == 1 and "resampled onto 1000 Hz" in notes[0]
    for got, want in zip(done.reports, whole, strict=True):
        for f in dataclasses.fields(want):
            g, w = getattr(got, f.name), getattr(want, f.name)
            assert g == (pytest.approx(w, rel=1e-9, nan_ok=True) if isinstance(w, float)
                         else w), f.name
