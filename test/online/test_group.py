"""JoinGroup: one joiner for joints that come alike gives the answers of one joiner per joint."""
import dataclasses
import math

import numpy as np
import pytest

from sea_diagnostics.io.topics import SIGNAL_TOPICS, TOPICS
from sea_diagnostics.online.group import JoinGroup, group_supervisors
from sea_diagnostics.online.supervisor import JointSupervisor

JOINTS = ("j0", "j1", "j2", "j3")
SIGNALS = {"motor_states": ("theta_m",), "joint_states": ("theta_l",),
           "sea_torque": ("tau_sea",), "motor_current": ("i_m",), "motor_voltage": ("v_m",)}


def supervisors(monitor_config):
    j = monitor_config.joints[0]
    return [JointSupervisor(dataclasses.replace(j, name=n), monitor_config.settings)
            for n in JOINTS]


def messages(seed, n_cycles=1500):
    """
    Yield ``(stamp, readings by joint, received, topic)`` of a seeded, misbehaving stream.

    Five topics a cycle at 1 kHz, each stamped by its own clock (a drifting offset), in a
    shuffled order; now and then a topic lost, a joint missing from a message or its reading
    NaN or absurd, a zero or repeated stamp, a late message, and once the stamps jumping back
    (a restart).
    """
    rng = np.random.default_rng(seed)
    drift = {t: rng.uniform(-2e-5, 2e-5) for t in TOPICS}
    assert set(SIGNALS) == set(TOPICS)
    for c in range(n_cycles):
        t = 100.0 + c * 1e-3 - (3.0 if c >= 1000 else 0.0)
        for topic in rng.permutation(TOPICS):
            if rng.random() < 0.02:
                continue
            stamp = t + drift[topic] * c * 1e-3
            u = rng.random()
            if u < 0.005:
                stamp = 0.0
            elif u < 0.01:
                stamp -= 0.004  # late
            readings = {}
            for joint in JOINTS:
                if rng.random() < 0.01:
                    continue  # this joint not in the message
                r = {s: float(rng.normal()) for s in SIGNALS[topic]}
                if rng.random() < 0.005:
                    r[SIGNALS[topic][0]] = math.nan if rng.random() < 0.5 else 1e12
                readings[joint] = r
            for _ in range(2 if rng.random() < 0.005 else 1):  # sometimes sent twice
                yield stamp, readings, c * 1e-3, topic


def snapshot(sup):
    j = sup.joiner
    return (dict(sup.counters), sup.received(), round(j.last_stamp_s, 6),
            sorted(j._offsets), [(round(f.stamp_s, 6), f.source, sorted(f.values))
                                 for f in j._pending],
            sup.fault, [(c, round(t, 6)) for c, t in sup.latches])


def assert_offsets_close(a, b):
    """Check the offsets: a member that rejoined took the group's, nanoseconds from its own."""
    for source, (offset, _) in a.joiner._offsets.items():
        assert offset == pytest.approx(b.joiner._offsets[source][0], abs=1e-7)


def taken(group, stamp, readings, received, topic, by_columns):
    """
    Give ``group`` one message; return what it took and whether by columns.

    By :meth:`JoinGroup.add_columns` when ``by_columns`` and it can (every member joined and
    in the message), else by :meth:`JoinGroup.add`; the isolation's part deferred to
    :meth:`JoinGroup.finish`, as the node does.
    """
    names = group.names
    by = by_columns and group.all_joined and all(n in readings for n in names)
    if by:
        columns = {s: [readings[n][s] for n in names] for s in readings[names[0]]}
        got = group.add_columns(stamp, columns, received, topic, defer=True)
    else:
        got = group.add(stamp, readings, received, topic, defer=True)
    group.finish()  # (as the node does, once it has published a fault)
    return got.evaluated(), by


def late_taker(group):
    """
    Play the node's isolation thread late, in this thread: ``(queue, take_all)``.

    Put ``group.hand_over()`` on ``queue``; ``take_all()`` takes what is queued, in order, as
    the thread does, and is what the bank awaits when it must use an isolator itself.
    """
    queue = []

    def take_all():
        while queue:
            bank, items = queue.pop(0)
            for item in items:
                bank.isolate(item)
                bank.settle(item)

    group.bank.await_handed_over = take_all
    return queue, take_all


