"""
Same answers from the real monitor node and from `analyze`.

An MCAP recording fed through the real monitor node and `analyze` over the same file give the
same residuals at every sample and the same fault times.
"""
import math

import numpy as np
import pytest
from sensor_msgs.msg import JointState

from nodeutil import MONITOR_YAML, Feeder, Listener, kv, status_name
from rosutil import ros_context, spin_until
from rounding import assert_close
from sea_diagnostics.analysis.analyze import analyze
from sea_diagnostics.app.cli import main
from sea_diagnostics.io.param_files import load_node_parameters
from sea_diagnostics.nodes.monitor_node import MonitorNode
from sea_diagnostics.core.params import MonitorConfig
from sea_diagnostics.io.formats import read_recording
from sea_diagnostics.core.signals import SIGNALS

J = "sea_joint"


def test_monitor_node_and_analyze_agree_sample_by_sample(tmp_path):
    path = tmp_path / "bias.mcap"
    assert main(["record", str(path), "--duration-s", "5", "--fault-sensor", "tau_sea",
                 "--fault-start-s", "4", "--fault-magnitude", "15", "--seed", "4"]) == 0
    recording = read_recording(path)
    config = MonitorConfig.from_mapping(load_node_parameters(MONITOR_YAML, "sea_monitor"))
    reports, outputs = analyze(recording, config, str(path))
    t, offline = outputs[J]
    rec = recording.joints[J]

    online = {}  # (constraint, stamp ns) -> (r, e)
    with ros_context("--params-file", MONITOR_YAML, "-p", "residual_decimation:=1",
                     "-p", "diagnostic_period_s:=0.1", "-p", "stale_timeout_s:=30.0") as (
            ctx, ex):
        monitor = MonitorNode(context=ctx)
        ex.add_node(monitor)
        feeder = Feeder(ctx, ex)
        lis = Listener(ctx, ex)

        def on_residuals(msg):
            ns = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            for name, r, e in zip(msg.name, msg.position, msg.velocity):
                online[(name.split("/", 1)[1], ns)] = (r, e)
        lis.node.create_subscription(JointState, "/sea_monitor/residuals", on_residuals, 1000)
        sup = monitor.supervisors[J]
        try:
            for k in range(t.size):
                ns = int(round(t[k] * 1e9))
                feeder.publish(ns, [J], {s: [float(rec.signals[s][k])] for s in SIGNALS
                                         if s in rec.signals})
                assert spin_until(ex, lambda: sup.joiner.last_stamp_s is not None
                                  and round(sup.joiner.last_stamp_s * 1e9) == ns, 2.0), k
            assert spin_until(ex, lambda: len(online) == 3 * t.size, 5.0), len(online)
            statuses = {}
            for rep in reports:
                statuses[rep.constraint] = lis.wait_status(
                    status_name(J, rep.constraint),
                    lambda s: kv(s)["latched"] == ("true" if rep.fault else "false"), 5.0)
        finally:
            for n in (monitor, feeder.node, lis.node):
                n.destroy_node()

    for c, out in offline.items():
        ns = np.rint(t * 1e9).astype(np.int64)
        got = np.array([online[(c, int(s))] for s in ns])
        assert_close(got[:, 0], out.r)
        assert_close(got[:, 1], out.e)
    by_name = {r.constraint: r for r in reports}
    assert by_name["torsional_spring"].fault and by_name["joint_dynamics"].fault
    assert not by_name["electrical_motor"].fault
    for c, rep in by_name.items():
        values = kv(statuses[c])
        for key, expected in (("detection_stamp [s]", rep.detection_s),
                              ("first_violation_stamp [s]", rep.first_violation_s)):
            if math.isnan(expected):
                assert math.isnan(float(values[key])), (c, key, values[key])
            else:
                assert float(values[key]) == pytest.approx(expected, abs=1e-6), (c, key)
