"""Joining a joint's readings from several topics by stamp."""
import pytest

from sea_diagnostics.online.sync import StampJoiner

SIGNALS = ("theta_m", "theta_l", "tau_sea")


def joiner(**kw):
    return StampJoiner(SIGNALS, tolerance_s=kw.get("tol", 0.0005),
                       max_pending=kw.get("max_pending", 4), restart_jump_s=1.0)


def test_frame_is_handed_on_when_complete_within_tolerance():
    j = joiner()
    assert j.add(1.000, {"theta_m": 1.0}).frames == []
    assert j.add(1.0003, {"theta_l": 2.0}).frames == []
    r = j.add(0.9998, {"tau_sea": 3.0})
    assert len(r.frames) == 1
    assert r.frames[0].stamp_s == 1.000
    assert r.frames[0].values == {"theta_m": 1.0, "theta_l": 2.0, "tau_sea": 3.0}
    assert j.pending == 0 and j.last_stamp_s == 1.000


def test_older_incomplete_frames_go_first_in_stamp_order():
    j = joiner()
    j.add(1.001, {"theta_m": 1.0, "theta_l": 1.0})  # tau_sea for 1.001 never comes
    j.add(1.002, {"theta_m": 2.0, "theta_l": 2.0})
    r = j.add(1.002, {"tau_sea": 2.0})
    assert [f.stamp_s for f in r.frames] == [1.001, 1.002]
    assert "tau_sea" not in r.frames[0].values
    # The missing reading arriving later is late, not a new frame.
    assert j.add(1.001, {"tau_sea": 1.0}).refused == "late"


def test_pending_frames_are_bounded():
    j = joiner(max_pending=3)
    handed = []
    for k in range(1, 101):  # tau_sea never arrives
        handed += j.add(k * 0.001, {"theta_m": 0.0, "theta_l": 0.0}).frames
    assert j.pending == 3
    assert [round(f.stamp_s, 3) for f in handed] == [round(k * 0.001, 3) for k in range(1, 98)]


def test_refusals_name_the_problem():
    j = joiner()
    assert j.add(0.0, {"theta_m": 1.0}).refused == "zero_stamp"
    j.add(5.0, {"theta_m": 1.0, "theta_l": 1.0, "tau_sea": 1.0})
    assert j.add(5.0, {"theta_m": 1.0}).refused == "repeated_stamp"
    assert j.add(4.99, {"theta_m": 1.0}).refused == "late"
    r = j.add(5.001, {"theta_m": 1.0})
    assert r.refused is None
    assert j.add(5.001, {"theta_m": 9.0}).repeated == ("theta_m",)
    assert j.add(2.0, {"theta_m": 1.0}).refused == "stamp_backwards"
    assert j.pending == 0 and j.last_stamp_s is None
    # After the restart the old stamps are welcome again.
    assert len(j.add(2.0, {"theta_m": 1.0, "theta_l": 1.0, "tau_sea": 1.0}).frames) == 1


def test_repeated_reading_keeps_the_first_value():
    j = joiner()
    j.add(1.0, {"theta_m": 1.0})
    j.add(1.0, {"theta_m": 7.0})
    r = j.add(1.0, {"theta_l": 1.0, "tau_sea": 1.0})
    assert r.frames[0].values["theta_m"] == 1.0


@pytest.mark.parametrize("order", [(0, 1, 2), (2, 1, 0), (1, 2, 0)])
def test_arrival_order_does_not_matter(order):
    readings = [{"theta_m": 1.0}, {"theta_l": 2.0}, {"tau_sea": 3.0}]
    j = joiner()
    frames = []
    for k in order:
        frames += j.add(1.0, readings[k]).frames
    assert len(frames) == 1 and frames[0].values == {"theta_m": 1.0, "theta_l": 2.0,
                                                     "tau_sea": 3.0}


def test_a_source_whose_clock_drifts_stays_joined():
    # theta_m and theta_l come stamped by one clock, tau_sea by another that gains 200 ppm:
    # after 20 s at 1 kHz its stamps are 4 ms (eight tolerances) ahead. The joiner follows the
    # offset, so every frame is complete and carries the reference's stamp.
    j = joiner(max_pending=100)
    frames = []
    for k in range(1, 20_001):
        t = k * 0.001
        frames += j.add(t, {"theta_m": 0.0, "theta_l": 0.0}, source="motor").frames
        frames += j.add(t * (1 + 200e-6), {"tau_sea": float(k)}, source="torque").frames
    assert len(frames) == 20_000
    assert all(len(f.values) == 3 for f in frames)
    assert frames[-1].stamp_s == pytest.approx(20.0)
    assert j.offset_s("torque") == pytest.approx(20.0 * 200e-6, abs=1e-5)
    assert j.offset_s("motor") == 0.0


def test_the_reference_stamp_replaces_that_of_a_source_that_opened_the_frame():
    j = joiner()
    j.add(1.000, {"theta_m": 0.0, "theta_l": 0.0}, source="motor")  # motor is the reference
    j.add(1.0013, {"tau_sea": 0.0}, source="torque")  # opens the next frame before motor
    r = j.add(1.001, {"theta_m": 0.0, "theta_l": 0.0}, source="motor")
    assert [f.stamp_s for f in r.frames] == [1.000, 1.001]
    assert j.offset_s("torque") == pytest.approx(0.0003)


def test_a_source_offset_beyond_the_tolerance_at_the_start_is_not_joined():
    # The offset is learnt from matches, so it must start within the tolerance.
    j = joiner(max_pending=2)
    j.add(1.000, {"theta_m": 0.0, "theta_l": 0.0}, source="motor")
    j.add(1.0008, {"tau_sea": 0.0}, source="torque")
    assert j.pending == 2 and j.offset_s("torque") == 0.0


def test_a_stale_message_restarts_the_joiner_but_keeps_the_offsets():
    # A reading 2 s old restarts the joiner (a publisher restart, as far as it can tell), but
    # the torque clock's offset, by then beyond the tolerance, is kept: joining goes on.
    j = joiner(max_pending=100)
    for k in range(1, 3001):
        t = k * 0.001
        j.add(t, {"theta_m": 0.0, "theta_l": 0.0}, source="motor")
        j.add(t * (1 + 200e-6), {"tau_sea": 0.0}, source="torque")
    offset = j.offset_s("torque")
    assert offset > j.tolerance_s
    assert j.add(1.0, {"theta_m": 0.0, "theta_l": 0.0}, source="motor").refused == \
        "stamp_backwards"
    assert j.offset_s("torque") == offset
    frames = []
    for k in range(1, 101):
        t = 1.0 + k * 0.001
        frames += j.add(t, {"theta_m": 0.0, "theta_l": 0.0}, source="motor").frames
        frames += j.add(t * (1 + 200e-6) + offset - 1.0 * 200e-6, {"tau_sea": 0.0},
                        source="torque").frames
    assert len(frames) == 100 and all(len(f.values) == 3 for f in frames)
