"""
Bad input never crashes the monitor and never passes silently.

Each case gives a diagnostic that says what was wrong, with a counter in its KeyValues.
"""
import math

import pytest
from diagnostic_msgs.msg import DiagnosticStatus
from sensor_msgs.msg import JointState

from nodeutil import MONITOR_YAML, Feeder, Listener, kv, resting_values, status_name
from rosutil import ros_context, spin_until
from sea_diagnostics.nodes.conversions import ns_to_stamp
from sea_diagnostics.nodes.monitor_node import MonitorNode

J = "sea_joint"
T0_NS = 1_000 * 10**9
MS = 10**6


@pytest.fixture()
def rig():
    with ros_context("--params-file", MONITOR_YAML, "-p", "diagnostic_period_s:=0.1") as (
            ctx, ex):
        monitor = MonitorNode(context=ctx)
        ex.add_node(monitor)
        feeder = Feeder(ctx, ex)
        lis = Listener(ctx, ex)
        joint = monitor.config.joints[0]
        good = resting_values(joint)
        sup = lambda: monitor.supervisors[J]  # noqa: E731

        def feed(k, values=None, topics=None, names=(J,)):
            """Publish frame k (stamp T0 + k ms) and spin until the monitor has taken it."""
            vals = {s: [v] * len(names) for s, v in (values or good).items()}
            kw = {} if topics is None else {"topics": topics}
            before = sum(sup().counters.values())
            stamp_s = (T0_NS + k * MS) * 1e-9
            feeder.publish(T0_NS + k * MS, list(names), vals, **kw)
            # Taken: the frame was handed on, or something was counted against it.
            spin_until(ex, lambda: sup().joiner.last_stamp_s == pytest.approx(stamp_s)
                       or sum(sup().counters.values()) != before, 2.0)

        try:
            for k in range(1, 21):
                feed(k)
            yield monitor, feeder, lis, ex, feed, good
        finally:
            for n in (monitor, feeder.node, lis.node):
                n.destroy_node()


def fresh_status(lis, ex, constraint, counter, timeout_s=5.0):
    name = status_name(J, constraint)
    st = lis.wait_status(name, lambda s: counter in kv(s), timeout_s)
    assert st is not None and counter in kv(st), (counter, st and kv(st))
    return st


def still_alive(lis, ex):
    n = len(lis.diags)
    assert spin_until(ex, lambda: len(lis.diags) >= n + 2, 5.0)


def test_nan_torque_is_a_failed_torque_sensor(rig):
    monitor, feeder, lis, ex, feed, good = rig
    feed(21, dict(good, tau_sea=math.nan))
    for c in ("torsional_spring", "joint_dynamics"):
        st = fresh_status(lis, ex, c, "count.non_finite.tau_sea")
        st = lis.wait_status(st.name, lambda s: s.level == DiagnosticStatus.ERROR)
        assert st.level == DiagnosticStatus.ERROR
        assert "tau_sea reading is nan" in st.message
    assert lis.status(status_name(J, "electrical_motor")).level != DiagnosticStatus.ERROR
    assert spin_until(ex, lambda: lis.flags and lis.flags[-1].data is True)
    still_alive(lis, ex)


def test_absurd_current_is_a_failed_current_sensor(rig):
    monitor, feeder, lis, ex, feed, good = rig
    feed(21, dict(good, i_m=1e7))
    st = fresh_status(lis, ex, "electrical_motor", "count.absurd.i_m")
    st = lis.wait_status(st.name, lambda s: s.level == DiagnosticStatus.ERROR)
    assert "i_m reading 1e+07 A is beyond +-10000" in st.message
    assert lis.status(status_name(J, "joint_dynamics")).level == DiagnosticStatus.ERROR


def test_array_shorter_than_name(rig):
    monitor, feeder, lis, ex, feed, good = rig
    msg = JointState(name=[J], effort=[])
    msg.header.stamp = ns_to_stamp(T0_NS + 21 * MS)
    feeder.publish_raw("sea_torque", msg)
    st = fresh_status(lis, ex, "torsional_spring", "count.missing.sea_torque")
    assert int(kv(st)["count.missing.sea_torque"]) >= 1
    assert "effort has 0 values for 1 names, none for sea_joint" in st.message
    still_alive(lis, ex)


def test_unknown_joint_is_reported_by_the_inputs_status(rig):
    monitor, feeder, lis, ex, feed, good = rig
    feed(21, names=(J, "ghost"))
    st = lis.wait_status("sea_monitor: inputs", lambda s: "ghost" in s.message)
    assert st.level == DiagnosticStatus.WARN
    assert "unknown joints ghost" in st.message
    assert int(kv(st)["count.unknown_joints"]) >= 1


def test_joint_missing_from_a_message(rig):
    monitor, feeder, lis, ex, feed, good = rig
    vals = {"i_m": [1.0]}
    feeder.publish(T0_NS + 21 * MS, ["other"], vals, topics=("motor_current",))
    st = fresh_status(lis, ex, "joint_dynamics", "count.missing.motor_current")
    assert "motor_current: joint sea_joint not in the message" in st.message


def test_zero_stamp_is_refused(rig):
    monitor, feeder, lis, ex, feed, good = rig
    feeder.publish(0, [J], {s: [v] for s, v in good.items()})
    st = fresh_status(lis, ex, "torsional_spring", "count.zero_stamps")
    assert "message with a zero stamp" in st.message


def test_repeated_stamp_is_refused(rig):
    monitor, feeder, lis, ex, feed, good = rig
    feed(20)
    st = fresh_status(lis, ex, "torsional_spring", "count.repeated_stamps")
    assert "repeated stamp 1000.020000 s" in st.message


def test_late_reading_is_refused(rig):
    monitor, feeder, lis, ex, feed, good = rig
    feed(10, topics=("sea_torque",))
    st = fresh_status(lis, ex, "torsional_spring", "count.late_readings")
    assert "late reading at 1000.010000 s" in st.message


def test_stamps_going_backwards_restart_the_joint(rig):
    monitor, feeder, lis, ex, feed, good = rig
    feed(-20_000)  # 20 s back: a simulator restart
    st = fresh_status(lis, ex, "joint_dynamics", "count.stamp_restarts")
    assert "stamp went back from 1000.020000 s to 980.000000 s: restarted" in st.message
    assert kv(st)["warming_up"] == "true"
    for k in range(-19_999, -19_990):
        feed(k)
    assert monitor.supervisors[J].joiner.last_stamp_s == pytest.approx(980.009)
    still_alive(lis, ex)
