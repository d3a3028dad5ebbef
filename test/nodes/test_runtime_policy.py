"""
The runtime-change policy and the audit trail, through rclpy's parameter services.

The attack of issue 11, from another node on the domain: raise two of the elbow's thresholds to
1e9, leave it only the electrical constraint, switch off the stale fail-safe and latching; then
a 12 N·m bias on its torque sensor.
"""
import yaml
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient

import rclpy
from nodeutil import MONITOR_YAML, SIMULATOR_YAML, Listener, kv, status_name
from rosutil import ros_context, spin_until
from sea_diagnostics.nodes.monitor_node import MonitorNode
from sea_diagnostics.nodes.simulator_node import SimulatorNode

ATTACK = [("elbow.threshold.torsional_spring", 1e9), ("elbow.threshold.joint_dynamics", 1e9),
          ("elbow.constraints", ["electrical_motor"]), ("stale_is_fault", False),
          ("latch_faults", False)]
AUDIT = "sea_monitor: audit"


def files(tmp_path, bias_start_s):
    """Two joints, shoulder and elbow; the elbow's torque sensor biased by 12 N·m later."""
    mon = yaml.safe_load(open(MONITOR_YAML))
    sim = yaml.safe_load(open(SIMULATOR_YAML))
    for doc, node in ((mon, "sea_monitor"), (sim, "sea_simulator")):
        p = doc[node]["ros__parameters"]
        section = p.pop("sea_joint")
        p["joints"] = ["shoulder", "elbow"]
        p["shoulder"] = section
        p["elbow"] = yaml.safe_load(yaml.safe_dump(section))
    sim["sea_simulator"]["ros__parameters"]["elbow"]["fault"] = {
        "sensor": "tau_sea", "kind": "bias", "start_s": bias_start_s, "magnitude": 12.0}
    paths = tmp_path / "mon.yaml", tmp_path / "sim.yaml"
    paths[0].write_text(yaml.safe_dump(mon))
    paths[1].write_text(yaml.safe_dump(sim))
    return [str(p) for p in paths]


class Attacker:
    """Another node that sets the monitor's parameters through its services."""

    def __init__(self, ctx, executor):
        self.node = rclpy.create_node("attacker", context=ctx)
        self.client = AsyncParameterClient(self.node, "sea_monitor")
        self.executor = executor
        executor.add_node(self.node)
        assert spin_until(executor, lambda: self.client.services_are_ready(), 10.0)

    def set(self, name, value):
        """Set one parameter; return its SetParametersResult."""
        future = self.client.set_parameters([Parameter(name, value=value)])
        assert spin_until(self.executor, future.done, 10.0)
        return future.result().results[0]

    def describe(self, names):
        future = self.client.describe_parameters(names)
        assert spin_until(self.executor, future.done, 10.0)
        return {d.name: d for d in future.result().descriptors}


def start(ctx, ex, sim=True):
    nodes = [MonitorNode(context=ctx)] + ([SimulatorNode(context=ctx)] if sim else [])
    for n in nodes:
        ex.add_node(n)
    return nodes


def test_the_attack_is_refused_change_by_change_and_the_bias_detected(tmp_path):
    mon, sim = files(tmp_path, bias_start_s=4.0)
    with ros_context("--params-file", sim, "--params-file", mon) as (ctx, ex):
        nodes = start(ctx, ex)
        monitor = nodes[0]
        attacker, lis = Attacker(ctx, ex), Listener(ctx, ex)
        try:
            for name, value in ATTACK:
                r = attacker.set(name, value)
                assert not r.successful, name
                assert r.reason == f"Trying to set a read-only parameter: {name}."
            assert monitor.get_parameter("elbow.threshold.torsional_spring").value == 12.0
            # The descriptors say so; a parameter that cannot decide a fault stays settable.
            d = attacker.describe([n for n, _ in ATTACK] + ["diagnostic_period_s",
                                                            "runtime_change_policy"])
            assert all(d[n].read_only for n, _ in ATTACK)
            assert d["runtime_change_policy"].read_only
            assert not d["diagnostic_period_s"].read_only
            timers = len(list(monitor.timers))
            for period in (0.3, 0.4, 0.25):  # each change replaces the timer, adds none
                assert attacker.set("diagnostic_period_s", period).successful
            assert len(list(monitor.timers)) == timers
            st = lis.wait_status(status_name("elbow", "joint_dynamics"),
                                 lambda s: s.level == DiagnosticStatus.ERROR, 20.0)
            assert st.level == DiagnosticStatus.ERROR, st.message
            audit = lis.wait_status(AUDIT, lambda s: kv(s)["count.changes_accepted"] == "3")
            values = kv(audit)
            assert audit.level == DiagnosticStatus.OK, audit.message
            assert values["runtime_change_policy"] == "locked"
            assert values["count.changes_refused"] == str(len(ATTACK))
            assert values["last_change"] == "diagnostic_period_s: 0.4 -> 0.25 (neutral)"
        finally:
            for n in nodes + [attacker.node, lis.node]:
                n.destroy_node()


