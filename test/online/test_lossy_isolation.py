"""
Isolation through the online layer when a reader loses messages topic by topic.

A best-effort reader that falls behind loses the oldest messages of each topic's queue: a
stretch of every topic, each starting and ending a sample or two apart, so the frames about the
stretch are incomplete (some constraints not evaluated) and a channel whose input was lost for
longer than ``max_bridged_gap_s`` restarts its filters while the frame stamps show a shorter
gap. (A node CI run named three sensors for a torque bias after such losses.)
"""
import dataclasses

import numpy as np
import pytest

from sea_diagnostics.core.detector import Level
from sea_diagnostics.io.topics import SIGNAL_TOPICS
from sea_diagnostics.online.supervisor import JointSupervisor
from sea_diagnostics.sim.faults import FaultSpec
from sea_diagnostics.sim.simulation import Simulation

T0 = 1000.0


@pytest.fixture(scope="module")
def torque_bias(simulator_config):
    """5 s of the paper's joint with a 15 N·m torque bias from 3 s."""
    sj = dataclasses.replace(simulator_config.joints[0],
                             fault=FaultSpec("tau_sea", "bias", 3.0, 15.0))
    return Simulation(dataclasses.replace(simulator_config, joints=(sj,))).advance(5000)[sj.name]


def topics_of(data):
    out = {}
    for s, (topic, _) in SIGNAL_TOPICS.items():
        if s in data.measured:
            out.setdefault(topic, []).append(s)
    return out


def feed(sup, data, lost):
    """Give ``sup`` the samples of ``data``, topic by topic, but those ``lost[topic]`` marks."""
    topics = topics_of(data)
    for k in range(data.t.size):
        for topic, signals in topics.items():
            if not lost[topic][k]:
                t = T0 + data.t[k]
                sup.add(t, {s: float(data.measured[s][k]) for s in signals}, t, topic)
    sup.monitor.isolator.flush()


def stalled(data, seed, stalls=3, longest=60):
    """Per topic, the samples a reader stalled ``stalls`` times after the fault loses."""
    rng = np.random.default_rng(seed)
    lost = {t: np.zeros(data.t.size, dtype=bool) for t in topics_of(data)}
    for _ in range(stalls):
        a, n = int(rng.integers(3000, 4500)), int(rng.integers(longest // 3, longest))
        for t in lost:
            skew = int(rng.integers(0, 3))  # each topic's queue overflows a little apart
            lost[t][a + skew:a + skew + n] = True
    return lost


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_stalled_readers_losses_leave_a_torque_bias_to_the_torque_sensor(
        monitor_config, torque_bias, seed):
    sup = JointSupervisor(monitor_config.joints[0], monitor_config.settings)
    feed(sup, torque_bias, stalled(torque_bias, seed))
    assert sup.counters["incomplete_frames"] > 0  # (the losses this is about)
    # Before: the frames with the torsional constraint not evaluated passed for calm ones
    # and ended the isolation, which began again on a buffer with the bias in it: suspects
    # ambiguous, or none, in 20 of 20 such streams.
    assert sup.monitor.suspects == ("tau_sea",)


def test_an_incomplete_frame_keeps_the_decisions_of_the_constraints_it_lacks(
        monitor_config, torque_bias):
    sup = JointSupervisor(monitor_config.joints[0], monitor_config.settings)
    nothing = np.zeros(torque_bias.t.size, dtype=bool)
    n = int(np.searchsorted(torque_bias.t, 3.5))
    cut = dataclasses.replace(torque_bias, t=torque_bias.t[:n],
                              measured={s: v[:n] for s, v in torque_bias.measured.items()})
    feed(sup, cut, {t: nothing for t in topics_of(cut)})
    iso = sup.monitor.isolator
    assert iso.active and sup.monitor.suspects == ("tau_sea",)
    # The electrical constraint alone, calm, for 50 ms: the others' faults are still raised.
    out = {"electrical_motor": (0.0, 0.0, Level.OK, False, 1.0, np.nan)}
    for k in range(50):
        iso.step(T0 + 3.5 + k * 1e-3, out)
    iso.flush()
    assert iso.active and iso.suspects == ("tau_sea",)
    # ... and a reset forgets them: calm then ends the isolation.
    iso.clear()
    for k in range(50, 60):
        iso.step(T0 + 3.5 + k * 1e-3, out)
    assert not iso.active and iso.suspects == ()


def test_a_channel_restarted_over_its_own_inputs_gap_ends_the_evidence(
        monitor_config, torque_bias):
    # The torque topic alone lost for 30 ms just after the fault: the frames (stamps) have no
    # gap, but the two constraints that read tau_sea restart their filters over it.
    lost = {t: np.zeros(torque_bias.t.size, dtype=bool) for t in topics_of(torque_bias)}
    k = int(np.searchsorted(torque_bias.t, 3.1))
    lost["sea_torque"][k:k + 30] = True
    sup = JointSupervisor(monitor_config.joints[0], monitor_config.settings)
    feed(sup, torque_bias, lost)
    iso = sup.monitor.isolator
    assert sup.monitor.channels["torsional_spring"].gap_restarts == 1
    assert iso._gap_s == pytest.approx(T0 + 3.099, abs=1e-6)
    assert all(e.rejected_s <= iso._gap_s for e in iso.evidence.values() if e.rejected)
    assert "tau_sea" in sup.monitor.suspects
