"""The monitor node loads the parameter file that calibrate writes, and runs healthy on it."""
import pytest
from diagnostic_msgs.msg import DiagnosticStatus

from nodeutil import SIMULATOR_YAML, Listener, kv, status_name
from rosutil import ros_context, spin_until
from sea_diagnostics.app.cli import main
from sea_diagnostics.core.params import PAPER_CONSTRAINTS
from sea_diagnostics.nodes.monitor_node import MonitorNode
from sea_diagnostics.nodes.simulator_node import SimulatorNode


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory):
    d = tmp_path_factory.mktemp("cal")
    assert main(["record", str(d / "healthy.csv"), "--duration-s", "60"]) == 0
    out = d / "joints.yaml"
    assert main(["calibrate", str(d / "healthy.csv"), "--out", str(out),
                 "--fix", "inductance"]) == 0
    return out


def test_monitor_node_loads_the_calibrated_file_and_runs_healthy(calibrated):
    with ros_context("--params-file", SIMULATOR_YAML, "--params-file", str(calibrated)) as (
            ctx, ex):
        nodes = [MonitorNode(context=ctx), SimulatorNode(context=ctx)]
        for n in nodes:
            ex.add_node(n)
        lis = Listener(ctx, ex)
        try:
            st = lis.wait_status(status_name("sea_joint", "joint_dynamics"),
                                 lambda s: kv(s)["warming_up"] == "false", 15.0)
            assert st is not None
            k_eq = nodes[0].get_parameter("sea_joint.k_eq").value
            assert k_eq == pytest.approx(5729.6, rel=0.02)
            spin_until(ex, lambda: False, 1.0)
            for c in PAPER_CONSTRAINTS:
                assert lis.status(status_name("sea_joint", c)).level == DiagnosticStatus.OK
        finally:
            for n in nodes + [lis.node]:
                n.destroy_node()
