"""calibrate: identification, thresholds, the parameter file it writes, and its bad inputs."""
import math
import re

import numpy as np
import pytest
import yaml

from conftest import CONFIG
from sea_diagnostics.analysis import identify as ident
from sea_diagnostics.analysis import stretches
from sea_diagnostics.analysis.thresholds import choose_threshold, rice_level
from sea_diagnostics.app.cli import main
from sea_diagnostics.io.param_files import load_node_parameters
from sea_diagnostics.core.filters import SosFilter, butter_lowpass_sos
from sea_diagnostics.core.params import PAPER_CONSTRAINTS, MonitorConfig
from sea_diagnostics.io.csv_files import write_csv
from sea_diagnostics.io.formats import read_recording
from sea_diagnostics.io.recording import JointRecord, Recording
from sea_diagnostics.core.clock import place_on_grid
from sea_diagnostics.core.validation import ParameterError

PARAMS = str(CONFIG / "paper_monitor.yaml")
FIX_L = ["--fix", "inductance"]  # 60 s of slow motion cannot identify L (tested below)


@pytest.fixture(scope="module")
def healthy(tmp_path_factory):
    """60 s of the paper's healthy joint as CSV, and a second, shorter one with another seed."""
    d = tmp_path_factory.mktemp("cal")
    assert main(["record", str(d / "healthy.csv"), "--duration-s", "60"]) == 0
    assert main(["record", str(d / "other.csv"), "--duration-s", "30", "--seed", "7"]) == 0
    return d


@pytest.fixture(scope="module")
def calibrated(healthy):
    out = healthy / "joints.yaml"
    assert main(["calibrate", str(healthy / "healthy.csv"), "--out", str(out), *FIX_L]) == 0
    return out


# ----------------------------------------------------------------------------- identification


def test_least_squares_recovers_coefficients_with_an_interval_of_the_right_size():
    # y = 2 a - 3 b + w, w white with sd 0.5: the classical standard error of each
    # coefficient is 0.5 / sqrt(sum(x^2)) for orthogonal unit-variance regressors.
    rng = np.random.default_rng(3)
    n = 20_000
    a, b = rng.standard_normal(n), rng.standard_normal(n)
    y = 2.0 * a - 3.0 * b + 0.5 * rng.standard_normal(n)
    coef, cov, residual, lag = ident.linear_fit(y, {"a": a, "b": b})
    assert coef["a"] == pytest.approx(2.0, abs=0.02)
    assert coef["b"] == pytest.approx(-3.0, abs=0.02)
    expected_se = 0.5 / math.sqrt(n)
    assert np.sqrt(np.diag(cov)) == pytest.approx([expected_se] * 2, rel=0.2)
    assert residual.std() == pytest.approx(0.5, rel=0.05)


def test_correlated_residuals_widen_the_interval():
    # The same fit with noise low-passed to 5 Hz at 1 kHz: the samples are far from independent,
    # so the interval must be several times the white-noise one.
    rng = np.random.default_rng(11)
    n = 20_000
    a = np.sin(np.linspace(0.0, 40.0, n))
    w = SosFilter(butter_lowpass_sos(5.0, 1000.0)).process(rng.standard_normal(n))
    naive = w.std() / math.sqrt(np.sum(a * a))
    _, cov, _, lag = ident.linear_fit(2.0 * a + w, {"a": a})
    assert lag > 10
    assert math.sqrt(cov[0, 0]) > 3.0 * naive


def test_state_variable_filter_differentiates_ramps_and_parabolas():
    fs = 1000.0
    svf = ident.StateVariableFilter(10.0, fs)
    t = np.arange(3000) / fs
    n = svf.settle_samples
    # after the settling time the start transient is under 1e-3 of its size; later, gone
    assert svf(2.0 * t + 1.0, 1)[n:] == pytest.approx(2.0, abs=2e-3)
    assert svf(2.0 * t + 1.0, 1)[-500:] == pytest.approx(2.0, abs=1e-6)
    assert svf(t * t, 2)[-500:] == pytest.approx(2.0, abs=1e-6)
    assert svf(np.full(3000, 4.0), 0) == pytest.approx(4.0)


