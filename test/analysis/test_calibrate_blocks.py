"""calibrate block by block: the answers do not depend on the blocks, and bad input is named."""
import dataclasses
import math

import numpy as np
import pytest

from conftest import CONFIG
from sea_diagnostics.analysis import identify as ident
from sea_diagnostics.analysis import stretches
from sea_diagnostics.analysis.calibrate import CalibrationOptions, calibrate
from sea_diagnostics.analysis.spill import spill
from sea_diagnostics.app.cli import main
from sea_diagnostics.core.clock import place_on_grid
from sea_diagnostics.core.params import MonitorConfig
from sea_diagnostics.io import recording
from sea_diagnostics.io.formats import iter_recording, read_recording
from sea_diagnostics.io.param_files import load_node_parameters
from sea_diagnostics.io.recording import JointRecord, Recording, RecordingError

PARAMS = CONFIG / "paper_monitor.yaml"


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """60 s of the paper's joint and of the realistic profile's, as CSV."""
    d = tmp_path_factory.mktemp("blocks")
    assert main(["record", str(d / "paper.csv"), "--duration-s", "60"]) == 0
    assert main(["record", str(d / "real.csv"), "--duration-s", "60", "--params",
                 str(CONFIG / "realistic_simulator.yaml")]) == 0
    return d


def _config(**flat):
    return MonitorConfig.from_mapping({**load_node_parameters(PARAMS, "sea_monitor"), **flat})


def _same(a, b, rel=1e-9):
    """Two calibrations of a joint agree in every number to ``rel``."""
    def close(x, y, where):
        if dataclasses.is_dataclass(x) and not isinstance(x, type):
            for f in dataclasses.fields(x):
                close(getattr(x, f.name), getattr(y, f.name), f"{where}.{f.name}")
        elif isinstance(x, dict) or hasattr(x, "items"):
            assert list(x) == list(y), where
            for k in x:
                close(x[k], y[k], f"{where}[{k}]")
        elif isinstance(x, (tuple, list)):
            assert len(x) == len(y), where
            for k, (u, v) in enumerate(zip(x, y)):
                close(u, v, f"{where}[{k}]")
        elif isinstance(x, float):
            assert x == pytest.approx(y, rel=rel, abs=1e-300, nan_ok=True), where
        else:
            assert x == y, where
    close(a, b, "calibration")


@pytest.mark.parametrize("case", ["paper, filter_then_abs", "realistic, scaled, CUSUM"])
def test_the_calibration_does_not_depend_on_the_block_size(case, logs, monkeypatch):
    if case.startswith("paper"):
        path, config = logs / "paper.csv", _config(**{"filter.mode": "filter_then_abs"})
        options = CalibrationOptions(fixed=("inductance",))
    else:
        path, config = logs / "real.csv", _config()
        options = CalibrationOptions(fixed=("inductance",), friction=True, backlash=True,
                                     ripple_cycles_per_rev=24.0, scaled=True,
                                     evaluation="both")
    recs = [(str(path), read_recording(path))]
    whole = calibrate(recs, config, options)
    # every pass over the data (fits, spring folds, monitor, thresholds, frozen, CUSUM) in
    # blocks of 997 samples instead of 65,536: 61 blocks, each boundary somewhere else
    monkeypatch.setattr(recording, "BLOCK_SAMPLES", 997)
    small = calibrate(recs, config, options)
    assert small[0].fits and small[0].frozen and (small[0].cusum or case.startswith("paper"))
    # to rounding: the intervals' delta method differentiates by steps of 1e-6 relative,
    # which makes rounding of 1e-13 in the coefficients some 1e-7 in the intervals
    _same(whole, small, rel=1e-6)