@pytest.mark.parametrize("seed, by_columns", [(1, False), (2, False), (3, False), (1, True)])
def test_a_group_answers_as_one_joiner_per_joint(monitor_config, seed, by_columns):
    grouped, alone = supervisors(monitor_config), supervisors(monitor_config)
    group = JoinGroup(grouped)
    assert group.joined == JOINTS == group.names
    split_seen = rejoined = False
    columns_taken = 0
    for stamp, readings, received, topic in messages(seed):
        out, by = taken(group, stamp, readings, received, topic, by_columns)
        columns_taken += by
        got = {sup.name: ev for sup, ev in out}
        want = {sup.name: sup.add(stamp, readings[sup.name], received, topic)
                for sup in alone if sup.name in readings}
        assert got.keys() == want.keys()
        for name in got:
            assert len(got[name]) == len(want[name])
            for (ta, oa), (tb, ob) in zip(got[name], want[name]):
                # a rejoined member uses the group's topic offsets, nanoseconds from its own:
                # a frame no reference reading came for carries a stamp that far apart
                assert ta == pytest.approx(tb, abs=1e-7) and oa.keys() == ob.keys()
                a, b = (np.array(list(o.values()), float).reshape(-1, 6) for o in (oa, ob))
                # decisions alike; values to what nanoseconds of stamp make of random
                # readings (a derivative of noise: differences of terms of thousands)
                np.testing.assert_array_equal(a[:, 2:4], b[:, 2:4])
                np.testing.assert_allclose(a, b, rtol=1e-4,
                                           atol=1e-5 * max(1.0, np.nanmax(np.abs(b),
                                                                          initial=0.0)))
        assert [a.fault for a in grouped] == [b.fault for b in alone]
        # ... and the isolation alike (the group's isolators take their part at the end)
        assert [a.monitor.suspects for a in grouped] == [b.monitor.suspects for b in alone]
        assert [a.monitor.isolator.mask for a in grouped] == \
            [b.monitor.isolator.mask for b in alone]
        rejoined |= split_seen and len(group.joined) == len(JOINTS)
        split_seen |= len(group.joined) < len(JOINTS)
    assert split_seen and rejoined  # the stream split members off, and they joined again
    assert columns_taken > 0 if by_columns else columns_taken == 0
    for a, b in zip(grouped, alone):
        assert snapshot(a) == snapshot(b)
        assert_offsets_close(a, b)
    assert any(sup.fault for sup in alone)  # random readings: faults latched, and seen alike
    group.detach()
    for a, b in zip(grouped, alone):
        assert snapshot(a) == snapshot(b)  # ... and a detached member is in its own state


def test_members_join_again_once_their_state_is_the_groups(monitor_config):
    sups = supervisors(monitor_config)
    group = JoinGroup(sups)
    full = {j: {"theta_m": 0.0} for j in JOINTS}
    group.add(100.000, full, 0.0, "motor_states")
    group.add(100.001, {j: v for j, v in full.items() if j != "j2"}, 0.0, "motor_states")
    assert group.joined == ("j0", "j1", "j3")
    for k, topic in enumerate(TOPICS):
        readings = {j: {s: 0.0 for s in SIGNALS[topic]} for j in JOINTS}
        group.add(100.002, readings, 0.0, topic)
    # j2 missed the stamp 100.001 frame, which the pending limit or the next complete frame
    # hands on: once both have no frame waiting at that stamp, they decide alike again
    for c in range(3, 6):
        for topic in TOPICS:
            readings = {j: {s: 0.0 for s in SIGNALS[topic]} for j in JOINTS}
            group.add(100.0 + c * 1e-3, readings, 0.0, topic)
    assert group.joined == JOINTS


def test_joints_that_need_other_signals_are_other_groups(monitor_config):
    j = monitor_config.joints[0]
    elec = dataclasses.replace(j, name="e", constraints=("electrical_motor",))
    sups = supervisors(monitor_config) + [JointSupervisor(elec, monitor_config.settings)]
    groups = group_supervisors(sups)
    assert sorted(g.joined for g in groups) == [("e",), JOINTS]