def test_tighten_only_accepts_stricter_changes_and_refuses_the_reverse(tmp_path):
    mon, _ = files(tmp_path, bias_start_s=100.0)
    with ros_context("--params-file", mon, "-p", "runtime_change_policy:=tighten_only") as (
            ctx, ex):
        (monitor,) = start(ctx, ex, sim=False)
        attacker = Attacker(ctx, ex)
        try:
            assert not attacker.describe(["elbow.threshold.torsional_spring"])[
                "elbow.threshold.torsional_spring"].read_only
            assert attacker.set("elbow.threshold.torsional_spring", 6.0).successful
            assert monitor.supervisors["elbow"].monitor.channels["torsional_spring"] \
                .threshold == 6.0
            r = attacker.set("elbow.threshold.torsional_spring", 1e9)
            assert not r.successful
            assert r.reason == (
                "refused by runtime_change_policy tighten_only (only changes that make "
                "detection stricter are accepted): elbow.threshold.torsional_spring: 6.0 -> "
                "1000000000.0 (looser)")
            r = attacker.set("elbow.constraints", ["electrical_motor"])
            assert not r.successful and "(looser)" in r.reason
            r = attacker.set("elbow.k_eq", 5000.0)
            assert not r.successful and "(undetermined)" in r.reason
            assert attacker.set("stale_timeout_s", 0.25).successful
            assert not attacker.set("stale_timeout_s", 5.0).successful
            assert not attacker.set("latch_faults", False).successful
            assert monitor.config.settings.latch_faults
            assert monitor.changes_accepted == 2 and monitor.changes_refused == 5
        finally:
            monitor.destroy_node()
            attacker.node.destroy_node()


def test_open_mode_accepts_logs_counts_and_warns_until_a_reset(tmp_path):
    mon, sim = files(tmp_path, bias_start_s=3.0)
    with ros_context("--params-file", sim, "--params-file", mon, "-p",
                     "runtime_change_policy:=open", "-p", "diagnostic_period_s:=0.2") as (
            ctx, ex):
        nodes = start(ctx, ex)
        monitor = nodes[0]
        attacker, lis = Attacker(ctx, ex), Listener(ctx, ex)
        try:
            for name, value in ATTACK:
                r = attacker.set(name, value)
                assert r.successful, (name, r.reason)
            audit = lis.wait_status(AUDIT, lambda s: kv(s)["count.changes_accepted"] == "5")
            assert audit.level == DiagnosticStatus.WARN
            assert "detection loosened at run time (latch_faults: True -> False (looser))" \
                in audit.message
            assert kv(audit)["last_change"] == "latch_faults: True -> False (looser)"
            # Blinded as asked: the bias (from 3 s) raises nothing on the elbow.
            assert not spin_until(ex, lambda: monitor.supervisors["elbow"].fault, 5.0)
            assert list(monitor.supervisors["elbow"].monitor.channels) == ["electrical_motor"]
            r = lis.reset()
            assert r.success, r.message
            audit = lis.wait_status(AUDIT, lambda s: s.level == DiagnosticStatus.OK)
            assert audit.level == DiagnosticStatus.OK and kv(audit)["count.resets"] == "1"
        finally:
            for n in nodes + [attacker.node, lis.node]:
                n.destroy_node()
