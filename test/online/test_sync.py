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
