"""
A seeded fuzz of the monitor through real rclpy, on every input topic.

3,000 malformed JointState messages (:mod:`sea_diagnostics.nodes.fuzz`: mismatched array
lengths, no names, duplicate and unknown names, every float special, absurd stamps) spread over
the five topics, then well-formed ones: no exception ever leaves a callback (the executor
would raise it here), the diagnostics keep coming, and the monitor still detects a fault
afterwards. bench/abuse.py times the callback on the same messages.
"""
import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus
from sensor_msgs.msg import JointState

from nodeutil import MONITOR_YAML, Feeder, Listener, kv, resting_values, status_name
from rosutil import ros_context, spin_until
from sea_diagnostics.io.topics import TOPICS
from sea_diagnostics.nodes.conversions import ns_to_stamp
from sea_diagnostics.nodes.fuzz import malformed_joint_state
from sea_diagnostics.nodes.monitor_node import MonitorNode

J = "sea_joint"
MESSAGES = 3000


def test_malformed_messages_on_every_topic_leave_the_monitor_alive_and_detecting():
    with ros_context("--params-file", MONITOR_YAML, "-p", "diagnostic_period_s:=0.1") as (
            ctx, ex):
        monitor = MonitorNode(context=ctx)
        ex.add_node(monitor)
        feeder, lis = Feeder(ctx, ex), Listener(ctx, ex)
        rng = np.random.default_rng(2026)
        try:
            for k in range(1, MESSAGES + 1):
                feeder.publish_raw(TOPICS[k % len(TOPICS)], malformed_joint_state(rng, J, k))
                if k % 10 == 0:  # in batches the best-effort queues (depth 100) can hold
                    spin_until(ex, lambda: monitor.messages >= k, 2.0)
            assert monitor.messages >= 0.99 * MESSAGES, monitor.messages
            counters = monitor.supervisors[J].counters
            assert sum(counters.values()) > 0 and monitor.unknown_joints > 0
            n = len(lis.diags)
            assert spin_until(ex, lambda: len(lis.diags) >= n + 3, 5.0)  # still publishing

            # Then well-formed readings: the joint settles, a reset is accepted, and a
            # 50 N·m torque bias is detected.
            good = resting_values(monitor.config.joints[0])
            t0_ns = 2_000_000 * 10**9  # after every fuzzed stamp but the absurd ones

            def taken(stamp_s):  # the frame of this stamp was handed on
                last = monitor.supervisors[J].joiner.last_stamp_s
                return last is not None and abs(last - stamp_s) < 1e-6

            def feed(first, count, values):
                for k in range(first, first + count):
                    feeder.publish(t0_ns + k * 10**6, [J], {s: [v] for s, v in values.items()})
                    stamp_s = (t0_ns + k * 10**6) * 1e-9
                    assert spin_until(ex, lambda: taken(stamp_s), 2.0), k
            feed(0, 800, good)
            answer = lis.reset()
            assert answer.success, answer.message
            assert not monitor.supervisors[J].fault
            feed(800, 300, dict(good, tau_sea=good["tau_sea"] + 50.0))
            st = lis.wait_status(status_name(J, "torsional_spring"),
                                 lambda s: s.level == DiagnosticStatus.ERROR, 5.0)
            assert st.level == DiagnosticStatus.ERROR, st.message
            assert kv(st)["latched"] == "true"
        finally:
            for node in (monitor, feeder.node, lis.node):
                node.destroy_node()


def test_a_message_with_100000_names_is_ignored_and_counted_and_stalls_nothing():
    # (its cost is measured by bench/abuse.py, not asserted here)
    with ros_context("--params-file", MONITOR_YAML, "-p", "diagnostic_period_s:=0.1") as (
            ctx, ex):
        monitor = MonitorNode(context=ctx)
        ex.add_node(monitor)
        feeder, lis = Feeder(ctx, ex), Listener(ctx, ex)
        try:
            msg = JointState()
            msg.header.stamp = ns_to_stamp(1_000 * 10**9)
            msg.name = [f"joint_{k}" for k in range(100_000)]
            msg.position = [0.0] * 100_000
            for topic in TOPICS:
                feeder.publish_raw(topic, msg)
            assert spin_until(ex, lambda: monitor.messages >= len(TOPICS), 20.0)
            assert monitor.oversized_messages == len(TOPICS)
            n = len(lis.diags)
            assert spin_until(ex, lambda: len(lis.diags) >= n + 2, 5.0)
            st = lis.wait_status("sea_monitor: inputs",
                                 lambda s: kv(s)["count.oversized_messages"] == "5")
            assert kv(st)["count.oversized_messages"] == "5"
            warned = [s for arr in lis.diags for s in arr.status
                      if s.name == "sea_monitor: inputs" and s.level == DiagnosticStatus.WARN]
            assert warned[-1].message.endswith(
                "a message with 100000 names, more than 1024: ignored")
            # Fewer names are read, and the status names a few of the unknown ones.
            msg.name, msg.position = msg.name[:1000], msg.position[:1000]
            feeder.publish_raw("joint_states", msg)
            expected = ("joint_states: unknown joints joint_0, joint_1, joint_2, joint_3, "
                        "joint_4 ... (1000 names)")
            assert spin_until(ex, lambda: any(s.message == expected for arr in lis.diags
                                              for s in arr.status), 5.0)
        finally:
            for node in (monitor, feeder.node, lis.node):
                node.destroy_node()