def test_finite_stretches_split_at_nan_and_missing_samples():
    fs = 1000.0
    t = np.arange(100) / fs
    t = np.concatenate([t[:60], t[63:]])  # 2 samples lost after index 59
    x = np.ones((2, t.size))
    x[1, 20:25] = np.nan
    steps, _ = place_on_grid(t, fs)
    got = stretches.finite_stretches(steps, x, min_samples=10)
    assert got == [slice(0, 20), slice(25, 60), slice(60, 97)]
    assert stretches.finite_stretches(steps, x, min_samples=30) == [slice(25, 60), slice(60, 97)]


def test_torsional_identification_is_exact_on_noise_free_data_and_honours_fixed_values():
    rng = np.random.default_rng(2)
    n = 5000
    th_l = np.cumsum(rng.standard_normal(n)) * 1e-3
    tau = 20.0 + 5.0 * np.sin(np.arange(n) / 300.0)
    th_m = 100.0 * (th_l + tau / 6000.0)
    svf = ident.StateVariableFilter(10.0, 1000.0)
    s = [{"theta_m": th_m, "theta_l": th_l, "tau_sea": tau}]
    est = ident.identify_torsional(s, svf, {}, 100.0).estimates
    assert est["k_eq"].value == pytest.approx(6000.0, rel=1e-6)
    assert est["gear_ratio"].value == pytest.approx(100.0, rel=1e-8)
    est = ident.identify_torsional(s, svf, {"gear_ratio": 100.0}, 100.0).estimates
    assert est["k_eq"].value == pytest.approx(6000.0, rel=1e-6)
    assert est["gear_ratio"].fixed and est["gear_ratio"].value == 100.0
    est = ident.identify_torsional(s, svf, {"k_eq": 6000.0}, 100.0).estimates
    assert est["gear_ratio"].value == pytest.approx(100.0, rel=1e-8)


def test_torsional_identification_finds_the_play_of_a_gear_train():
    # theta_m / G_r - theta_l = tau / K + (b / 2) sign(tau) outside the dead zone: the load
    # changes sign here, so the play is not an offset of the torque reading.
    rng = np.random.default_rng(3)
    n, k, g, b = 8000, 6000.0, 100.0, 3e-4
    th_l = np.cumsum(rng.standard_normal(n)) * 1e-3
    tau = 2.0 + 10.0 * np.sin(np.arange(n) / 300.0)
    th_m = g * (th_l + tau / k + 0.5 * b * np.sign(tau))
    svf = ident.StateVariableFilter(10.0, 1000.0)
    s = [{"theta_m": th_m, "theta_l": th_l, "tau_sea": tau}]
    plain = ident.identify_torsional(s, svf, {}, g)
    fit = ident.identify_torsional(s, svf, {}, g, backlash=True)
    assert fit.estimates["backlash_rad"].value == pytest.approx(b, rel=0.02)
    assert fit.estimates["k_eq"].value == pytest.approx(k, rel=0.01)
    assert fit.rms < 0.1 * plain.rms
    # Given instead of fitted, the play is taken out of the deflection as the monitor does.
    held = ident.identify_torsional(s, svf, {"backlash_rad": b}, g)
    assert held.estimates["backlash_rad"].fixed
    assert held.estimates["k_eq"].value == pytest.approx(k, rel=0.01)
    assert held.rms < 0.1 * plain.rms


@pytest.fixture(scope="module")
def realistic(tmp_path_factory):
    """60 s of the realistic profile's joint (config/realistic_simulator.yaml) as CSV."""
    d = tmp_path_factory.mktemp("real")
    assert main(["record", str(d / "real.csv"), "--duration-s", "60", "--params",
                 str(CONFIG / "realistic_simulator.yaml")]) == 0
    return d / "real.csv"


