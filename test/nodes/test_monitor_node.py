"""
The monitor node with the simulator on real rclpy.

Both nodes in one executor, each test in its own Context, the real YAML loaded with
--ros-args --params-file.
"""
import subprocess
import sys

import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.parameter import Parameter

from nodeutil import (MONITOR_YAML, SIMULATOR_YAML, Listener, kv, status_name)
from rosutil import ros_context, spin_until
from sea_diagnostics.nodes.monitor_node import MonitorNode
from sea_diagnostics.nodes.simulator_node import SimulatorNode
from sea_diagnostics.core.params import PAPER_CONSTRAINTS
from sea_diagnostics.core.validation import ParameterError

J = "sea_joint"


def start(ctx, executor, sim=True):
    nodes = [MonitorNode(context=ctx)]
    if sim:
        nodes.append(SimulatorNode(context=ctx))
    for n in nodes:
        executor.add_node(n)
    return nodes


def test_nominal_run_raises_no_fault():
    with ros_context("--params-file", SIMULATOR_YAML, "--params-file", MONITOR_YAML) as (
            ctx, ex):
        nodes = start(ctx, ex)
        lis = Listener(ctx, ex)
        try:
            st = lis.wait_status(status_name(J, "joint_dynamics"),
                                 lambda s: kv(s)["warming_up"] == "false", 15.0)
            assert st.level == DiagnosticStatus.OK, st.message
            spin_until(ex, lambda: len(lis.diags) >= len(lis.diags) + 2, 1.0)
            for c in PAPER_CONSTRAINTS:
                s = lis.status(status_name(J, c))
                assert s.level == DiagnosticStatus.OK, (c, s.message)
                assert s.hardware_id == J
                values = kv(s)
                assert values["latched"] == "false"
                assert float(values["filtered_residual [" + ("V" if c == "electrical_motor"
                                                             else "N·m") + "]"]) < float(
                    values["threshold [" + ("V" if c == "electrical_motor" else "N·m") + "]"])
                assert 950.0 < float(values["sample_rate [Hz]"]) < 1050.0
            assert lis.flags and lis.flags[-1].data is False
        finally:
            for n in nodes + [lis.node]:
                n.destroy_node()


def test_bias_fault_latches_and_reset_waits_for_the_residual():
    fault = ["-p", f"{J}.fault.sensor:=tau_sea", "-p", f"{J}.fault.kind:=bias",
             "-p", f"{J}.fault.start_s:=1.0", "-p", f"{J}.fault.magnitude:=15.0"]
    with ros_context("--params-file", SIMULATOR_YAML, "--params-file", MONITOR_YAML,
                     *fault, "-p", "reset_hold_s:=3.0") as (ctx, ex):
        monitor, sim = start(ctx, ex)
        lis = Listener(ctx, ex)
        try:
            name = status_name(J, "torsional_spring")
            st = lis.wait_status(name, lambda s: s.level == DiagnosticStatus.ERROR, 10.0)
            assert st.level == DiagnosticStatus.ERROR and st.hardware_id == J
            assert spin_until(ex, lambda: lis.flags and lis.flags[-1].data is True)
            origin = sim._origin_ns * 1e-9
            first = float(kv(st)["first_violation_stamp [s]"]) - origin
            assert 1.0 <= first < 1.2
            # Isolation names the torque sensor, in /diagnostics and on ~/suspects.
            iso = lis.wait_status(status_name(J, "isolation"),
                                  lambda s: kv(s)["suspects"] == "tau_sea", 5.0)
            assert iso.level == DiagnosticStatus.ERROR and iso.hardware_id == J
            assert iso.message == "faulty sensor: tau_sea"
            assert kv(iso)["hypothesis.tau_sea"] == "suspect"
            assert kv(iso)["hypothesis.v_m"].endswith("raised a fault and does not read it")

            def named():
                if not lis.suspects:
                    return {}
                m = lis.suspects[-1]
                return {n: v for n, v in zip(m.name, m.position)}
            assert spin_until(ex, lambda: named().get(f"{J}/tau_sea") == 1.0, 5.0)
            assert sorted(named()) == sorted(f"{J}/{s}" for s in
                                             ("theta_m", "theta_l", "tau_sea", "i_m", "v_m"))
            assert sum(named().values()) == 1.0
            answer = lis.reset()
            assert not answer.success
            assert f"{J}/torsional_spring: filtered residual" in answer.message
            assert "still above threshold 12" in answer.message
            # The sensor heals; once the residual is back under threshold a reset is accepted.
            assert sim.set_parameters([Parameter(f"{J}.fault.sensor", value="none")])[0] \
                .successful

            def settled():
                return all(ch.state.last_e <= ch.threshold and not ch.state.last_over
                           and ch.state.last_t >= ch.state.warmup_end_s
                           for ch in monitor.supervisors[J].monitor.channels.values())
            assert spin_until(ex, settled, 8.0)
            # reset_hold_s: the residual must have stayed under threshold for 3 s first.
            answers = [lis.reset()]
            assert not answers[0].success and "reset_hold_s asks 3 s" in answers[0].message

            def accepted():
                if not answers[-1].success:
                    answers.append(lis.reset())
                return answers[-1].success
            assert spin_until(ex, accepted, 8.0), answers[-1].message
            assert monitor.resets_by_joint == {J: 1} and monitor.resets == 1
            assert spin_until(ex, lambda: lis.flags[-1].data is False)
            st = lis.wait_status(name, lambda s: s.level != DiagnosticStatus.ERROR)
            assert kv(st)["latched"] == "false"
            # The reset took the suspects with the faults.
            assert spin_until(ex, lambda: not any(named().values()), 5.0)
            iso = lis.wait_status(status_name(J, "isolation"),
                                  lambda s: s.level == DiagnosticStatus.OK)
            assert iso.message == "no fault raised" and kv(iso)["suspects"] == ""
            audit = lis.wait_status("sea_monitor: audit",
                                    lambda s: kv(s)["count.resets"] == "1")
            assert kv(audit)[f"count.resets.{J}"] == "1"
        finally:
            for n in (monitor, sim, lis.node):
                n.destroy_node()


