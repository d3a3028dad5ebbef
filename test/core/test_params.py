"""Parameter validation: every bad value is refused with a message naming it."""
import copy
import math

import pytest

from sea_diagnostics.core.params import (PAPER_CONSTRAINTS, JointParams, MonitorConfig,
                                         MonitorSettings)
from sea_diagnostics.core.validation import ParameterError, split_prefix


def joint_section(monitor_params):
    """Return the joint's parameters with dotted keys, as load_node_parameters returns them."""
    return split_prefix(monitor_params, "sea_joint")


def test_paper_config_loads(monitor_config):
    j = monitor_config.joints[0]
    assert j.name == "sea_joint"
    # docs/method.md, the paper's scenario: K_eq = 80 N·m/deg, G_r = 105, threshold 12 N·m, 5 Hz.
    assert j.k_eq == pytest.approx(80.0 * 180.0 / math.pi, rel=1e-9)
    assert j.gear_ratio == 105.0
    assert j.thresholds["torsional_spring"] == 12.0
    assert monitor_config.settings.filter_cutoff_hz == 5.0
    assert j.constraints == PAPER_CONSTRAINTS


def test_params_are_immutable(monitor_config):
    j = monitor_config.joints[0]
    with pytest.raises(AttributeError):
        j.k_eq = 1.0
    with pytest.raises(TypeError):
        j.thresholds["torsional_spring"] = 1.0


def test_dotted_and_nested_keys_are_the_same(monitor_params):
    nested = {"joints": ["sea_joint"], "sea_joint": {}}
    for key, value in joint_section(monitor_params).items():
        group, _, leaf = key.partition(".")
        if leaf:
            nested["sea_joint"].setdefault(group, {})[leaf] = value
        else:
            nested["sea_joint"][key] = value
    dotted = {"joints": ["sea_joint"],
              **{f"sea_joint.{k}": v for k, v in joint_section(monitor_params).items()}}
    assert MonitorConfig.from_mapping(nested) == MonitorConfig.from_mapping(dotted)


@pytest.mark.parametrize("key, value, match", [
    ("k_eq", -3.0, r"sea_joint\.k_eq must be > 0 N·m/rad, got -3\.0"),
    ("k_eq", 0.0, r"sea_joint\.k_eq must be > 0 N·m/rad, got 0\.0"),
    ("k_sea", 0, r"sea_joint\.k_sea must be > 0 N·m/rad, got 0"),
    ("gear_ratio", 0.0, r"sea_joint\.gear_ratio must be > 0, got 0\.0"),
    ("inertia", -1.0, r"sea_joint\.inertia must be > 0 kg·m², got -1\.0"),
    ("damping", -0.1, r"sea_joint\.damping must be >= 0 N·m·s/rad, got -0\.1"),
    ("k_t", math.nan, r"sea_joint\.k_t must be a finite number > 0 N·m/A, got nan"),
    ("resistance", math.inf, r"sea_joint\.resistance must be a finite number > 0 Ω, got inf"),
    ("inductance", -1e-3, r"sea_joint\.inductance must be >= 0 H, got -0\.001"),
    ("k_e", "0.07", r"sea_joint\.k_e must be a finite number > 0 V·s/rad, got '0\.07'"),
    ("k_e", True, r"sea_joint\.k_e must be a finite number > 0 V·s/rad, got True"),
    ("velocity_source", "encoder",
     r"sea_joint\.velocity_source must be one of differentiate, measured; got 'encoder'"),
    ("k_eqq", 1.0, r"sea_joint\.k_eqq is not a joint parameter; allowed: "),
    ("spring.terms", 65.6, r"sea_joint\.spring\.terms must be a list of numbers, got 65\.6"),
    ("spring.terms", [1.0, math.nan],
     r"sea_joint\.spring\.terms must be a finite number in N·m/rad\^k, got nan"),
    ("spring.terms", [1.0, 2.0, 3.0, 4.0, 5.0],
     r"sea_joint\.spring\.terms must hold at most 4 numbers \(c_2 \.\.\. c_5\), got 5: "
     r"\[1\.0, 2\.0, 3\.0, 4\.0, 5\.0\]"),
    ("spring.range_rad", [0.005, 0.002], r"sea_joint\.spring\.range_rad must be empty or two "
                                         r"finite deflections, the lower first; got "
                                         r"\[0\.005, 0\.002\]"),
    ("spring.range_rad", [0.001], r"sea_joint\.spring\.range_rad must be empty or two "
                                  r"finite deflections, the lower first; got \[0\.001\]"),
    ("spring.range_rad", [0.001, math.inf],
     r"sea_joint\.spring\.range_rad must be a finite number in rad, got inf"),
])
def test_bad_joint_value_is_refused(monitor_params, key, value, match):
    section = joint_section(monitor_params)
    section[key] = value
    with pytest.raises(ParameterError, match=match):
        JointParams.from_mapping("sea_joint", section)


