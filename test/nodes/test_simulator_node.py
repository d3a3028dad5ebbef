"""The simulator node on real rclpy: topics, stamps, runtime faults, parameter refusals."""
from pathlib import Path

import numpy as np
import pytest
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from rosutil import ros_context, spin_until
from sea_diagnostics.io.topics import TOPICS
from sea_diagnostics.nodes.conversions import stamp_to_s
from sea_diagnostics.nodes.simulator_node import SimulatorNode
from sea_diagnostics.core.validation import ParameterError

CONFIG = Path(__file__).resolve().parents[2] / "config"
PARAMS = str(CONFIG / "paper_simulator.yaml")


def listen(ctx, executor, node_name="listener"):
    import rclpy
    node = rclpy.create_node(node_name, context=ctx)
    got = {t: [] for t in TOPICS}
    for t in TOPICS:
        node.create_subscription(JointState, t, lambda m, t=t: got[t].append(m),
                                 QoSProfile(depth=200,
                                            reliability=ReliabilityPolicy.BEST_EFFORT))
    executor.add_node(node)
    return node, got


def test_publishes_five_topics_with_one_stamp_per_cycle():
    with ros_context("--params-file", PARAMS) as (ctx, executor):
        sim = SimulatorNode(context=ctx)
        executor.add_node(sim)
        listener, got = listen(ctx, executor)
        try:
            assert spin_until(executor, lambda: all(len(v) >= 300 for v in got.values()))
            stamps = {t: [stamp_to_s(m.header.stamp) for m in v[:300]] for t, v in got.items()}
            ns = {t: [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in v[:300]]
                  for t, v in got.items()}
            for t, s in ns.items():
                assert set(np.diff(s)) == {1_000_000}, t  # exactly 1 ms apart
            common = set.intersection(*(set(s) for s in stamps.values()))
            assert len(common) >= 250  # the same stamps on every topic
            m = got["sea_torque"][0]
            assert list(m.name) == ["sea_joint"] and len(m.effort) == 1
            assert not m.position and not m.velocity
            assert 5.0 < m.effort[0] < 12.0  # holding 40 N·m sin(0.2) at the start
            assert len(got["motor_states"][0].velocity) == 1
            assert got["joint_states"][0].position[0] == pytest.approx(0.2, abs=1e-3)
        finally:
            listener.destroy_node()
            sim.destroy_node()


def test_realistic_profile_runs_in_the_node():
    # config/realistic_simulator.yaml: every nuisance on, the node's timing among them.
    realistic = str(CONFIG / "realistic_simulator.yaml")
    with ros_context("--params-file", realistic) as (ctx, executor):
        sim = SimulatorNode(context=ctx)
        executor.add_node(sim)
        listener, got = listen(ctx, executor)
        try:
            assert spin_until(executor, lambda: len(got["sea_torque"]) >= 300)
            assert sim.get_parameter("sea_joint.hysteresis.tau_sea").value == 0.1
            assert sim.get_parameter("sea_joint.plant.backlash_rad").value == 2.9e-4
            ns = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec
                  for m in got["sea_torque"][:300]]
            assert len(set(np.diff(ns))) > 10  # jittered, not on the exact grid
        finally:
            listener.destroy_node()
            sim.destroy_node()


def test_fault_changes_at_runtime_and_bad_changes_are_refused():
    with ros_context("--params-file", PARAMS) as (ctx, executor):
        sim = SimulatorNode(context=ctx)
        executor.add_node(sim)
        listener, got = listen(ctx, executor)
        try:
            results = sim.set_parameters([Parameter("sea_joint.fault.kind", value="spike")])
            assert not results[0].successful
            assert "sea_joint.fault.kind must be one of bias" in results[0].reason
            results = sim.set_parameters([Parameter("sea_joint.plant.k1", value=1.0)])
            assert not results[0].successful
            assert sim.config.joints[0].plant.k1 == pytest.approx(5729.5779513)
            results = sim.set_parameters_atomically([
                Parameter("sea_joint.fault.sensor", value="tau_sea"),
                Parameter("sea_joint.fault.kind", value="dropout"),
                Parameter("sea_joint.fault.start_s", value=0.0)])
            assert results.successful, results.reason
            assert spin_until(executor, lambda: len(got["sea_torque"]) >= 100)
            late = got["sea_torque"][-20:]
            assert all(np.isnan(m.effort[0]) for m in late)
            assert not np.isnan(got["joint_states"][-1].position[0])
        finally:
            listener.destroy_node()
            sim.destroy_node()


def test_bad_start_parameters_are_refused(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(Path(PARAMS).read_text().replace("k1: 5729.5779513", "k1: -5.0"))
    with ros_context("--params-file", str(bad)) as (ctx, _):
        with pytest.raises(ParameterError, match=r"sea_joint\.plant\.k1 must be > 0 N·m/rad, "
                                                 r"got -5\.0"):
            SimulatorNode(context=ctx)
