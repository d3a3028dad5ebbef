"""
The spring characteristic from healthy data (analysis/spring_fit.py), alone and in calibrate.

The curved plant is the paper's with ``plant.spring_terms`` c_2 = -2e5 N·m/rad² and c_3 = 1e7
N·m/rad³ added to eq. (15): at the 7 mrad the sweep reaches, -9.8 and +3.4 N·m, a spring
that softens by a quarter over its range.
"""
import dataclasses
import re

import numpy as np
import pytest
import yaml

from conftest import CONFIG
from sea_diagnostics.analysis.calibrate import CalibrationOptions
from sea_diagnostics.analysis.identify import StateVariableFilter
from sea_diagnostics.analysis.spring_fit import fit_spring
from sea_diagnostics.app.cli import main
from sea_diagnostics.core.params import MonitorConfig
from sea_diagnostics.core.validation import ParameterError
from sea_diagnostics.io.formats import read_recording
from sea_diagnostics.io.param_files import load_node_parameters

K1, G_R = 5729.5779513, 105.0
TERMS = (-2.0e5, 1.0e7)
FIX_L = ["--fix", "inductance"]  # (slow motion cannot identify L: test_calibrate.py)


def _stretches(path):
    j = read_recording(path).joints["sea_joint"]
    return [{k: j.signals[k] for k in ("theta_m", "theta_l", "tau_sea")}]


@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    """60 s of the curved plant and 60 s of the paper's, as CSV."""
    d = tmp_path_factory.mktemp("spring")
    doc = yaml.safe_load((CONFIG / "paper_simulator.yaml").read_text(encoding="utf-8"))
    doc["sea_simulator"]["ros__parameters"]["sea_joint"]["plant"]["spring_terms"] = \
        list(TERMS)
    (d / "curved.yaml").write_text(yaml.safe_dump(doc), encoding="utf-8")
    assert main(["record", str(d / "curved.csv"), "--params", str(d / "curved.yaml"),
                 "--duration-s", "60"]) == 0
    assert main(["record", str(d / "paper.csv"), "--duration-s", "60"]) == 0
    return d


def test_the_degree_is_chosen_by_held_out_error_and_the_spring_recovered(recordings):
    svf = StateVariableFilter(10.0, 1000.0)
    # started from a ratio 0.1 % off, as a linear fit of this spring gives it
    fit = fit_spring(_stretches(recordings / "curved.csv"), svf, 105.12,
                     refine_gear_ratio=True)
    assert fit.degree == 3
    # the held-out error falls until the plant's degree, then no more than its noise
    cv, se = np.array(fit.heldout_rms), np.array(fit.heldout_se)
    assert cv[0] > cv[1] > cv[2] and np.all(np.abs(cv[3:] - cv[2]) < se[2])
    assert abs(fit.gear_ratio - G_R) < 3 * fit.gear_ratio_ci95 < 0.01
    assert fit.k_eq == pytest.approx(K1, rel=0.005)
    assert fit.terms == pytest.approx(TERMS, rel=0.03)
    lo, hi = fit.range_rad
    assert 0.0 < lo < 0.002 and 0.006 < hi < 0.01  # what the sweep spans under gravity
    assert 0.0 < fit.band < 0.2  # N·m, over that range
    # secant stiffness at the range's ends: the curve, not K1
    assert fit.secant_n_m_per_rad(hi) < 0.9 * K1


def test_a_linear_spring_stays_linear(recordings):
    # The paper's plant: eq. (15)'s K2 d^2 is below 5e-3 N·m here, under the noise.
    fit = fit_spring(_stretches(recordings / "paper.csv"), StateVariableFilter(10.0, 1000.0),
                     G_R, refine_gear_ratio=True)
    assert fit.degree == 1 and fit.terms == () and fit.gear_ratio == G_R
    assert fit.k_eq == pytest.approx(K1, rel=1e-3)
    # asked for a degree, it fits that one
    assert fit_spring(_stretches(recordings / "paper.csv"), StateVariableFilter(10.0, 1000.0),
                      G_R, degree=2).degree == 2


@pytest.mark.parametrize("kwargs, match", [
    (dict(max_degree=0), r"the spring's degree must be from 1 to 5, got 0"),
    (dict(degree=6), r"the spring's degree must be from 1 to 5, got 6"),
])
def test_a_degree_out_of_range_is_refused(kwargs, match):
    st = [{k: np.ones(100) for k in ("theta_m", "theta_l", "tau_sea")}]
    with pytest.raises(ValueError, match=match):
        fit_spring(st, StateVariableFilter(10.0, 1000.0), G_R, **kwargs)


