"""The main job's machinery: one scenario through the monitor and simulator as two processes."""
import math
from pathlib import Path

from sea_diagnostics.core.monitor import JointMonitor
from sea_diagnostics.sim.faults import FaultSpec
from sea_diagnostics.nodes.demo import free_domains, run_scenario_nodes
from sea_diagnostics.analysis.scenarios import Scenario, run_scenario

CONFIG = Path(__file__).resolve().parents[2] / "config"


def test_torque_bias_through_two_node_processes(simulator_config, monitor_config):
    s = Scenario("bias", FaultSpec("tau_sea", "bias", 3.0, 15.0),
                 expect=("torsional_spring", "joint_dynamics"))
    r = run_scenario_nodes(s, CONFIG, 4.0, free_domains(1)[0] + 70)
    core = run_scenario(s, simulator_config, monitor_config, 4.0)
    # The nodes see what the core sees in one process: the same detection, to a sample. A
    # best-effort sample lost between the processes is bridged by interpolation, which can move
    # a threshold crossing by a few samples; then a few samples is what is asked. Messages lost
    # for longer than max_bridged_gap_s restart the constraint's filters with a warm-up (a CI
    # run lost 20 ms once): then the detection may come up to that warm-up later, never sooner,
    # or not within the run when the warm-up outlasts it.
    warmup = {c: ch.warmup_s for c, ch in
              JointMonitor(monitor_config.joints[0], monitor_config.settings).channels.items()}
    for c in ("torsional_spring", "joint_dynamics"):
        lost = r.counts[c]["count.bridged_samples"] + r.counts[c]["count.gap_restarts"]
        tolerance_s = 1.5e-3 if lost == 0 else 5.5e-3
        late = r.summary[c].detection_s - core.summary[c].detection_s
        if r.counts[c]["count.gap_restarts"]:
            assert math.isnan(late) or -tolerance_s <= late <= warmup[c] + tolerance_s, \
                (c, r.counts[c])
        else:
            assert abs(late) <= tolerance_s, (c, r.counts[c])
    assert not r.summary["electrical_motor"].detected
    tors = r.summary["torsional_spring"]
    assert tors.peak_before_fault < tors.threshold
    assert r.samples.t.size > 1000 and r.output_t.size > 100
    # The isolation the node published names the torque sensor, as the core does. (Once, in a
    # CI run, the node path left theta_l unrejected beside it where the core had rejected it
    # within 45 ms: under investigation, issue 12; the main job's 10 s runs check it alone.)
    # A channel restarted over lost messages ends the evidence where it restarted: then the
    # answer may stay wider, never without the torque sensor (test/online/
    # test_lossy_isolation.py; a CI run that lost messages had named three sensors).
    assert core.suspects == ("tau_sea",)
    assert "tau_sea" in r.suspects
    if not any(r.counts[c]["count.gap_restarts"] for c in ("torsional_spring", "joint_dynamics")):
        assert set(r.suspects) <= {"theta_l", "tau_sea"}, r.counts
