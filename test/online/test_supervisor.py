"""JointSupervisor: freshness only from readings the joiner took; never-received is stale."""
import pytest

from sea_diagnostics.online.supervisor import Health, JointSupervisor


@pytest.fixture()
def sup(monitor_config):
    return JointSupervisor(monitor_config.joints[0], monitor_config.settings)


def frame(joint):
    i_m = 10.0 / (joint.k_t * joint.gear_ratio)
    return {"theta_l": 1.2, "theta_m": joint.gear_ratio * (1.2 + 10.0 / joint.k_eq),
            "tau_sea": 10.0, "i_m": i_m, "v_m": joint.resistance * i_m}


def test_never_received_is_stale_at_once(sup):
    assert sup.stale("torsional_spring", 0.0) == ["theta_m", "theta_l", "tau_sea"]


def test_frozen_stamps_go_stale(sup, monitor_config):
    values = frame(monitor_config.joints[0])
    sup.add(100.0, values, received_s=0.0)
    assert not sup.any_stale(0.1)
    for k in range(1, 30):  # the driver keeps sending, with its stamp stuck
        sup.add(100.0, values, received_s=0.1 * k)
    assert sup.counters["repeated_stamps"] > 0
    assert sup.any_stale(2.9)
    st = {s.constraint: s for s in sup.statuses(2.9)}
    assert st["torsional_spring"].level == Health.STALE


def test_a_zero_stamp_before_any_other_is_counted_not_a_crash(sup, monitor_config):
    # (the refusal messages were all formatted eagerly, the late one with no last stamp yet)
    assert sup.add(0.0, frame(monitor_config.joints[0]), received_s=0.0) == []
    assert sup.counters["zero_stamps"] == 1
    assert sup.last_problem == "message with a zero stamp"


def test_a_stamp_that_is_not_a_number_is_refused_and_the_next_one_taken(sup, monitor_config):
    # (a NaN stamp had been joined, and the clock then failed on the next stamp: the fuzz)
    values = frame(monitor_config.joints[0])
    assert sup.add(float("nan"), values, received_s=0.0) == []
    assert sup.counters["bad_stamps"] == 1 and sup.last_problem == "message stamped nan"
    assert sup.add(1.0, values, received_s=0.001) != []


@pytest.mark.parametrize("bad, text", [
    (float("nan"), "tau_sea reading is nan at 1700000003.000 s"),
    (3e5, "tau_sea reading 300000 N·m is beyond +-100000 at 1700000003.000 s"),
])
def test_a_fault_latched_by_a_failed_reading_says_which_and_when(sup, monitor_config, bad, text):
    values = frame(monitor_config.joints[0])
    t0 = 1700000000.0
    for k in range(3000):  # 3 s at rest, past every warm-up
        sup.add(t0 + k / 1000.0, values, received_s=k / 1000.0)
    assert sup.latches == []
    sup.add(t0 + 3.0, dict(values, tau_sea=bad), received_s=3.0)
    # each newly latched fault is queued once, for the node to log
    assert sorted(sup.latches) == [("joint_dynamics", t0 + 3.0), ("torsional_spring", t0 + 3.0)]
    assert sup.latch_reason("torsional_spring") == text
    sup.latches.clear()
    st = {s.constraint: s for s in sup.statuses(3.0)}
    for c in ("torsional_spring", "joint_dynamics"):  # the two that read tau_sea
        assert st[c].level == Health.ERROR
        # (the period's input problems follow, as on every status)
        assert st[c].message.startswith(f"fault latched: {text}; last input problem: ")
    assert st["electrical_motor"].level == Health.OK
    # Healed and reset: the cause goes with the fault; a later residual fault says its level.
    for k in range(1, 3001):  # the filters restarted after the failed reading: warm up again
        sup.add(t0 + 3.0 + k / 1000.0, values, received_s=3.0 + k / 1000.0)
    assert sup.clear_faults() == (True, "faults cleared")
    for k in range(1, 101):  # 0.1 s of a 50 N·m bias
        sup.add(t0 + 6.0 + k / 1000.0, dict(values, tau_sea=values["tau_sea"] + 50.0),
                received_s=6.0 + k / 1000.0)
    st = {s.constraint: s for s in sup.statuses(6.1)}
    assert st["torsional_spring"].message.startswith("fault latched: filtered residual above")
    assert {c for c, _ in sup.latches} == {"torsional_spring", "joint_dynamics"}
    assert all(t0 + 6.0 < at_s <= t0 + 6.1 for _, at_s in sup.latches)