def test_blocks_from_the_reader_give_the_calibration_of_the_whole_recording(logs, tmp_path):
    path = logs / "paper.csv"
    options = CalibrationOptions(fixed=("inductance",), split="time")
    whole = calibrate([(str(path), read_recording(path))], _config(), options)
    blocks = calibrate([(str(path), iter_recording(path))], _config(), options,
                       folder=tmp_path / "store")
    _same(whole, blocks, rel=1e-12)
    # the samples went where asked: the stamps and every signal of the joint
    assert {p.name for p in (tmp_path / "store" / "r0-j0").iterdir()} == \
        {"t.f64", "theta_m.f64", "theta_l.f64", "tau_sea.f64", "i_m.f64", "v_m.f64"}
    shipped = calibrate([(str(path), iter_recording(path))], _config(), options, ship=True)
    _same(whole, shipped, rel=1e-12)
    # the same folder again, with other data: this run's samples, not the last one's
    other = logs / "real.csv"
    again = calibrate([(str(other), iter_recording(other))], _config(), options,
                      folder=tmp_path / "store")
    _same(calibrate([(str(other), read_recording(other))], _config(), options), again,
          rel=1e-12)


def test_calibrate_names_a_temporary_folder_it_cannot_make(logs, tmp_path, monkeypatch,
                                                           capsys):
    import tempfile

    (tmp_path / "file").write_text("", encoding="utf-8")
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "file" / "tmp"))
    assert main(["calibrate", str(logs / "paper.csv"), "--out", str(tmp_path / "j.yaml"),
                 "--fix", "inductance", "--jobs", "1"]) == 2
    assert "error: cannot make a temporary folder for the samples in" in \
        capsys.readouterr().err


def test_spill_names_what_does_not_fit_the_parameters(tmp_path):
    config = _config()
    t = np.arange(100) * 1e-3
    full = {k: np.zeros(100) for k in ("theta_m", "theta_l", "tau_sea", "i_m", "v_m")}
    with pytest.raises(RecordingError, match=r"log: joints other are not in the parameters "
                                             r"\(joints: sea_joint\)"):
        spill("log", [Recording({"other": JointRecord(t, full)})], config, tmp_path, "a")
    with pytest.raises(RecordingError, match=r"log: joint sea_joint of the parameters is not "
                                             r"in the recording \(has: \)"):
        spill("log", [Recording({})], config, tmp_path, "b")
    lacking = {k: v for k, v in full.items() if k != "v_m"}
    with pytest.raises(RecordingError, match=r"log: joint sea_joint has no v_m"):
        spill("log", [Recording({"sea_joint": JointRecord(t, lacking)})], config, tmp_path,
              "c")
    with pytest.raises(ValueError, match=r"resample must be one of auto, on, off, got 'x'"):
        spill("log", [], config, tmp_path, "d", resample="x")
    # a signal only some blocks hold is NaN in the others, as read whole
    done = spill("log", [Recording({"sea_joint": JointRecord(t, lacking)}),
                         Recording({"sea_joint": JointRecord(t + 0.1, full)})], config,
                 tmp_path, "e")
    v_m = done.parts["sea_joint"].load().signals["v_m"]
    assert np.isnan(v_m[:100]).all() and not np.isnan(v_m[100:]).any()
    assert done.notes == {"sea_joint": ""}


