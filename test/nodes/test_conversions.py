"""
The monitor's message path: readings split per joint, and the fault flag's per-message check.

ReadingSplitter (nodes/conversions.py) turns a message's arrays into each joint's readings.
"""
import math

import pytest
from rclpy.serialization import serialize_message
from std_srvs.srv import Trigger

from nodeutil import MONITOR_YAML, resting_values
from rosutil import ros_context
from sea_diagnostics.nodes.conversions import ReadingSplitter, joint_state_messages, ns_to_stamp
from sea_diagnostics.nodes.monitor_node import MonitorNode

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


def test_columns_are_the_split_readings_by_signal_or_none_where_split_reports_missing():
    wanted = {"a": {"theta_l", "theta_m"}, "b": {"theta_l", "theta_m"}, "c": set(WANTED["a"])}
    splitter = ReadingSplitter(wanted)
    cases = [("joint_states", ["x", "b", "a"], ((1.0, 2.0, 3.0), (), ())),
             ("motor_states", ["b", "a", "c"], ((10.0, 20.0, 30.0), (0.5, 0.6, 0.7), ())),
             ("motor_states", ["c", "a", "b"], ((10.0, 20.0, 30.0), (0.5,), ())),
             ("motor_states", ["a", "b"], ((10.0,), (), ())),  # position short for b
             ("joint_states", ["a"], ((1.0,), (), ()))]  # b not in the message
    for topic, names, arrays in cases:
        readings, missing, _ = splitter.split(topic, names, arrays)
        for joints in (("a", "b"), ("b", "a"), ("b",), ("c",)):
            got = splitter.columns(topic, names, arrays, joints)
            if any(j in missing or j not in names for j in joints):
                assert got is None, (topic, names, joints)
            else:
                assert got == {s: tuple(readings[j][s] for j in joints)
                               for s in readings[joints[0]]}, (topic, names, joints)
    # a topic the joints need nothing of: empty, not None
    assert splitter.columns("sea_torque", ["a", "b"], ((), (), (1.0, 2.0)), ("a", "b")) == {}
    assert splitter.issues("joint_states", ["x", "a"]) == (
        {"b": "joint b not in the message", "c": "joint c not in the message"}, ["x"])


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


def test_a_fault_raised_by_the_first_sample_after_a_reset_raises_the_flag_at_once():
    """
    Raise the flag in the callback of the sample that latches, right after a reset too.

    The per-message check of the fault flag compares with each joint's fault when the flag was
    last worked out; a reset changes faults outside a message, so it must refresh that.
    Without, a fault latched again by the first sample after the reset would wait for the
    watchdog (up to 0.1 s) to reach ``sensor_fault``.
    """
    with ros_context("--params-file", MONITOR_YAML) as (ctx, _):
        node = MonitorNode(context=ctx)
        try:
            sup = node.supervisors["sea_joint"]
            rest = {k: [v] for k, v in resting_values(sup.joint).items()}
            k = [0]

            def feed(values, samples=1):
                for _ in range(samples):
                    k[0] += 1
                    stamp = ns_to_stamp(1_700_000_000 * 10**9 + k[0] * 10**6)
                    for topic, msg in joint_state_messages(["sea_joint"], stamp,
                                                           values).items():
                        node._on_message(topic, serialize_message(msg))
            settle = round(max(ch.warmup_s for ch in sup.monitor.channels.values()) * 1e3)
            feed(rest, settle + 50)
            node._publish_fault_if_changed()  # the watchdog's: the inputs are no longer stale
            assert node._fault_flag is False
            feed({**rest, "tau_sea": [math.nan]})
            assert sup.fault and node._fault_flag is True
            feed(rest, settle + 50)  # the filters restart after the NaN and warm up again
            answer = node._on_reset(Trigger.Request(), Trigger.Response())
            assert answer.success, answer.message
            assert node._fault_flag is False
            feed({**rest, "tau_sea": [math.nan]})
            assert sup.fault and node._fault_flag is True
        finally:
            node.destroy_node()