def test_backlash_ripple_and_friction_are_identified_from_the_realistic_profile(
        realistic, tmp_path, capsys):
    out = tmp_path / "full.yaml"
    assert main(["calibrate", str(realistic), "--out", str(out), *FIX_L, "--friction",
                 "--backlash", "--ripple-cycles-per-rev", "24"]) == 0
    text = capsys.readouterr().out
    j = MonitorConfig.from_mapping(load_node_parameters(out, "sea_monitor")).joints[0]
    # The plant: K1 = 5729.58 N·m/rad, 1 arcmin = 2.909e-4 rad of play, a ripple of
    # -0.5 sin(24 theta_m) N·m at the output (the plant subtracts 0.5 sin), F_c = 0.3 N·m.
    assert j.k_eq == pytest.approx(5729.58, rel=0.005)
    assert j.backlash_rad == pytest.approx(2.909e-4, rel=0.05)
    assert j.ripple_cycles_per_rev == 24.0
    # The ripple is fitted to the dynamics residual, where the resonance amplifies it: the
    # identified damping (some 5 % high, with the unmodelled smoothing of the friction) lowers
    # that peak, and the amplitude makes up for it, so it is only within 25 % here.
    assert j.ripple_sin == pytest.approx(-0.5, rel=0.25)
    assert abs(j.ripple_cos) < 0.1
    assert j.coulomb_friction == pytest.approx(0.3, rel=0.2)
    assert re.search(r"\| sea_joint \| ripple_sin \[N·m\] \| 0 \| -0\.[456]\d* \| .* \| "
                     r"identified \|", text)
    written = out.read_text(encoding="utf-8")
    assert "cycles_per_rev: 24.0" in written and "backlash_rad:" in written
    # The paper's linear spring folds the one-signed play into a lower K_eq instead.
    plain = tmp_path / "plain.yaml"
    assert main(["calibrate", str(realistic), "--out", str(plain), *FIX_L,
                 "--spring-degree", "1"]) == 0
    p = MonitorConfig.from_mapping(load_node_parameters(plain, "sea_monitor")).joints[0]
    assert p.k_eq < 0.97 * 5729.58
    assert p.thresholds["torsional_spring"] > 1.5 * j.thresholds["torsional_spring"]
    # A characteristic chosen by held-out error (the default) takes in most of what the
    # play leaves: under a load of one sign the play is a smooth offset of the deflection.
    curved = tmp_path / "curved.yaml"
    assert main(["calibrate", str(realistic), "--out", str(curved), *FIX_L]) == 0
    c = MonitorConfig.from_mapping(load_node_parameters(curved, "sea_monitor")).joints[0]
    assert c.spring_terms and c.thresholds["torsional_spring"] < \
        1.2 * j.thresholds["torsional_spring"] < p.thresholds["torsional_spring"]


def test_a_negative_ripple_harmonic_is_refused(healthy, tmp_path, capsys):
    assert main(["calibrate", str(healthy / "healthy.csv"), "--out", str(tmp_path / "x.yaml"),
                 "--ripple-cycles-per-rev", "-6"]) == 2
    assert re.search(r"periods per motor revolution must be >= 0 \(0: none\), got -6",
                     capsys.readouterr().err)
    assert not (tmp_path / "x.yaml").exists()


# ----------------------------------------------------------------------------- thresholds


def test_rice_rate_matches_counted_crossings_of_gaussian_filtered_noise():
    # Rice: upward crossings of m + 2 s happen at nu0 exp(-2); count them in 2000 s of data.
    fs = 1000.0
    rng = np.random.default_rng(8)
    z = 1.0 + SosFilter(butter_lowpass_sos(5.0, fs)).process(rng.standard_normal(2_000_000))
    u, m, s, nu0 = rice_level([z], fs, rate_per_hour=1.0, two_sided=False)
    level = m + 2.0 * s
    counted = np.count_nonzero((z[1:] > level) & (z[:-1] <= level)) / (z.size / fs) * 3600.0
    assert counted == pytest.approx(nu0 * math.exp(-2.0), rel=0.1)
    assert u == pytest.approx(m + s * math.sqrt(2.0 * math.log(nu0 / 1.0)))


def test_threshold_is_at_least_the_margin_over_the_peak():
    fs = 1000.0
    e = np.full(20_000, 0.5)
    e[10_000] = 0.9  # a spike Rice cannot explain
    ch = choose_threshold([e], [e], fs, 5.0, "abs_then_filter", 1e-3, margin=0.25)
    assert ch.peak == 0.9 and ch.threshold == pytest.approx(1.125)


def test_two_sided_threshold_uses_the_signed_filtered_residual():
    fs = 1000.0
    rng = np.random.default_rng(4)
    r = rng.standard_normal(100_000)
    y = SosFilter(butter_lowpass_sos(5.0, fs)).process(r)
    ch = choose_threshold([r], [np.abs(y)], fs, 5.0, "filter_then_abs", 1e-3, margin=0.0)
    u, m, s, nu0 = rice_level([y], fs, 1e-3, two_sided=True)
    assert ch.rice == pytest.approx(u, rel=1e-3)
    assert u == pytest.approx(abs(m) + s * math.sqrt(2.0 * math.log(2.0 * nu0 / 1e-3)))