def test_no_input_is_stale_and_a_fault():
    with ros_context("--params-file", MONITOR_YAML, "-p", "stale_timeout_s:=0.2",
                     "-p", "diagnostic_period_s:=0.2") as (ctx, ex):
        (monitor,) = start(ctx, ex, sim=False)
        lis = Listener(ctx, ex)
        try:
            st = lis.wait_status(status_name(J, "torsional_spring"),
                                 lambda s: s.level == DiagnosticStatus.STALE)
            assert st.level == DiagnosticStatus.STALE
            assert "stale: no theta_m, theta_l, tau_sea" in st.message
            assert spin_until(ex, lambda: lis.flags and lis.flags[-1].data is True)
        finally:
            monitor.destroy_node()
            lis.node.destroy_node()


def test_stale_is_not_a_fault_when_told_so():
    with ros_context("--params-file", MONITOR_YAML, "-p", "stale_timeout_s:=0.2",
                     "-p", "stale_is_fault:=false", "-p", "diagnostic_period_s:=0.2") as (ctx, ex):
        (monitor,) = start(ctx, ex, sim=False)
        lis = Listener(ctx, ex)
        try:
            lis.wait_status(status_name(J, "torsional_spring"),
                            lambda s: s.level == DiagnosticStatus.STALE)
            assert lis.flags and not any(f.data for f in lis.flags)
        finally:
            monitor.destroy_node()
            lis.node.destroy_node()