def test_a_damaged_recording_is_refused_with_how_far_it_was_read(logs, tmp_path, capsys):
    mcap = tmp_path / "log.mcap"
    assert main(["record", str(mcap), "--duration-s", "20"]) == 0
    data = mcap.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[:len(data) // 2])
    assert main(["calibrate", str(cut), "--out", str(tmp_path / "j.yaml"), "--fix",
                 "inductance"]) == 2
    err = capsys.readouterr().err
    assert f"{cut}: truncated: the file ends at byte" in err and "read" in err
    assert not (tmp_path / "j.yaml").exists()


def test_stretches_found_block_by_block_are_those_of_the_whole_part():
    rng = np.random.default_rng(11)
    n = 5000
    t = np.arange(n) * 1e-3 + rng.normal(0.0, 2e-5, n)
    t = np.delete(t, [700, 701, 2500])  # missing samples
    x = rng.standard_normal((2, t.size))
    x[0, [10, 11, 12, 3000]] = np.nan
    x[1, 4000:4100] = np.inf
    rec = JointRecord(t, {"a": x[0], "b": x[1]})
    steps, rate = place_on_grid(t, 1000.0)
    for size in (1, 13, 1000, 10 ** 6):
        finder = stretches.StretchFinder()
        for k in range(0, t.size, size):
            finder.add(steps[k:k + size], np.isfinite(x[:, k:k + size]).all(axis=0))
        want = [(s.start, s.stop) for s in stretches.finite_stretches(steps, x, 2)]
        assert finder.finish() == want
        got_rate, found = stretches.scan_part(rec, 1000.0, [("a", "b"), ("a",)])
        assert got_rate == pytest.approx(rate, rel=1e-12)
        assert found[("a", "b")] == want
        assert found[("a",)] == [(s.start, s.stop)
                                 for s in stretches.finite_stretches(steps, x[:1], 2)]


@pytest.mark.parametrize("at_rest", [True, False])
def test_filtered_blocks_equal_one_pass_over_the_stretch(at_rest, monkeypatch):
    svf = ident.StateVariableFilter(10.0, 1000.0)
    k = np.arange(20_000) * 1e-3
    x = np.where(k < 2.0, 0.0, np.sin(k - 2.0)) if at_rest else np.sin(3.0 * k) + 0.2 * k
    stretch = {"x": x, "y": x ** 2}
    terms = {"x": (lambda s: s["x"], 0), "dx": (lambda s: s["x"], 1),
             "d2y": (lambda s: s["y"], 2),
             "carried": (ident.Carried(lambda: _running_sum()), 0)}
    assert ident.starts_at_rest(stretch, svf, terms) is at_rest
    drop = 0 if at_rest else svf.settle_samples
    want = {"x": svf(x)[drop:], "dx": svf(x, 1)[drop:], "d2y": svf(x ** 2, 2)[drop:],
            "carried": svf(np.cumsum(x))[drop:]}
    monkeypatch.setattr(recording, "BLOCK_SAMPLES", 333)
    got = ident.filtered_terms([stretch], svf, terms)
    for name, v in want.items():
        np.testing.assert_allclose(got[name], v, rtol=1e-9, atol=1e-9 * np.abs(v).max())
    assert ident.filtered_size([stretch], svf, terms) == x.size - drop


def _running_sum():
    total = [0.0]

    def add(s):
        out = total[0] + np.cumsum(s["x"])
        total[0] = float(out[-1])
        return out
    return add


def test_a_relation_fitted_over_blocks_is_the_one_fitted_whole():
    rng = np.random.default_rng(12)
    n = 200_000
    a, b = rng.standard_normal(n), np.cumsum(rng.standard_normal(n)) * 1e-2
    y = 2.0 * a - 3.0 * b + rng.standard_normal(n) * 0.1
    fit = ident.fit_relation(y, {"a": a, "b": b}, {"a": lambda c: c["a"],
                                                   "b": lambda c: c["b"]})
    coef, *_ = np.linalg.lstsq(np.column_stack([a, b]), y, rcond=None)
    assert fit.estimates["a"].value == pytest.approx(coef[0], rel=1e-10)
    assert fit.estimates["b"].value == pytest.approx(coef[1], rel=1e-10)
    rms = math.sqrt(np.mean((y - np.column_stack([a, b]) @ coef) ** 2))
    assert fit.rms == pytest.approx(rms, rel=1e-10)
    assert fit.r2 == pytest.approx(1.0 - rms ** 2 / np.var(y), rel=1e-12)
    none = ident.fit_relation(y, {}, {})
    assert none.estimates == {} and none.rms == pytest.approx(math.sqrt(np.mean(y * y)))