# ----------------------------------------------------------------------------- the subcommand


def test_calibration_recovers_the_plant_and_writes_a_file_the_monitor_checks(calibrated):
    cfg = MonitorConfig.from_mapping(load_node_parameters(calibrated, "sea_monitor"))
    j = cfg.joints[0]
    # True plant (config/paper_simulator.yaml): K1 = 5729.578, G_r = 105, K_T = K_e = 0.07,
    # R = 0.35, J = 0.175375. B absorbs the unmodelled Coulomb friction, so only its sign.
    assert j.k_eq == pytest.approx(5729.5779513, rel=0.02)
    assert j.gear_ratio == pytest.approx(105.0, rel=1e-4)
    assert j.k_t == pytest.approx(0.07, rel=0.01)
    assert j.resistance == pytest.approx(0.35, rel=0.01)
    assert j.k_e == pytest.approx(0.07, rel=0.01)
    assert j.inertia == pytest.approx(0.175375, rel=0.05)
    assert j.damping > 0.0
    assert j.inductance == 0.00025  # fixed
    assert j.thresholds["torsional_spring"] < 12.0 / 10.0
    assert set(j.thresholds) == set(PAPER_CONSTRAINTS)
    text = calibrated.read_text(encoding="utf-8")
    assert "# | sea_joint | k_eq [N·m/rad] | 4583.66 |" in text
    assert "inductance [H] | 0.00025 | 0.00025 | - | fixed |" in text


def test_friction_identifies_the_plants_coulomb_friction_and_its_damping(healthy, tmp_path,
                                                                         calibrated, capsys):
    out = tmp_path / "f.yaml"
    assert main(["calibrate", str(healthy / "healthy.csv"), "--out", str(out), *FIX_L,
                 "--friction"]) == 0
    text = capsys.readouterr().out
    j = MonitorConfig.from_mapping(load_node_parameters(out, "sea_monitor")).joints[0]
    # The plant (config/paper_simulator.yaml): F_c = 0.3 N·m with w_c = 0.01 rad/s, as the
    # monitor's default w_c; B = 2e-5 x 105² + 0.8 = 1.0205 N·m·s/rad, J = 0.175375 kg·m².
    assert j.coulomb_friction == pytest.approx(0.3, rel=0.03)
    assert j.damping == pytest.approx(1.0205, rel=0.03)
    assert j.inertia == pytest.approx(0.175375, rel=0.02)
    assert j.k_t == pytest.approx(0.07, rel=1e-3)
    row = next(line for line in text.splitlines() if "| coulomb_friction [N·m] |" in line)
    assert row.startswith("| sea_joint | coulomb_friction [N·m] | 0 | 0.")
    assert row.endswith("| identified |")
    # Without --friction, nothing about friction is identified or written.
    assert "coulomb_friction" not in calibrated.read_text(encoding="utf-8")
    plain = MonitorConfig.from_mapping(load_node_parameters(calibrated, "sea_monitor"))
    assert plain.joints[0].coulomb_friction == 0.0
    assert plain.joints[0].damping > 1.2  # B absorbs the friction instead


def test_calibrated_monitor_sees_a_bias_the_paper_threshold_misses(healthy, calibrated):
    rec = healthy / "bias.csv"
    assert main(["record", str(rec), "--duration-s", "12", "--fault-sensor", "tau_sea",
                 "--fault-start-s", "8", "--fault-magnitude", "1.0", "--seed", "3"]) == 0
    assert main(["analyze", str(rec), "--params", PARAMS]) == 0  # 1 N·m: paper misses it
    assert main(["analyze", str(rec), "--params", str(calibrated)]) == 1


def test_calibrated_file_is_healthy_on_fresh_data(healthy, calibrated, capsys):
    rec = healthy / "fresh.csv"
    assert main(["record", str(rec), "--duration-s", "20", "--seed", "99"]) == 0
    assert main(["analyze", str(rec), "--params", str(calibrated)]) == 0, capsys.readouterr()