@pytest.mark.parametrize("key", ["gear_ratio", "k_eq", "k_sea", "inertia", "damping", "k_t",
                                 "resistance", "k_e"])
def test_missing_joint_value_is_refused(monitor_params, key):
    section = joint_section(monitor_params)
    del section[key]
    with pytest.raises(ParameterError, match=rf"sea_joint\.{key} is missing; it must be"):
        JointParams.from_mapping("sea_joint", section)


def test_inductance_defaults_to_zero(monitor_params):
    section = joint_section(monitor_params)
    del section["inductance"]
    assert JointParams.from_mapping("sea_joint", section).inductance == 0.0


@pytest.mark.parametrize("constraint, unit", [("torsional_spring", "N·m"),
                                              ("joint_dynamics", "N·m"),
                                              ("electrical_motor", "V")])
@pytest.mark.parametrize("value", [0.0, -1.0])
def test_threshold_must_be_positive(monitor_params, constraint, unit, value):
    section = joint_section(monitor_params)
    section[f"threshold.{constraint}"] = value
    with pytest.raises(ParameterError,
                       match=rf"sea_joint\.threshold\.{constraint} must be > 0 {unit}, got"):
        JointParams.from_mapping("sea_joint", section)


def test_missing_threshold_of_enabled_constraint(monitor_params):
    section = joint_section(monitor_params)
    del section["threshold.joint_dynamics"]
    with pytest.raises(ParameterError,
                       match=r"sea_joint\.threshold\.joint_dynamics is missing; it must be a "
                             r"number > 0 N·m"):
        JointParams.from_mapping("sea_joint", section)
    # Not needed when that constraint is disabled.
    section["constraints"] = ["torsional_spring", "electrical_motor"]
    j = JointParams.from_mapping("sea_joint", section)
    assert j.constraints == ("torsional_spring", "electrical_motor")


@pytest.mark.parametrize("value, match", [
    (["torsional"], r"sea_joint\.constraints must be one of torsional_spring, joint_dynamics, "
                    r"electrical_motor, motor_dynamics, motor_velocity; got 'torsional'"),
    (["torsional_spring", "motor_velocity"],
     r"sea_joint\.constraints must not hold motor_velocity unless velocity_source is measured: "
     r"it checks the measured dtheta_m against theta_m; got velocity_source 'differentiate'"),
    ([], r"sea_joint\.constraints must be a non-empty list"),
    ("torsional_spring", r"sea_joint\.constraints must be a non-empty list"),
    (["torsional_spring", "torsional_spring"],
     r"sea_joint\.constraints must not repeat a constraint"),
])
def test_bad_constraint_list(monitor_params, value, match):
    section = joint_section(monitor_params)
    section["constraints"] = value
    with pytest.raises(ParameterError, match=match):
        JointParams.from_mapping("sea_joint", section)


def test_joint_name_must_be_a_string():
    with pytest.raises(ParameterError, match=r"joint names must be non-empty strings, got ''"):
        JointParams.from_mapping("", {})


@pytest.mark.parametrize("key, value, match", [
    ("sample_rate_hz", 0.0, r"sample_rate_hz must be > 0 Hz, got 0\.0"),
    ("filter.cutoff_hz", 500.0, r"filter\.cutoff_hz must be > 0 Hz and < 500 Hz, got 500\.0"),
    ("filter.cutoff_hz", -5.0, r"filter\.cutoff_hz must be > 0 Hz and < 500 Hz, got -5\.0"),
    ("filter.mode", "moving_average",
     r"filter\.mode must be one of abs_then_filter, filter_then_abs; got 'moving_average'"),
    ("differentiator.cutoff_hz", 600.0, r"differentiator\.cutoff_hz must be > 0 Hz and < 500"),
    ("warn_fraction", 1.5, r"warn_fraction must be > 0 and <= 1, got 1\.5"),
    ("warn_fraction", 0.0, r"warn_fraction must be > 0 and <= 1, got 0\.0"),
    ("latch_faults", "yes", r"latch_faults must be true or false, got 'yes'"),
    ("min_violation_s", -0.01, r"min_violation_s must be >= 0 s, got -0\.01"),
    ("stale_timeout_s", 0.0, r"stale_timeout_s must be > 0 s, got 0\.0"),
    ("stale_is_fault", 1, r"stale_is_fault must be true or false, got 1"),
    ("sync_tolerance_s", -1.0, r"sync_tolerance_s must be >= 0 s, got -1\.0"),
    ("diagnostic_period_s", 0.0, r"diagnostic_period_s must be > 0 s, got 0\.0"),
    ("qos_depth", 0, r"qos_depth must be an integer >= 1, got 0"),
    ("qos_depth", 1.5, r"qos_depth must be an integer >= 1, got 1\.5"),
])
def test_bad_setting_is_refused(key, value, match):
    with pytest.raises(ParameterError, match=match):
        MonitorSettings.from_mapping({key: value})


