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


def describe(node_class, params_file, names):
    """Start ``node_class`` with ``params_file`` and ask its describe_parameters service."""
    with ros_context("--params-file", params_file) as (ctx, ex):
        node = node_class(context=ctx)
        client_node = rclpy.create_node("test_describer", context=ctx)
        for n in (node, client_node):
            ex.add_node(n)
        try:
            client = client_node.create_client(DescribeParameters,
                                               f"/{node.get_name()}/describe_parameters")
            assert client.wait_for_service(timeout_sec=5.0)
            future = client.call_async(DescribeParameters.Request(names=names))
            assert spin_until(ex, future.done, 5.0)
            return dict(zip(names, future.result().descriptors))
        finally:
            client_node.destroy_node()
            node.destroy_node()


def test_monitor_descriptors_carry_units_ranges_and_read_only():
    d = describe(MonitorNode, MONITOR_YAML, [
        "sea_joint.k_eq", "warn_fraction", "filter.cutoff_hz", "qos_depth", "joints",
        "sea_joint.threshold.torsional_spring", "filter.mode"])
    k_eq = d["sea_joint.k_eq"]
    assert k_eq.description == "K_eq, stiffness of spring and gear train in series, eq. (3) " \
                               "[N·m/rad]"
    assert k_eq.additional_constraints == "> 0 N·m/rad"
    (r,) = k_eq.floating_point_range
    assert (r.from_value, r.to_value, r.step) == (0.0, math.inf, 0.0)
    # Under the default runtime-change policy (locked), what decides a fault is read-only;
    # the WARN fraction cannot decide one.
    assert k_eq.read_only and d["sea_joint.threshold.torsional_spring"].read_only
    assert not d["warn_fraction"].read_only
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
    d = describe(SimulatorNode, SIMULATOR_YAML, [
        "rate_hz", "sea_joint.plant.k1", "sea_joint.noise.tau_sea", "sea_joint.fault.sensor",
        "sea_joint.fault.magnitude", "seed"])
    read_only = ("rate_hz", "sea_joint.plant.k1", "sea_joint.noise.tau_sea", "seed")
    assert all(d[k].read_only for k in read_only)
    assert not d["sea_joint.fault.sensor"].read_only
    assert not d["sea_joint.fault.magnitude"].read_only
    (r,) = d["sea_joint.noise.tau_sea"].floating_point_range
    assert (r.from_value, r.to_value) == (0.0, math.inf)
    (r,) = d["seed"].integer_range
    assert r.from_value == 0