def test_several_recordings_and_mcap(healthy, tmp_path):
    mcap = tmp_path / "h.mcap"
    assert main(["record", str(mcap), "--duration-s", "30", "--seed", "5"]) == 0
    out = tmp_path / "j.yaml"
    assert main(["calibrate", str(healthy / "other.csv"), str(mcap), "--out", str(out),
                 *FIX_L]) == 0
    j = MonitorConfig.from_mapping(load_node_parameters(out, "sea_monitor")).joints[0]
    assert j.k_eq == pytest.approx(5729.5779513, rel=0.02)


def test_a_nan_stretch_is_left_out(healthy, tmp_path):
    rec = read_recording(healthy / "healthy.csv")
    j = rec.joints["sea_joint"]
    signals = {k: v.copy() for k, v in j.signals.items()}
    signals["tau_sea"][10_000:12_000] = np.nan  # 2 s in the fit part
    signals["i_m"][45_000:46_000] = np.nan  # 1 s in the held-out part
    path = tmp_path / "nan.csv"
    write_csv(path, Recording({"sea_joint": JointRecord(t=j.t, signals=signals)}))
    out = tmp_path / "j.yaml"
    assert main(["calibrate", str(path), "--out", str(out), *FIX_L]) == 0
    k = MonitorConfig.from_mapping(load_node_parameters(out, "sea_monitor")).joints[0]
    assert k.k_eq == pytest.approx(5729.5779513, rel=0.02)


# ----------------------------------------------------------------------------- bad input


def _fails(capsys, args, out, *needles):
    assert main(args) == 2
    err = capsys.readouterr().err
    for n in needles:
        assert n in err, err
    assert "Traceback" not in err
    assert not out.exists()
    assert not list(out.parent.glob(out.name + "*"))


