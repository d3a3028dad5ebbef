"""ReadingSplitter (nodes/conversions.py): a message's arrays into each joint's readings."""
import pytest

from sea_diagnostics.nodes.conversions import ReadingSplitter

pytestmark = pytest.mark.ros

WANTED = {"a": {"theta_l", "theta_m", "dtheta_m"}, "b": {"theta_l", "theta_m"}}


def test_readings_missing_joints_short_arrays_and_unknown_names():
    split = ReadingSplitter(WANTED).split
    readings, missing, unknown = split("joint_states", ["x", "b", "a"], ((1.0, 2.0, 3.0), (), ()))
    assert readings == {"a": {"theta_l": 3.0}, "b": {"theta_l": 2.0}}
    assert missing == {} and unknown == ["x"]
    # motor_states: position for both, velocity only for "a" (shorter than the names).
    readings, missing, _ = split("motor_states", ["a", "b"], ((10.0, 20.0), (0.5,), ()))
    assert readings == {"a": {"theta_m": 10.0, "dtheta_m": 0.5}, "b": {"theta_m": 20.0}}
    assert missing == {}
    readings, missing, _ = split("motor_states", ["b", "a"], ((10.0, 20.0), (0.5,), ()))
    assert readings == {"a": {"theta_m": 20.0}, "b": {"theta_m": 10.0}}
    assert missing == {"a": "velocity has 1 values for 2 names, none for a"}
    readings, missing, _ = split("joint_states", ["a"], ((1.0,), (), ()))
    assert readings == {"a": {"theta_l": 1.0}}
    assert missing == {"b": "joint b not in the message"}
    # A topic no joint reads from gives nothing.
    assert split("sea_torque", ["a", "b"], ((), (), (1.0, 2.0))) == ({}, {}, [])


def test_the_plan_follows_a_new_name_list_and_the_caller_cannot_spoil_it():
    splitter = ReadingSplitter(WANTED)
    names = ["a", "b"]
    first = splitter.split("joint_states", names, ((1.0, 2.0), (), ()))
    again = splitter.split("joint_states", names, ((3.0, 4.0), (), ()))
    assert first[0] == {"a": {"theta_l": 1.0}, "b": {"theta_l": 2.0}}
    assert again[0] == {"a": {"theta_l": 3.0}, "b": {"theta_l": 4.0}}
    again[1]["a"] = "spoiled"  # the missing dict returned is the caller's own
    assert splitter.split("joint_states", names, ((3.0, 4.0), (), ()))[1] == {}
    swapped = splitter.split("joint_states", ["b", "a"], ((1.0, 2.0), (), ()))[0]
    assert swapped == {"a": {"theta_l": 2.0}, "b": {"theta_l": 1.0}}
