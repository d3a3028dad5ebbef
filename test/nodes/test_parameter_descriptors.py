"""
What `ros2 param describe` shows: descriptions, ranges and read-only flags from the definitions.

Asked over the real DescribeParameters service of running nodes, as ros2 param does.
"""
import math

from rcl_interfaces.srv import DescribeParameters

import rclpy
from nodeutil import MONITOR_YAML, SIMULATOR_YAML
from rosutil import ros_context, spin_until
from sea_diagnostics.nodes.monitor_node import MonitorNode
from sea_diagnostics.nodes.simulator_node import SimulatorNode


def describe(ctx, ex, node_name, names):
    client_node = rclpy.create_node("test_describer", context=ctx)
    ex.add_node(client_node)
    try:
        client = client_node.create_client(DescribeParameters, f"/{node_name}/describe_parameters")
        assert client.wait_for_service(timeout_sec=5.0)
        future = client.call_async(DescribeParameters.Request(names=names))
        assert spin_until(ex, future.done, 5.0)
        return dict(zip(names, future.result().descriptors))
    finally:
        client_node.destroy_node()


def test_monitor_descriptors_carry_units_ranges_and_read_only():
    with ros_context("--params-file", MONITOR_YAML) as (ctx, ex):
        node = MonitorNode(context=ctx)
        ex.add_node(node)
        try:
            d = describe(ctx, ex, "sea_monitor", [
                "sea_joint.k_eq", "warn_fraction", "filter.cutoff_hz", "qos_depth", "joints",
                "sea_joint.threshold.torsional_spring", "filter.mode"])
        finally:
            node.destroy_node()
    k_eq = d["sea_joint.k_eq"]
    assert k_eq.description == "K_eq, stiffness of spring and gear train in series, eq. (3) " \
                               "[N·m/rad]"
    assert k_eq.additional_constraints == "> 0 N·m/rad"
    (r,) = k_eq.floating_point_range
    assert (r.from_value, r.to_value, r.step) == (0.0, math.inf, 0.0)
    assert not k_eq.read_only
    (r,) = d["warn_fraction"].floating_point_range
    assert (r.from_value, r.to_value) == (0.0, 1.0)
    cutoff = d["filter.cutoff_hz"]
    assert cutoff.additional_constraints == "> 0 Hz and < sample_rate_hz / 2"
    assert d["qos_depth"].read_only and d["joints"].read_only
    (r,) = d["qos_depth"].integer_range
    assert (r.from_value, r.step) == (1, 1)
    assert d["sea_joint.threshold.torsional_spring"].additional_constraints == "> 0 N·m"
    assert d["filter.mode"].additional_constraints == "abs_then_filter | filter_then_abs"
    assert not d["filter.mode"].floating_point_range


def test_simulator_is_read_only_except_its_faults():
    with ros_context("--params-file", SIMULATOR_YAML) as (ctx, ex):
        node = SimulatorNode(context=ctx)
        ex.add_node(node)
        try:
            d = describe(ctx, ex, "sea_simulator", [
                "rate_hz", "sea_joint.plant.k1", "sea_joint.noise.tau_sea",
                "sea_joint.fault.sensor", "sea_joint.fault.magnitude", "seed"])
        finally:
            node.destroy_node()
    read_only = ("rate_hz", "sea_joint.plant.k1", "sea_joint.noise.tau_sea", "seed")
    assert all(d[k].read_only for k in read_only)
    assert not d["sea_joint.fault.sensor"].read_only
    assert not d["sea_joint.fault.magnitude"].read_only
    (r,) = d["sea_joint.noise.tau_sea"].floating_point_range
    assert (r.from_value, r.to_value) == (0.0, math.inf)
    (r,) = d["seed"].integer_range
    assert r.from_value == 0