def test_an_unidentifiable_parameter_is_kept_and_marked(healthy, tmp_path, capsys, calibrated):
    out = tmp_path / "j.yaml"
    assert main(["calibrate", str(healthy / "healthy.csv"), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    row = next(line for line in text.splitlines() if "| inductance [H] |" in line)
    # given 0.25 mH, kept; the estimate the data gave is shown, and why
    assert row.startswith("| sea_joint | inductance [H] | 0.00025 | 0.00025 | estimate ")
    assert row.endswith("| kept: not identifiable |")
    assert "Kept from --params because this data cannot identify them: sea_joint.inductance" \
        in text
    kept = MonitorConfig.from_mapping(load_node_parameters(out, "sea_monitor")).joints[0]
    assert kept.inductance == 0.00025
    assert "kept: not identifiable" in out.read_text(encoding="utf-8")  # in the file's header
    # The rest is what fixing it on purpose gives.
    fixed = MonitorConfig.from_mapping(load_node_parameters(calibrated, "sea_monitor")).joints[0]
    assert kept == fixed


def test_strict_refuses_an_unidentifiable_parameter_and_writes_nothing(healthy, tmp_path,
                                                                       capsys):
    out = tmp_path / "j.yaml"
    _fails(capsys, ["calibrate", str(healthy / "healthy.csv"), "--out", str(out), "--strict"],
           out, "healthy.csv", "sea_joint.inductance", "not identifiable", "--fix inductance")


def test_how_much_data_is_enough_is_set_by_the_intervals(healthy, tmp_path, capsys):
    """A short run that moves the joint identifies it; a long one at rest does not."""
    six = tmp_path / "six.csv"
    assert main(["record", str(six), "--duration-s", "6", "--seed", "77"]) == 0
    out = tmp_path / "j.yaml"
    # 6 s fitted (the thresholds held out on another 30 s recording): identified
    assert main(["calibrate", str(six), str(healthy / "other.csv"), "--out", str(out),
                 *FIX_L]) == 0
    text = capsys.readouterr().out
    assert re.search(r"\| k_eq \[N·m/rad\] \| [^|]+ \| 57\d\d\.\d+ \| ± [\d.]+ \(0\.\d+%\) \| "
                     r"identified \|", text), text
    k = MonitorConfig.from_mapping(load_node_parameters(out, "sea_monitor")).joints[0]
    assert k.k_eq == pytest.approx(5729.5779513, rel=0.01)
    # a floor asked for is kept
    _fails(capsys, ["calibrate", str(six), str(healthy / "other.csv"), "--out",
                    str(tmp_path / "floor.yaml"), *FIX_L, "--min-fit-s", "10"],
           tmp_path / "floor.yaml", "six.csv", "torsional_spring", "at least 10 s needed")
    # one 12 s recording split in time: the fit is enough, 6 s held out is not
    short = tmp_path / "short.csv"
    assert main(["record", str(short), "--duration-s", "12"]) == 0
    _fails(capsys, ["calibrate", str(short), "--out", str(out.with_name("s.yaml")), *FIX_L],
           out.with_name("s.yaml"), "held-out", "at least 10 s needed")
    # 60 s at rest determines nothing of the spring, however long it is
    doc = yaml.safe_load((CONFIG / "paper_simulator.yaml").read_text(encoding="utf-8"))
    doc["sea_simulator"]["ros__parameters"]["sea_joint"]["trajectory"].update(
        start=0.8, center=0.8, amplitudes=[0.0, 0.0])
    (tmp_path / "rest.yaml").write_text(yaml.safe_dump(doc), encoding="utf-8")
    rest = tmp_path / "rest.csv"
    assert main(["record", str(rest), "--params", str(tmp_path / "rest.yaml"),
                 "--duration-s", "60"]) == 0
    capsys.readouterr()
    _fails(capsys, ["calibrate", str(rest), "--out", str(out.with_name("r.yaml")), *FIX_L],
           out.with_name("r.yaml"), "rest.csv",
           "this data determines none of the torsional_spring model's parameters",
           "sea_joint.k_eq = ", "--fix k_eq,gear_ratio")


def test_a_signal_that_is_all_nan(healthy, tmp_path, capsys):
    rec = read_recording(healthy / "other.csv")
    j = rec.joints["sea_joint"]
    signals = dict(j.signals, v_m=np.full(j.t.size, np.nan))
    path = tmp_path / "dead.csv"
    write_csv(path, Recording({"sea_joint": JointRecord(t=j.t, signals=signals)}))
    out = tmp_path / "j.yaml"
    _fails(capsys, ["calibrate", str(path), "--out", str(out), *FIX_L], out,
           "dead.csv", "0.0 s of finite, gap-free data for the electrical_motor model")


def test_unknown_joint_missing_file_and_bad_options(healthy, tmp_path, capsys):
    rec = read_recording(healthy / "other.csv")
    path = tmp_path / "renamed.csv"
    write_csv(path, Recording({"elbow": rec.joints["sea_joint"]}))
    out = tmp_path / "j.yaml"
    _fails(capsys, ["calibrate", str(path), "--out", str(out)], out,
           "renamed.csv", "joints elbow are not in the parameters")
    _fails(capsys, ["calibrate", str(tmp_path / "none.mcap"), "--out", str(out)], out,
           "none.mcap", "no such file")
    good = str(healthy / "other.csv")
    _fails(capsys, ["calibrate", good, "--out", str(out), "--holdout-fraction", "1.5"], out,
           "held-out fraction must be > 0 and < 1, got 1.5")
    _fails(capsys, ["calibrate", good, "--out", str(out), "--fix", "inductance,k_sea"], out,
           "cannot fix k_sea")
    _fails(capsys, ["calibrate", good, "--out", str(out), "--false-alarms-per-hour", "0"], out,
           "false_alarms_per_hour must be > 0, got 0.0")
    _fails(capsys, ["calibrate", good, "--out", str(out), "--margin", "-1"], out,
           "margin must be >= 0, got -1.0")
    _fails(capsys, ["calibrate", good, "--out", str(out), "--identification-cutoff-hz",
                    "600"], out, "identification cutoff must be > 0 and < 500 Hz")
    _fails(capsys, ["calibrate", good, "--out", str(out), "--max-relative-ci", "0"], out,
           "max_relative_ci must be > 0, got 0.0")


def test_r2_is_relative_to_the_relation_even_with_fixed_parameters(healthy, tmp_path, capsys):
    out = tmp_path / "j.yaml"
    assert main(["calibrate", str(healthy / "healthy.csv"), "--out", str(out), *FIX_L,
                 "--fix", "k_eq,gear_ratio", "--min-r2", "0"]) == 0
    table = capsys.readouterr().out
    row = next(line for line in table.splitlines() if "| torsional_spring |" in line
               and "R²" not in line)
    r2 = float(row.split("|")[4])
    # The paper's K_eq, 20 % low, leaves r1 = -0.2 tau_sea: a fit explaining part of the
    # variance. Against the residual itself (the old bug) it came out at -8.9.
    assert 0.3 < r2 < 0.9, row


def test_a_held_out_residual_that_is_zero_throughout(healthy, tmp_path, capsys, monitor_params):
    import yaml

    rec = read_recording(healthy / "healthy.csv")
    j = rec.joints["sea_joint"]
    half = j.t.size // 2
    signals = {k: v.copy() for k, v in j.signals.items()}
    for k in ("theta_m", "theta_l", "tau_sea"):
        signals[k][half:] = 0.0  # a frozen, zeroed bus: r1 = 0 exactly
    path = tmp_path / "zero.csv"
    write_csv(path, Recording({"sea_joint": JointRecord(t=j.t, signals=signals)}))
    params = tmp_path / "torsional.yaml"
    flat = dict(monitor_params, **{"sea_joint.constraints": ["torsional_spring"]})
    from sea_diagnostics.io.param_files import nest
    params.write_text(yaml.safe_dump({"sea_monitor": {"ros__parameters": nest(flat)}}))
    out = tmp_path / "j.yaml"
    _fails(capsys, ["calibrate", str(path), "--params", str(params), "--out", str(out)], out,
           "zero.csv", "held-out torsional_spring residual is zero throughout")


def test_calibrate_refuses_an_unwritable_output(healthy, tmp_path, capsys):
    out = tmp_path / "missing" / "j.yaml"
    assert main(["calibrate", str(healthy / "healthy.csv"), "--out", str(out), *FIX_L]) == 2
    err = capsys.readouterr().err
    assert "j.yaml: cannot write: No such file or directory" in err and "Traceback" not in err


# ----------------------------------------------------------------------------- scaled thresholds


def test_scaled_threshold_finds_the_gain_a_relative_error_leaves():
    # e = 0.2 a + noise, a the excitation varying 5..40: the best limit b + g a has g near 0.2
    # and a base far below the fixed threshold, which must cover 0.2 x 40.
    from sea_diagnostics.analysis.thresholds import choose_scaled_threshold
    rng = np.random.default_rng(4)
    t = np.arange(60_000) / 1000.0
    a = 22.5 + 17.5 * np.sin(2 * np.pi * 0.2 * t)
    e = 0.2 * a + SosFilter(butter_lowpass_sos(5.0, 1000.0)).process(
        0.3 * rng.standard_normal(t.size)) + 0.5
    fixed = choose_threshold([e], [e], 1000.0, 5.0, "abs_then_filter", 1e-3, 0.5)
    scaled = choose_scaled_threshold([e], [a], 1000.0, 1e-3, 0.5, gain_ci=0.01, grid=81)
    assert scaled.gain - scaled.gain_ci == pytest.approx(0.2, abs=0.02)
    assert scaled.gain_ci == 0.01
    assert scaled.threshold < 0.25 * fixed.threshold
    assert np.all(e < scaled.threshold + scaled.gain * a)  # the held-out data stays under
    # A residual that does not grow with the excitation keeps a nearly fixed threshold: the
    # gain moves it by less than a fifth over the whole excitation range.
    flat = choose_scaled_threshold([e - 0.2 * a], [a], 1000.0, 1e-3, 0.5, gain_ci=0.0)
    assert flat.gain * 40.0 < 0.2 * flat.threshold


def test_calibrate_scaled_writes_gains_and_the_analysis_uses_them(healthy, tmp_path):
    out = tmp_path / "scaled.yaml"
    assert main(["calibrate", str(healthy / "healthy.csv"), "--out", str(out), *FIX_L,
                 "--fix", "k_eq,gear_ratio", "--scaled-thresholds", "--min-r2", "0"]) == 0
    flat = load_node_parameters(out, "sea_monitor")
    # K_eq and G_r kept (80 N·m/deg against the plant's 100; alone, G_r would absorb it): the
    # spring's residual is about 0.2 tau_sea, and the gain takes it (the base is what is left).
    assert flat["sea_joint.threshold_gain.torsional_spring"] == pytest.approx(0.2, abs=0.04)
    assert flat["sea_joint.threshold.torsional_spring"] < 2.0
    assert set(k for k in flat if ".threshold_gain." in k) == {
        f"sea_joint.threshold_gain.{c}" for c in PAPER_CONSTRAINTS}
    assert main(["analyze", str(healthy / "other.csv"), "--params", str(out)]) == 0


# ----------------------------------------------------------------------------- split, promise, fit


def test_several_recordings_are_held_out_whole(healthy):
    from sea_diagnostics.analysis.calibrate import CalibrationOptions, calibrate
    config = MonitorConfig.from_mapping(load_node_parameters(PARAMS, "sea_monitor"))
    recs = [(str(healthy / n), read_recording(healthy / n)) for n in ("healthy.csv",
                                                                      "other.csv")]
    options = CalibrationOptions(fixed=("inductance",))
    by_recording = calibrate(recs, config, options)[0]
    assert by_recording.heldout_h == pytest.approx(30.0 / 3600.0, rel=1e-3)  # other.csv
    by_time = calibrate(recs, config, CalibrationOptions(fixed=("inductance",),
                                                         split="time"))[0]
    assert by_time.heldout_h == pytest.approx(45.0 / 3600.0, rel=1e-3)  # half of each
    for res in (by_recording, by_time):
        for c, (pooled, low, high) in res.promises.items():
            assert low <= high and pooled <= 1e-3, c  # at most the rate asked for
    with pytest.raises(ParameterError, match=r"--split recording needs at least 2 "
                                             r"recordings, got 1"):
        calibrate(recs[:1], config, CalibrationOptions(split="recording"))
    with pytest.raises(ParameterError, match=r"the split must be one of auto, recording, "
                                             r"time, got 'random'"):
        calibrate(recs, config, CalibrationOptions(split="random"))


def test_promise_is_rice_at_the_level_pooled_and_per_part():
    from sea_diagnostics.analysis.thresholds import process_statistics, promise, rice_rate
    rng = np.random.default_rng(8)
    quiet = SosFilter(butter_lowpass_sos(5.0, 1000.0)).process(rng.standard_normal(60_000))
    loud = 2.0 * SosFilter(butter_lowpass_sos(5.0, 1000.0)).process(
        rng.standard_normal(60_000))
    pooled, low, high = promise([[quiet], [loud]], 1000.0, 0.5, two_sided=False)
    assert low == pytest.approx(rice_rate(process_statistics([quiet], 1000.0), 0.5, False))
    assert high == pytest.approx(rice_rate(process_statistics([loud], 1000.0), 0.5, False))
    assert low < pooled < high
    # Rice: nu0 exp(-(u - m)² / 2 s²), nu0 = s' / (2 pi s)
    m, s, nu0 = process_statistics([quiet], 1000.0)
    assert rice_rate((m, s, nu0), m + 2 * s, False) == pytest.approx(nu0 * math.exp(-2.0))
    assert rice_rate((m, s, nu0), m + 2 * s, True) == pytest.approx(2 * nu0 * math.exp(-2.0))


def test_a_model_that_cannot_explain_the_data_is_refused(healthy, tmp_path, capsys):
    out = tmp_path / "j.yaml"
    # K_eq and G_r forced to the paper's 80 N·m/deg: the spring relation explains 62 %.
    assert main(["calibrate", str(healthy / "healthy.csv"), "--out", str(out), *FIX_L,
                 "--fix", "k_eq,gear_ratio"]) == 2
    err = capsys.readouterr().err
    assert "the torsional_spring model explains only 6" in err
    assert "at least 0.9 needed" in err and "--min-r2 lowers the bar" in err
    assert not out.exists()


def test_a_model_that_does_not_carry_over_to_the_held_out_recording_is_refused(
        healthy, tmp_path, capsys):
    # The held-out recording's torque sensor reads 60 %: fitted on the first, the spring's
    # residual there is many times the fit's.
    odd = tmp_path / "odd.csv"
    assert main(["record", str(odd), "--duration-s", "30", "--seed", "3", "--fault-sensor",
                 "tau_sea", "--fault-kind", "gain", "--fault-magnitude", "0.6"]) == 0
    out = tmp_path / "j.yaml"
    assert main(["calibrate", str(healthy / "healthy.csv"), str(odd), "--out", str(out),
                 *FIX_L]) == 2
    err = capsys.readouterr().err
    assert re.search(r"the torsional_spring model fitted here does not carry over to the "
                     r"held-out data: residual RMS [\d.]+ N·m held out against [\d.]+ on the "
                     r"fit part \(more than 5x\)", err)
    assert not out.exists()