def test_bad_parameter_file_is_refused_at_start(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(open(MONITOR_YAML).read().replace("k_eq: 4583.6623610", "k_eq: -3.0"))
    with ros_context("--params-file", str(bad)) as (ctx, _):
        with pytest.raises(ParameterError,
                           match=r"sea_joint\.k_eq must be > 0 N·m/rad, got -3\.0"):
            MonitorNode(context=ctx)
    proc = subprocess.run([sys.executable, "-m", "sea_diagnostics.nodes.monitor_node",
                           "--ros-args", "--params-file", str(bad)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert "sea_monitor: error: sea_joint.k_eq must be > 0 N·m/rad, got -3.0" in proc.stderr
    assert "Traceback" not in proc.stderr


def two_joint_files(tmp_path, fault_joint=None):
    mon = yaml.safe_load(open(MONITOR_YAML))
    sim = yaml.safe_load(open(SIMULATOR_YAML))
    for doc, node in ((mon, "sea_monitor"), (sim, "sea_simulator")):
        p = doc[node]["ros__parameters"]
        section = p.pop(J)
        p["joints"] = ["shoulder", "elbow"]
        p["shoulder"] = section
        p["elbow"] = yaml.safe_load(yaml.safe_dump(section))
    if fault_joint:
        sim["sea_simulator"]["ros__parameters"][fault_joint]["fault"] = {
            "sensor": "tau_sea", "kind": "bias", "start_s": 1.0, "magnitude": 15.0}
    paths = tmp_path / "mon.yaml", tmp_path / "sim.yaml"
    paths[0].write_text(yaml.safe_dump(mon))
    paths[1].write_text(yaml.safe_dump(sim))
    return [str(p) for p in paths]


def test_two_joints_the_hardware_id_tells_which_is_faulty(tmp_path):
    mon, sim = two_joint_files(tmp_path, fault_joint="elbow")
    with ros_context("--params-file", sim, "--params-file", mon) as (ctx, ex):
        nodes = start(ctx, ex)
        lis = Listener(ctx, ex)
        try:
            st = lis.wait_status(status_name("elbow", "torsional_spring"),
                                 lambda s: s.level == DiagnosticStatus.ERROR, 10.0)
            assert st.level == DiagnosticStatus.ERROR and st.hardware_id == "elbow"
            other = lis.status(status_name("shoulder", "torsional_spring"))
            assert other.hardware_id == "shoulder"
            assert other.level != DiagnosticStatus.ERROR
            assert lis.flags[-1].data is True
        finally:
            for n in nodes + [lis.node]:
                n.destroy_node()


def test_runtime_change_refused_with_reason_or_applied_to_that_joint_only(tmp_path):
    mon, _ = two_joint_files(tmp_path)
    with ros_context("--params-file", mon, "-p", "runtime_change_policy:=open") as (ctx, ex):
        (monitor,) = start(ctx, ex, sim=False)
        try:
            before = dict(monitor.supervisors)
            # Outside the descriptor's range: rclpy refuses it before the node's validation.
            r = monitor.set_parameters([Parameter("elbow.k_eq", value=-3.0)])[0]
            assert not r.successful
            assert r.reason == "Parameter elbow.k_eq out of range Min: 0.0, Max: inf, value: -3.0"
            # The range's edge, which "> 0" excludes: the node's validation refuses it.
            r = monitor.set_parameters([Parameter("elbow.k_eq", value=0.0)])[0]
            assert not r.successful
            assert r.reason == "elbow.k_eq must be > 0 N·m/rad, got 0.0"
            assert monitor.get_parameter("elbow.k_eq").value == pytest.approx(4583.662361)
            assert monitor.supervisors == before
            r = monitor.set_parameters([Parameter("filter.mode", value="median")])[0]
            assert "filter.mode must be one of abs_then_filter, filter_then_abs" in r.reason
            r = monitor.set_parameters([Parameter("joints", value=["a"])])[0]
            assert not r.successful
            r = monitor.set_parameters([Parameter("elbow.threshold.torsional_spring",
                                                  value=6.0)])[0]
            assert r.successful, r.reason
            assert monitor.supervisors["elbow"] is not before["elbow"]
            assert monitor.supervisors["shoulder"] is before["shoulder"]
            assert monitor.supervisors["elbow"].monitor.channels["torsional_spring"] \
                .threshold == 6.0
            r = monitor.set_parameters([Parameter("stale_timeout_s", value=2.0)])[0]
            assert r.successful and monitor.supervisors["shoulder"] is before["shoulder"]
            r = monitor.set_parameters([Parameter("filter.cutoff_hz", value=8.0)])[0]
            assert r.successful and monitor.supervisors["shoulder"] is not before["shoulder"]
        finally:
            monitor.destroy_node()


def test_disabling_a_constraint_with_a_latched_fault_is_refused(tmp_path):
    mon, _ = two_joint_files(tmp_path)
    with ros_context("--params-file", mon, "-p", "runtime_change_policy:=open") as (ctx, ex):
        (monitor,) = start(ctx, ex, sim=False)
        try:
            monitor.supervisors["elbow"].monitor.channels["torsional_spring"].state.latched = True
            r = monitor.set_parameters([Parameter(
                "elbow.constraints", value=["joint_dynamics", "electrical_motor"])])[0]
            assert not r.successful
            assert r.reason == ("elbow.constraints: torsional_spring has a latched fault; "
                                "reset it before disabling the constraint")
        finally:
            monitor.destroy_node()


def test_a_torque_reading_that_freezes_while_the_joint_moves_is_named_at_once():
    fault = ["-p", f"{J}.fault.sensor:=tau_sea", "-p", f"{J}.fault.kind:=stuck",
             "-p", f"{J}.fault.start_s:=1.5", "-p", f"{J}.frozen.max_repeats.tau_sea:=2"]
    with ros_context("--params-file", SIMULATOR_YAML, "--params-file", MONITOR_YAML,
                     *fault) as (ctx, ex):
        monitor, sim = start(ctx, ex)
        lis = Listener(ctx, ex)
        try:
            name = status_name(J, "frozen_sensor")
            st = lis.wait_status(name, lambda s: s.level == DiagnosticStatus.ERROR, 10.0)
            assert st.level == DiagnosticStatus.ERROR and st.hardware_id == J
            assert st.message.startswith("fault latched: tau_sea reading frozen (more than 2 "
                                         "repeats) at ")
            values = kv(st)
            assert values["frozen"] == "tau_sea" and values["latched.tau_sea"] == "true"
            assert int(values["repeats.tau_sea"]) > 2
            assert "latched.i_m" not in values  # not checked
            # Raised by the third repeat of the reading the fault froze: 3 samples, 3 ms.
            origin = sim._origin_ns * 1e-9
            fz = monitor.supervisors[J].monitor.frozen
            detected = fz.detectors[fz.signals.index("tau_sea")].state.detection_s
            assert 1.5 <= detected - origin < 1.505
            assert spin_until(ex, lambda: lis.flags and lis.flags[-1].data is True)
            iso = lis.wait_status(status_name(J, "isolation"),
                                  lambda s: kv(s)["suspects"] == "tau_sea", 5.0)
            assert iso.message == "faulty sensor: tau_sea (frozen)"
            answer = lis.reset()
            assert not answer.success
            assert f"{J}/frozen_sensor: tau_sea is still frozen" in answer.message
        finally:
            for n in (monitor, sim, lis.node):
                n.destroy_node()


def test_a_cusum_constraint_finds_a_voltage_bias_under_the_papers_threshold():
    # The electrical residual's CUSUM, its whitening and scale from 60 s of the healthy
    # simulated joint (analysis/sequential_limits.fit_whitening, order 1): 0.1 V of v_m bias is
    # 0.1 x 0.61 / 0.029 = 2.1 SDs, so g grows by 1.85 per sample, past h = 40 in 22 samples.
    # The paper's threshold of 0.2 V on LPF{|r|} does not see it.
    cusum = ["-p", f"{J}.evaluation.electrical_motor:=cusum",
             "-p", f"{J}.cusum.threshold.electrical_motor:=40.0",
             "-p", f"{J}.cusum.sigma.electrical_motor:=0.029",
             "-p", f"{J}.cusum.whitening.electrical_motor:=[0.39]"]
    fault = ["-p", f"{J}.fault.sensor:=v_m", "-p", f"{J}.fault.kind:=bias",
             "-p", f"{J}.fault.start_s:=2.0", "-p", f"{J}.fault.magnitude:=0.1"]
    with ros_context("--params-file", SIMULATOR_YAML, "--params-file", MONITOR_YAML,
                     *cusum, *fault) as (ctx, ex):
        monitor, sim = start(ctx, ex)
        lis = Listener(ctx, ex)
        try:
            ch = monitor.supervisors[J].monitor.channels["electrical_motor"]
            assert ch.sequential.whitening == (0.39,)
            name = status_name(J, "electrical_motor")
            st = lis.wait_status(name, lambda s: s.level == DiagnosticStatus.ERROR, 10.0)
            assert st.message.startswith("fault latched: CUSUM statistic above h = 40 SD "
                                         "since ")
            values = kv(st)
            assert float(values["cusum_statistic [SD]"]) > 40.0
            assert values["cusum_threshold [SD]"] == "40"
            assert values["threshold [V]"] == "0.2" and values["cusum_sigma [V]"] == "0.029"
            origin = sim._origin_ns * 1e-9
            delay = float(values["detection_stamp [s]"]) - origin - 2.0
            assert 0.0 <= delay < 0.05
            answer = lis.reset()
            assert not answer.success
            assert f"{J}/electrical_motor: CUSUM statistic" in answer.message
            assert "still above threshold 40" in answer.message
            # Only the constraint asked is a CUSUM; the others keep the low-pass.
            spring = kv(lis.status(status_name(J, "torsional_spring")))
            assert "filtered_residual [N·m]" in spring and "cusum_statistic [SD]" not in spring
        finally:
            for n in (monitor, sim, lis.node):
                n.destroy_node()
