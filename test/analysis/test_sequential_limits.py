"""The CUSUM's calibration (analysis/sequential_limits.py) and calibrate --evaluation."""
import numpy as np
import pytest

from conftest import CONFIG
from sea_diagnostics.analysis.calibrate import CalibrationOptions
from sea_diagnostics.analysis.sequential_limits import (MIN_DC_GAIN, fit_whitening,
                                                        siegmund_level, siegmund_rate)
from sea_diagnostics.app.cli import main
from sea_diagnostics.core.params import MonitorConfig
from sea_diagnostics.core.validation import ParameterError
from sea_diagnostics.io.param_files import load_node_parameters


def ar_process(a, c, sigma, n, seed):
    rng = np.random.default_rng(seed)
    w = sigma * rng.standard_normal(n + 200)
    r = np.zeros(n + 200)
    for k in range(len(a), n + 200):
        r[k] = c + sum(ak * r[k - 1 - i] for i, ak in enumerate(a)) + w[k]
    return r[200:]


def test_the_whitening_recovers_an_autoregressive_model_stretch_by_stretch():
    a, c, sigma = (0.6, 0.25, -0.15), 0.02, 0.3
    parts = [ar_process(a, c, sigma, 20000, seed) for seed in (1, 2)]
    got_a, got_mean, got_sigma = fit_whitening(parts, 3)
    # 40000 samples: each coefficient within a few standard errors (~ 1 / sqrt(n) = 0.005).
    np.testing.assert_allclose(got_a, a, atol=0.03)
    assert got_mean == pytest.approx(c, abs=0.01)
    assert got_sigma == pytest.approx(sigma, rel=0.02)


def test_an_order_that_would_hide_a_shift_is_lowered():
    # A random walk: an AR(1) fit gives a_1 ~ 1, which leaves no constant shift through.
    walk = np.cumsum(np.random.default_rng(3).standard_normal(5000))
    a, _, _ = fit_whitening([walk], 2)
    assert not a or 1.0 - sum(a) >= MIN_DC_GAIN
    with pytest.raises(ValueError, match=r"no stretch of the residual is longer than 1 sample, "
                                         r"got \[1, 1\]"):
        fit_whitening([np.zeros(1), np.zeros(1)], 2)


def test_siegmund_level_inverts_the_rate_and_matches_counted_alarms():
    h = siegmund_level(1e-3, 0.25, 1000.0)
    assert siegmund_rate(h, 0.25, 1000.0) == pytest.approx(1e-3, rel=1e-9)
    # At a low h, alarms are frequent enough to count: white Gaussian noise, one side, the
    # statistic restarted at 0 after each crossing, which is the test Siegmund's ARL is of.
    k, h_low, fs = 0.5, 3.0, 1000.0
    z = np.random.default_rng(4).standard_normal(500_000)
    alarms, g = 0, 0.0
    for v in (z - k).tolist():
        g = max(0.0, g + v)
        if g > h_low:
            alarms, g = alarms + 1, 0.0
    predicted = siegmund_rate(h_low, k, fs) / 2.0 * z.size / fs / 3600.0  # one side
    assert alarms == pytest.approx(predicted, rel=0.1)


def test_bad_options_are_named():
    with pytest.raises(ParameterError, match=r"the CUSUM's whitening order must be an integer "
                                             r"from 0 to 64, got 100"):
        CalibrationOptions(cusum_order=100).validate(1000.0)
    with pytest.raises(ParameterError, match=r"the CUSUM's drift must be > 0 SD, got 0\.0"):
        CalibrationOptions(cusum_drift=0.0).validate(1000.0)
    with pytest.raises(ParameterError, match=r"the evaluation must be one of lowpass, cusum, "
                                             r"both, got 'fast'"):
        CalibrationOptions(evaluation="fast").validate(1000.0)


@pytest.fixture(scope="module")
def cusum_file(tmp_path_factory):
    d = tmp_path_factory.mktemp("cusum")
    assert main(["record", str(d / "healthy.csv"), "--duration-s", "60"]) == 0
    out = d / "joints.yaml"
    assert main(["calibrate", str(d / "healthy.csv"), "--out", str(out), "--fix", "inductance",
                 "--evaluation", "cusum", "--cusum-order", "6"]) == 0
    return d, out


