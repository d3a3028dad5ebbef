"""
Real drivers' stamps through the two nodes (issue 10, item 1).

Jitter, a rate off nominal, lost cycles and a topic whose clock drifts.

The simulator node's ``timing.*`` parameters make the stamps; the monitor must raise nothing
and bridge no sample that was not lost.
"""
import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticStatus

from nodeutil import MONITOR_YAML, SIMULATOR_YAML, Listener, kv, status_name
from rosutil import ros_context, spin_until
from sea_diagnostics.core.params import PAPER_CONSTRAINTS
from sea_diagnostics.io.topics import TOPICS
from sea_diagnostics.nodes.monitor_node import MonitorNode
from sea_diagnostics.nodes.simulator_node import SimulatorNode
from sea_diagnostics.online.sync import OFFSET_MEMORY
from sea_diagnostics.sim.timing import DRIFT_TOPICS, StampTiming, timing_seed

JOINTS = ("shoulder", "elbow")


def files(tmp_path, nominal_hz, driver_hz, timing):
    mon = yaml.safe_load(open(MONITOR_YAML))
    sim = yaml.safe_load(open(SIMULATOR_YAML))
    for doc, node in ((mon, "sea_monitor"), (sim, "sea_simulator")):
        p = doc[node]["ros__parameters"]
        section = p.pop("sea_joint")
        p["joints"] = list(JOINTS)
        for j in JOINTS:
            p[j] = yaml.safe_load(yaml.safe_dump(section))
    m = mon["sea_monitor"]["ros__parameters"]
    m.update(sample_rate_hz=nominal_hz, sync_tolerance_s=0.05 / nominal_hz)
    s = sim["sea_simulator"]["ros__parameters"]
    s.update(rate_hz=driver_hz, internal_rate_hz=5 * driver_hz, timing=timing)
    paths = tmp_path / "mon.yaml", tmp_path / "sim.yaml"
    paths[0].write_text(yaml.safe_dump(mon))
    paths[1].write_text(yaml.safe_dump(sim))
    return [str(p) for p in paths]


def test_drift_topics_are_the_monitor_inputs():
    assert DRIFT_TOPICS == ("none", *TOPICS)


@pytest.mark.parametrize("nominal_hz, driver_hz, loss, drift_topic, drift_ppm", [
    # A "500 Hz" driver 2 % slow, bursts of 3 lost cycles at 0.2 % of cycles, sea_torque
    # stamped by a clock 200 ppm fast (2.4 ms, more than a period, after 12 s).
    (500.0, 490.0, 0.002, "sea_torque", 200.0),
    # A "1 kHz" driver 2 % fast, the reference topic's clock 100 ppm slow.
    (1000.0, 1020.0, 0.0, "joint_states", -100.0),
])
def test_jitter_rate_offset_loss_and_drift_raise_nothing(tmp_path, nominal_hz, driver_hz, loss,
                                                         drift_topic, drift_ppm):
    timing = {"jitter_periods": 0.45, "loss_probability": loss, "loss_burst": 3,
              "drift_ppm": drift_ppm, "drift_topic": drift_topic}
    mon, sim = files(tmp_path, nominal_hz, driver_hz, timing)
    with ros_context("--params-file", sim, "--params-file", mon) as (ctx, ex):
        monitor, simulator = MonitorNode(context=ctx), SimulatorNode(context=ctx)
        for n in (monitor, simulator):
            ex.add_node(n)
        lis = Listener(ctx, ex)
        try:
            # 12 s of the driver's time: past every warm-up and the clock's acquisition.
            assert spin_until(ex, lambda: simulator._produced >= 12 * driver_hz, 60.0)
            first = len(lis.diags)
            assert spin_until(ex, lambda: len(lis.diags) >= first + 2, 5.0)
            produced = simulator._produced
            _, kept = StampTiming(simulator.config.timing, driver_hz,
                                  timing_seed(simulator.config.seed)).cycles(
                np.arange(produced), TOPICS)
            lost = int(np.count_nonzero(~kept))
            assert lost > 10 if loss else lost == 0
            for j in JOINTS:
                for c in PAPER_CONSTRAINTS:
                    st = lis.status(status_name(j, c))
                    values = kv(st)
                    assert st.level == DiagnosticStatus.OK, (j, c, st.message)
                    assert values["latched"] == "false"
                    assert values["count.gap_restarts"] == "0"
                    # Lost cycles are bridged (up to those in the clock's first second, which
                    # may pass for jitter); none that was not lost.
                    bridged = int(values["count.bridged_samples"])
                    assert 0.8 * lost <= bridged <= lost, (j, c)
                    assert "count.incomplete_frames" not in values, (j, c)
                    assert abs(float(values["clock_rate [Hz]"]) / driver_hz - 1.0) < 1e-3
            # True until data comes (stale is a fault), then never again.
            flags = [f.data for f in lis.flags]
            assert False in flags and True not in flags[flags.index(False):]
            # The drifting topic's offset from the reference (the first topic heard from) is
            # followed: drift_ppm of the elapsed time.
            joiner = monitor.supervisors["elbow"].joiner
            # Elapsed time of the last frame the monitor joined, not of the last one produced:
            # under load the monitor may be a hundred messages behind the simulator.
            elapsed_s = joiner.last_stamp_s - simulator._origin_ns * 1e-9
            drift_s = drift_ppm * 1e-6 * elapsed_s
            offsets = {t: joiner.offset_s(t) for t in TOPICS}
            reference = joiner._reference
            expected = {t: (drift_s if t == drift_topic else 0.0)
                        - (drift_s if reference == drift_topic else 0.0) for t in TOPICS}
            lag = abs(drift_ppm) * 1e-6 * OFFSET_MEMORY / driver_hz  # of an exponential average
            for t in TOPICS:
                assert abs(offsets[t] - expected[t]) < lag + 5e-6, (t, offsets, reference)
        finally:
            for n in (monitor, simulator, lis.node):
                n.destroy_node()