@pytest.mark.parametrize("seed, lag", [(1, 7), (2, 50)])
def test_isolation_handed_over_and_taken_late_answers_as_taken_at_once(monitor_config, seed,
                                                                       lag):
    # The node hands the isolators' part of each message to a thread of its own, which may
    # lag; here the lag is played in one thread: the work of `lag` messages taken at once, and
    # all of it whenever the bank must use an isolator itself (await_handed_over).
    grouped, alone = supervisors(monitor_config), supervisors(monitor_config)
    group = JoinGroup(grouped)
    now = supervisors(monitor_config)
    at_once = JoinGroup(now)  # (a group whose isolators take their part at once)
    queue, take_all = late_taker(group)
    handed = 0
    for n, (stamp, readings, received, topic) in enumerate(messages(seed)):
        group.add(stamp, readings, received, topic, defer=True)
        bank, items = group.hand_over()
        handed += len(items)
        queue.append((bank, items))
        at_once.add(stamp, readings, received, topic)
        for sup in alone:
            if sup.name in readings:
                sup.add(stamp, readings[sup.name], received, topic)
        if n % lag == 0:
            take_all()
            assert group.bank.handed_over == 0
            assert [a.monitor.isolator.mask for a in grouped] == \
                [b.monitor.isolator.mask for b in alone]
            assert [a.monitor.suspects for a in grouped] == [b.monitor.suspects for b in alone]
    take_all()
    assert handed > 0  # (the isolators did work around alarms)
    for a, b, c in zip(grouped, alone, now):
        assert snapshot(a) == snapshot(b) == snapshot(c)
        ia, ib, ic = a.monitor.isolator, b.monitor.isolator, c.monitor.isolator
        assert {s: (e.rejected_s, e.by) for s, e in ia.evidence.items()} == \
            {s: (e.rejected_s, e.by) for s, e in ic.evidence.items()}
        for s, e in ib.evidence.items():  # (alone: stamps nanoseconds apart, as above)
            assert ia.evidence[s].by == e.by
            want = pytest.approx(e.rejected_s, abs=1e-7, nan_ok=True)
            assert ia.evidence[s].rejected_s == want
        # the buffer as the group taking it at once left it, to the bit
        np.testing.assert_array_equal(ia._ring.ordered(), ic._ring.ordered())
        np.testing.assert_array_equal(ia._held, ic._held)


def test_a_warning_alone_handed_over_late_leaves_the_buffer_as_taken_at_once(
        monitor_config, simulator_config):
    # A short WARN (a 3 N·m torque bias for 100 ms: no fault latched) hands the isolator a
    # few samples; the calm ones after it must wait for them, not go into its buffer by the
    # compiled step first (the review found them there, ahead of the warning's).
    from sea_diagnostics.sim.simulation import Simulation

    data = Simulation(simulator_config).advance(4000)[simulator_config.joints[0].name]
    x = {s: np.stack([v, v], axis=1) for s, v in data.measured.items()}
    x["tau_sea"][3000:3100, 0] += 3.0
    late, now = supervisors(monitor_config)[:2], supervisors(monitor_config)[:2]
    lagging, at_once = JoinGroup(late), JoinGroup(now)
    queue, take_all = late_taker(lagging)
    topics = {}
    for s in late[0].monitor.inputs:
        topics.setdefault(SIGNAL_TOPICS[s][0], []).append(s)
    handed = 0
    for k in range(data.t.size):
        for topic, signals in topics.items():
            columns = {s: x[s][k].tolist() for s in signals}
            lagging.add_columns(100.0 + data.t[k], columns, data.t[k], topic, defer=True)
            bank, items = lagging.hand_over()
            handed += len(items)
            queue.append((bank, items))
            at_once.add_columns(100.0 + data.t[k], columns, data.t[k], topic)
        if k % 200 == 199:  # (the warning over before its samples are taken)
            take_all()
    take_all()
    assert handed > 0 and not any(sup.fault for sup in late + now)
    for a, c in zip(late, now):
        np.testing.assert_array_equal(a.monitor.isolator._ring.ordered(),
                                      c.monitor.isolator._ring.ordered())
        assert a.monitor.isolator.active == c.monitor.isolator.active