def test_calibrate_cusum_writes_a_cusum_the_monitor_loads(cusum_file, capsys):
    d, out = cusum_file
    j = MonitorConfig.from_mapping(load_node_parameters(out, "sea_monitor")).joints[0]
    assert set(j.cusum) == set(j.constraints)
    h = siegmund_level(1e-3, 0.25, 1000.0)
    for c, p in j.cusum.items():
        assert p.threshold >= h and p.drift == 0.25 and len(p.whitening) <= 6
        assert p.sigma > 0.0
    # The spring's residual is mostly white sensor noise; the dynamics' is coloured by the
    # plant's resonance, which the whitening takes out (so its DC gain is well below 1).
    assert abs(1.0 - sum(j.cusum["torsional_spring"].whitening)) == pytest.approx(1.0, abs=0.1)
    assert 1.0 - sum(j.cusum["joint_dynamics"].whitening) < 0.6
    text = out.read_text(encoding="utf-8")
    assert "# | sea_joint | joint_dynamics | " in text and "Siegmund" in text


def test_the_cusum_sees_a_bias_under_the_noise_in_the_time_its_drift_says(cusum_file, capsys):
    d, out = cusum_file
    healthy = d / "fresh.csv"
    assert main(["record", str(healthy), "--duration-s", "60", "--seed", "99"]) == 0
    assert main(["analyze", str(healthy), "--params", str(out)]) == 0, capsys.readouterr().out
    rec = d / "bias.csv"
    assert main(["record", str(rec), "--duration-s", "12", "--fault-sensor", "tau_sea",
                 "--fault-start-s", "8", "--fault-magnitude", "0.3", "--seed", "3"]) == 0
    capsys.readouterr()
    assert main(["analyze", str(rec), "--params", str(out)]) == 1
    text = capsys.readouterr().out
    row = next(line for line in text.splitlines() if "| torsional_spring | FAULT |" in line)
    assert "| CUSUM h 40." in row and " SD |" in row
    # The recording starts at 1000 s. 0.3 N·m is about 0.8 SD of the whitened spring
    # residual (sigma ~0.38 N·m, DC gain ~1): g grows by ~0.53 per sample, past h ~40 in
    # ~75 samples.
    j = MonitorConfig.from_mapping(load_node_parameters(out, "sea_monitor")).joints[0]
    p = j.cusum["torsional_spring"]
    per_sample = 0.3 * (1.0 - sum(p.whitening)) / p.sigma - p.drift
    delay = float(row.split("|")[5]) - 1008.0
    assert delay == pytest.approx(p.threshold / per_sample / 1000.0, rel=0.5)


def test_a_paper_file_is_refused_cusum_without_its_scale(tmp_path, capsys):
    text = (CONFIG / "paper_monitor.yaml").read_text(encoding="utf-8")
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace("constraints:", "evaluation: {joint_dynamics: cusum}\n"
                                "      constraints:", 1), encoding="utf-8")
    rec = tmp_path / "r.csv"
    assert main(["record", str(rec), "--duration-s", "1"]) == 0
    capsys.readouterr()
    assert main(["analyze", str(rec), "--params", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "sea_joint.cusum.threshold.joint_dynamics is missing; it must be a number > 0" in err


def test_recalibrating_a_cusum_file_starts_from_the_low_pass(cusum_file, tmp_path):
    # The probe that measures the held-out residuals evaluates by the low-pass whatever the
    # file says (a CUSUM's statistic is no filtered residual), and the evaluation written is
    # the one asked: the file's CUSUM belonged to the model it re-identifies.
    d, out = cusum_file
    first = MonitorConfig.from_mapping(load_node_parameters(out, "sea_monitor")).joints[0]
    again = tmp_path / "again.yaml"
    assert main(["calibrate", str(d / "healthy.csv"), "--params", str(out), "--out",
                 str(again), "--fix", "inductance"]) == 0
    j = MonitorConfig.from_mapping(load_node_parameters(again, "sea_monitor")).joints[0]
    assert j.cusum == {}
    assert "evaluation" not in again.read_text(encoding="utf-8").split("ros__parameters")[1]
    for c in j.constraints:
        assert j.thresholds[c] == pytest.approx(first.thresholds[c], rel=0.02)
    both = tmp_path / "both.yaml"
    assert main(["calibrate", str(d / "healthy.csv"), "--params", str(out), "--out",
                 str(both), "--fix", "inductance", "--evaluation", "both"]) == 0
    j = MonitorConfig.from_mapping(load_node_parameters(both, "sea_monitor")).joints[0]
    assert all(p.beside for p in j.cusum.values()) and set(j.cusum) == set(j.constraints)
    for c in j.constraints:
        assert j.cusum[c].threshold == pytest.approx(first.cusum[c].threshold, rel=0.05)