def test_too_few_samples_to_choose_a_degree_are_refused():
    st = [{"theta_m": np.linspace(0.0, 1.0, 80), "theta_l": np.zeros(80),
           "tau_sea": np.zeros(80)}]
    with pytest.raises(ValueError, match=r"filtered samples are too few to choose the "
                                         r"spring's degree \(at least 100\)"):
        fit_spring(st, StateVariableFilter(10.0, 1000.0), G_R)


def test_calibrate_writes_the_characteristic_and_its_threshold_is_lower(recordings, capsys):
    curved, linear = recordings / "curved_cal.yaml", recordings / "linear_cal.yaml"
    src = str(recordings / "curved.csv")
    assert main(["calibrate", src, "--out", str(curved), *FIX_L]) == 0
    assert main(["calibrate", src, "--out", str(linear), "--spring-degree", "1", *FIX_L]) == 0
    j = MonitorConfig.from_mapping(load_node_parameters(curved, "sea_monitor")).joints[0]
    lin = MonitorConfig.from_mapping(load_node_parameters(linear, "sea_monitor")).joints[0]
    assert j.spring_terms == pytest.approx(TERMS, rel=0.05) and lin.spring_terms == ()
    assert j.gear_ratio == pytest.approx(G_R, abs=0.01) and j.k_eq == pytest.approx(K1, rel=0.01)
    # The linear fit folds the curve into G_r and a threshold three times as high.
    assert j.thresholds["torsional_spring"] < lin.thresholds["torsional_spring"] / 2.0
    text = curved.read_text(encoding="utf-8")
    assert re.search(r"# \| sea_joint \| 3 \| [0-9.]+ ± [0-9.]+, ", text)
    # The range it was fitted over is written with it: the deflections of the fit part (the
    # first half), past no play; the linear K_eq gets none.
    rec = read_recording(recordings / "curved.csv").joints["sea_joint"]
    half = rec.t.size // 2
    d = rec.signals["theta_m"][:half] / j.gear_ratio - rec.signals["theta_l"][:half]
    noise = 1.4826 * np.median(np.abs(np.diff(d) - np.median(np.diff(d)))) / np.sqrt(2.0)
    assert 1e-6 < noise < 1e-4  # the encoders' noise, tens of µrad, widens it 4 SDs a side
    assert j.spring_range_rad == pytest.approx((d.min() - 4 * noise, d.max() + 4 * noise),
                                               rel=1e-3)
    assert lin.spring_range_rad == ()
    assert "spring:\n" in text and "range_rad:" in text
    # and it is healthy on a fresh recording of the same joint (another seed)
    fresh = recordings / "fresh.csv"
    assert main(["record", str(fresh), "--params", str(recordings / "curved.yaml"),
                 "--duration-s", "20", "--seed", "99"]) == 0
    capsys.readouterr()
    assert main(["analyze", str(fresh), "--params", str(curved)]) == 0
    assert "healthy: no constraint raised a fault" in capsys.readouterr().out
    # A heavier load deflects the spring past the range: analyze says so, for how long
    doc = yaml.safe_load((recordings / "curved.yaml").read_text(encoding="utf-8"))
    doc["sea_simulator"]["ros__parameters"]["sea_joint"]["plant"]["gravity_torque"] = 55.0
    (recordings / "heavy.yaml").write_text(yaml.safe_dump(doc), encoding="utf-8")
    heavy = recordings / "heavy.csv"
    assert main(["record", str(heavy), "--params", str(recordings / "heavy.yaml"),
                 "--duration-s", "20", "--seed", "98"]) == 0
    capsys.readouterr()
    main(["analyze", str(heavy), "--params", str(curved)])
    out = capsys.readouterr().out
    found = re.search(r"WARN: sea_joint torsional_spring: the deflection was outside the "
                      r"calibrated range [-0-9.e]+ to [-0-9.e]+ rad for ([0-9.]+) s \(first at "
                      r"[0-9.]+ s\); there the characteristic is extrapolated", out)
    assert found and 1.0 < float(found.group(1)) < 20.0, out