def test_default_settings_are_the_contract():
    # The contract of docs/design.md; sync_tolerance_s departs from the brief's 0.0005 s there
    # (Departures from the first brief).
    s = MonitorSettings.from_mapping({})
    assert (s.sample_rate_hz, s.filter_cutoff_hz, s.filter_mode, s.warn_fraction,
            s.latch_faults, s.stale_timeout_s, s.stale_is_fault, s.sync_tolerance_s,
            s.diagnostic_period_s) == (1000.0, 5.0, "abs_then_filter", 0.8, True, 0.5, True,
                                       5e-5, 0.5)


@pytest.mark.parametrize("joints, match", [
    (None, r"joints must be a non-empty list of joint names, got None"),
    ([], r"joints must be a non-empty list of joint names, got \[\]"),
    ("sea_joint", r"joints must be a non-empty list of joint names, got 'sea_joint'"),
    (["sea_joint", "sea_joint"], r"joints must not repeat a name"),
    (["sea_joint", "elbow"], r"elbow\.gear_ratio is missing"),
    ([1], r"joints must be a non-empty list of joint names, got \[1\]"),
    ([""], r"joints must be a non-empty list of joint names, got \[''\]"),
])
def test_bad_joint_list(monitor_params, joints, match):
    params = copy.deepcopy(monitor_params)
    params["joints"] = joints
    with pytest.raises(ParameterError, match=match):
        MonitorConfig.from_mapping(params)


def test_unknown_node_parameter_is_refused(monitor_params):
    params = dict(monitor_params)
    params["filter.cutof_hz"] = 50.0
    with pytest.raises(ParameterError, match=r"filter\.cutof_hz is not a monitor parameter; "
                                             r"allowed: .*filter\.cutoff_hz"):
        MonitorConfig.from_mapping(params)
    # What every rclpy node may carry is accepted.
    params = dict(monitor_params, use_sim_time=False)
    params["qos_overrides./diagnostics.publisher.depth"] = 10
    MonitorConfig.from_mapping(params)


def test_rigid_joint_parameters(monitor_params):
    section = {k: v for k, v in joint_section(monitor_params).items()
               if k not in ("k_eq", "k_sea", "resistance", "k_e", "inductance")}
    section.update(transmission="rigid", constraints=["joint_dynamics"],
                   threshold={"joint_dynamics": 3.0})
    j = JointParams.from_mapping("arm_4", section)
    assert j.k_sea == math.inf and math.isnan(j.k_eq) and math.isnan(j.resistance)
    with pytest.raises(ParameterError, match=r"arm_4\.constraints must not hold "
                                             r"torsional_spring for transmission rigid"):
        JointParams.from_mapping("arm_4", dict(section, constraints=["torsional_spring",
                                                                     "joint_dynamics"]))
    with pytest.raises(ParameterError, match=r"arm_4\.k_sea must not be given for "
                                             r"transmission rigid"):
        JointParams.from_mapping("arm_4", dict(section, k_sea=5000.0))
    # A series elastic joint still needs every parameter of the constraints it evaluates.
    with pytest.raises(ParameterError, match=r"arm_4\.k_sea is missing"):
        JointParams.from_mapping("arm_4", dict(section, transmission="series_elastic"))
    with pytest.raises(ParameterError, match=r"arm_4\.inertia is missing"):
        JointParams.from_mapping("arm_4", {k: v for k, v in section.items() if k != "inertia"})


def test_a_spring_characteristic_is_read_and_refused_on_a_rigid_joint(monitor_params):
    section = joint_section(monitor_params)
    section["spring.terms"] = [65.6, -1.0e4]
    assert JointParams.from_mapping("sea_joint", section).spring_terms == (65.6, -1.0e4)
    assert JointParams.from_mapping("sea_joint", joint_section(monitor_params)).spring_terms \
        == ()
    rigid = {k: v for k, v in section.items() if k not in ("k_sea", "k_eq")}
    rigid.update({"transmission": "rigid", "constraints": ["joint_dynamics"]})
    with pytest.raises(ParameterError, match=r"sea_joint\.spring\.terms must be empty for "
                                             r"transmission rigid: a rigid joint has no series "
                                             r"spring; got \[65\.6, -10000\.0\]"):
        JointParams.from_mapping("sea_joint", rigid)
    del rigid["spring.terms"]
    rigid["spring.range_rad"] = [0.001, 0.002]
    with pytest.raises(ParameterError, match=r"sea_joint\.spring\.range_rad must be empty or "
                                             r"two finite deflections, the lower first \(and "
                                             r"empty for transmission rigid\); got "
                                             r"\[0\.001, 0\.002\]"):
        JointParams.from_mapping("sea_joint", rigid)
    section["spring.range_rad"] = [-0.001, 0.008]
    assert JointParams.from_mapping("sea_joint", section).spring_range_rad == (-0.001, 0.008)