def test_the_status_of_each_evaluation_names_what_it_shows(monitor_config):
    # A joint at rest with its readings consistent, then a 0.5 N·m torque bias: under the
    # paper's spring threshold of 12 N·m, 0.5 / 0.3 - 0.25 = 1.42 SDs a sample for the CUSUM
    # (sigma 0.3 N·m, no whitening), past h = 20 in 15 samples.
    import dataclasses
    from types import MappingProxyType

    from sea_diagnostics.core.params import CusumParams
    base = monitor_config.joints[0]
    cusum = {"torsional_spring": CusumParams(20.0, 0.3),
             "joint_dynamics": CusumParams(20.0, 0.3, beside=True)}
    joint = dataclasses.replace(base, cusum=MappingProxyType(cusum))
    sup = JointSupervisor(joint, monitor_config.settings)
    values = frame(joint)
    t0 = 1700000000.0
    for k in range(3000):
        sup.add(t0 + k / 1000.0, values, received_s=k / 1000.0)
    for k in range(3000, 3100):
        sup.add(t0 + k / 1000.0, dict(values, tau_sea=10.5), received_s=k / 1000.0)
    st = {s.constraint: s for s in sup.statuses(3.1)}
    spring = dict(st["torsional_spring"].values)
    assert st["torsional_spring"].level == Health.ERROR
    assert st["torsional_spring"].message.startswith(
        "fault latched: CUSUM statistic above h = 20 SD since 1700000003.01")
    assert float(spring["cusum_statistic [SD]"]) == pytest.approx(40.0)  # at its cap, 2 h
    assert spring["cusum_threshold [SD]"] == "20" and spring["threshold [N·m]"] == "12"
    detected = float(spring["detection_stamp [s]"]) - t0 - 3.0
    assert detected == pytest.approx(0.014, abs=0.0015)
    both = dict(st["joint_dynamics"].values)
    assert set(both) >= {"ratio_to_limit [1]", "threshold [1]", "cusum_threshold [SD]",
                         "threshold [N·m]", "cusum_sigma [N·m]"}
    assert "filtered_residual [V]" in dict(st["electrical_motor"].values)
    ok, why = sup.clear_faults()
    assert not ok and "torsional_spring: CUSUM statistic 40 still above threshold 20" in why


def test_a_deflection_outside_the_calibrated_range_is_a_warning(monitor_config):
    # At rest holding 10 N·m the spring deflects 10 / K_eq = 2.18 mrad, past a range fitted up
    # to 1.5 mrad: the spring's status says so (and its residual is still zero, a linear
    # spring's tangent being itself). Holding 5 N·m, 1.09 mrad, is inside: ok again.
    import dataclasses
    joint = dataclasses.replace(monitor_config.joints[0], spring_range_rad=(0.0005, 0.0015))
    sup = JointSupervisor(joint, monitor_config.settings)
    values = frame(joint)
    t0 = 1700000000.0
    for k in range(3000):
        sup.add(t0 + k / 1000.0, values, received_s=k / 1000.0)
    st = {s.constraint: s for s in sup.statuses(3.0)}
    spring = st["torsional_spring"]
    assert spring.level == Health.WARN
    assert spring.message == ("spring deflection 0.00218166 rad outside the calibrated range "
                              "0.0005 to 0.0015 rad: the characteristic is extrapolated, and "
                              "the residual evaluated less the extrapolation's band")
    assert dict(spring.values)["deflection_outside_range [rad]"] == "0.00218166"
    assert dict(spring.values)["calibrated_range [rad]"] == "0.0005 to 0.0015"
    assert float(dict(spring.values)["residual [N·m]"]) == pytest.approx(0.0, abs=1e-9)
    lighter = dict(values, tau_sea=5.0,
                   theta_m=joint.gear_ratio * (values["theta_l"] + 5.0 / joint.k_eq))
    for k in range(3000, 3010):
        sup.add(t0 + k / 1000.0, lighter, received_s=k / 1000.0)
    st = {s.constraint: s for s in sup.statuses(3.01)}
    assert st["torsional_spring"].level == Health.OK
    assert dict(st["torsional_spring"].values)["deflection_outside_range [rad]"] == "nan"
    # without a range, neither the warning nor its values
    plain = JointSupervisor(monitor_config.joints[0], monitor_config.settings)
    for k in range(3000):
        plain.add(t0 + k / 1000.0, values, received_s=k / 1000.0)
    st = {s.constraint: s for s in plain.statuses(3.0)}
    assert st["torsional_spring"].level == Health.OK
    assert "calibrated_range [rad]" not in dict(st["torsional_spring"].values)