def test_a_spring_degree_out_of_range_is_refused(recordings, capsys):
    with pytest.raises(ParameterError, match=r"the spring's degree must be an integer from 1 "
                                             r"to 5, or 0 to choose it by held-out error; "
                                             r"got 7"):
        CalibrationOptions(spring_degree=7).validate(1000.0)
    with pytest.raises(SystemExit) as exc:
        main(["calibrate", str(recordings / "paper.csv"), "--out", "x.yaml",
              "--spring-degree", "6"])
    assert exc.value.code == 2
    assert "invalid choice: '6'" in capsys.readouterr().err


def test_fix_k_eq_keeps_the_given_spring_and_its_gear_ratio(recordings):
    # A linear fit of G_r would take in the given curve (0.1 % here): it is kept as given.
    doc = yaml.safe_load((CONFIG / "paper_monitor.yaml").read_text(encoding="utf-8"))
    joint = doc["sea_monitor"]["ros__parameters"]["sea_joint"]
    joint.update({"k_eq": K1, "spring": {"terms": [-1.9e5, 9.5e6]}})
    given, out = recordings / "given.yaml", recordings / "fixed_cal.yaml"
    given.write_text(yaml.safe_dump(doc), encoding="utf-8")
    assert main(["calibrate", str(recordings / "curved.csv"), "--params", str(given),
                 "--out", str(out), "--fix", "k_eq,inductance"]) == 0
    j = MonitorConfig.from_mapping(load_node_parameters(out, "sea_monitor")).joints[0]
    assert (j.k_eq, j.gear_ratio, j.spring_terms) == (K1, G_R, (-1.9e5, 9.5e6))
    assert "gear_ratio [-] | 105 | 105 | - | fixed |" in out.read_text(encoding="utf-8")


def test_a_k_eq_kept_or_fixed_gets_no_characteristic():
    from sea_diagnostics.analysis import calibrate as cal
    from sea_diagnostics.analysis.identify import Estimate, RelationFit
    kept = RelationFit({"k_eq": Estimate("k_eq", 4583.7, fixed=True, kept="4000 ± 900"),
                        "gear_ratio": Estimate("gear_ratio", 105.0, 0.1)}, 0.3, 0.99, 1000, 5)
    # (no data is read: it returns before fitting anything)
    assert cal._with_characteristic(kept, None, [], None, CalibrationOptions(), {}, "x") \
        is kept


def test_a_gear_ratio_held_for_a_kept_spring_is_not_taken_for_nothing_determined(monkeypatch):
    """K_eq undetermined, G_r sharp, a characteristic given: K_eq kept, not refused."""
    from sea_diagnostics.analysis import calibrate as cal
    from sea_diagnostics.analysis.identify import Estimate, IdentificationError, RelationFit
    from sea_diagnostics.core.params import MonitorSettings

    def fit(sharp_gear):
        def fake(c, joint, settings, stretches, svf, fixed, values, friction, optional):
            est = {p: Estimate(p, v, fixed=True) for p, v in fixed.items()}
            est.setdefault("k_eq", Estimate("k_eq", 5000.0, 2000.0))
            est.setdefault("gear_ratio", Estimate("gear_ratio", 160.0,
                                                  0.01 if sharp_gear else 100.0))
            return RelationFit(est, 0.3, 0.99, 1000, 5)
        return fake

    joint = MonitorConfig.from_mapping(load_node_parameters(
        CONFIG / "paper_monitor.yaml", "sea_monitor")).joints[0]
    curved = dataclasses.replace(joint, spring_terms=TERMS)
    monkeypatch.setattr(cal, "_fit", fit(True))
    got = cal._fit_keeping("torsional_spring", curved, MonitorSettings(), [], None,
                           CalibrationOptions(), {}, "x")
    assert got.estimates["k_eq"].kept and got.estimates["gear_ratio"].fixed
    # nothing determined: refused, naming both
    monkeypatch.setattr(cal, "_fit", fit(False))
    with pytest.raises(IdentificationError, match=r"x: this data determines none of the "
                                                  r"torsional_spring model's parameters "
                                                  r"\(sea_joint\.k_eq = 5000 ± 2e\+03 N·m/rad "
                                                  r"\(95 %\); sea_joint\.gear_ratio = 160 ± "
                                                  r"100 \(95 %\);"):
        cal._fit_keeping("torsional_spring", joint, MonitorSettings(), [], None,
                         CalibrationOptions(), {}, "x")
    # all of it fixed on purpose: nothing to determine, nothing refused
    fixed = CalibrationOptions(fixed=("k_eq", "gear_ratio"))
    assert all(e.fixed for e in cal._fit_keeping("torsional_spring", joint, MonitorSettings(),
                                                 [], None, fixed, {}, "x").estimates.values())
