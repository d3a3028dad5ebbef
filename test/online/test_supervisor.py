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
