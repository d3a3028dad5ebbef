"""Detector rules: warm-up, warn band, minimum violation time, latch and reset."""
import math

import numpy as np
import pytest

from sea_diagnostics.core.detector import Detector, Level

FS = 1000.0


def stamps(n, t0=0.0):
    return t0 + np.arange(n) / FS


def run(det, e, invalid=None, t0=0.0):
    t = stamps(len(e), t0)
    e = np.asarray(e, dtype=float)
    inv = np.zeros(e.size, dtype=bool) if invalid is None else np.asarray(invalid)
    return det.process(t, e, inv)


def test_levels_ok_warn_fault_and_warmup():
    det = Detector(threshold=10.0, warn_fraction=0.8, min_violation_s=0.0, latch=True,
                   warmup_s=0.005)
    e = [20, 20, 20, 20, 20, 1, 8.5, 10.0, 10.5, 1.0]
    d = run(det, e)
    assert list(d.level) == [Level.WARMUP] * 5 + [Level.OK, Level.WARN, Level.WARN,
                                                  Level.FAULT, Level.FAULT]
    assert list(d.fault) == [False] * 8 + [True, True]
    st = det.state
    assert st.detection_s == pytest.approx(0.008)
    assert st.first_violation_s == pytest.approx(0.008)
    assert st.peak == 10.5  # warm-up samples do not count


def test_latched_fault_stays_and_reset_is_refused_while_violated():
    det = Detector(10.0, 0.8, 0.0, latch=True, warmup_s=0.0)
    run(det, [1, 11, 12])
    ok, why = det.clear_fault()
    assert not ok and why == "filtered residual 12 still above threshold 10"
    d = run(det, [1, 1], t0=0.003)
    assert d.fault.all()  # latched
    ok, why = det.clear_fault()
    assert ok and why == "fault cleared"
    assert math.isnan(det.state.detection_s) and math.isnan(det.state.peak)
    d = run(det, [1, 1], t0=0.005)
    assert not d.fault.any()
    assert det.clear_fault() == (True, "no fault latched")


@pytest.mark.parametrize("streaming", [False, True])
def test_reset_hold_waits_until_the_residual_stayed_under_threshold_long_enough(streaming):
    det = Detector(10.0, 0.8, 0.0, latch=True, warmup_s=0.0, reset_hold_s=0.004)
    e = [1, 11, 12, 1, 1, 1]  # over at 1 and 2 ms, under from 3 ms: 3 ms under by 5 ms
    if streaming:
        for k, x in enumerate(e):
            det.step(k / FS, float(x), False)
    else:
        run(det, e)
    assert det.state.last_over_s == pytest.approx(0.002)
    assert det.clear_fault() == (False, "under threshold for 0.003 s only; reset_hold_s asks "
                                        "0.004 s")
    run(det, [1], t0=0.006)
    assert det.clear_fault() == (True, "fault cleared")


def test_reset_hold_counts_from_the_end_of_a_warm_up_when_nothing_was_over_since():
    # A latched fault taken over by a re-initialised joint: its filters warmed up afresh.
    det = Detector(10.0, 0.8, 0.0, latch=True, warmup_s=0.002, reset_hold_s=0.003)
    det.state.latched = True
    run(det, [1, 1, 1, 1])  # warm until 2 ms, under since
    assert det.clear_fault() == (False, "under threshold for 0.001 s only; reset_hold_s asks "
                                        "0.003 s")
    run(det, [1, 1], t0=0.004)
    assert det.clear_fault() == (True, "fault cleared")


def test_unlatched_fault_follows_the_residual():
    det = Detector(10.0, 0.8, 0.0, latch=False, warmup_s=0.0)
    d = run(det, [1, 11, 12, 1, 11])
    assert list(d.fault) == [False, True, True, False, True]
    assert det.state.detection_s == pytest.approx(0.001)  # first detection is remembered


def test_min_violation_time_ignores_short_excursions():
    det = Detector(10.0, 0.8, min_violation_s=0.003, latch=True, warmup_s=0.0)
    # Runs over threshold of 3 samples (2 ms) and 5 samples (4 ms) at 1 kHz.
    e = [1, 11, 11, 11, 1, 1, 11, 11, 11, 11, 11, 1]
    d = run(det, e)
    assert list(d.fault) == [False] * 9 + [True, True, True]
    assert det.state.first_violation_s == pytest.approx(0.006)
    assert det.state.detection_s == pytest.approx(0.009)


def test_min_violation_run_continues_across_chunks():
    e = np.array([1, 11, 11, 11, 11, 11, 1], dtype=float)
    whole = Detector(10.0, 0.8, 0.004, True, 0.0)
    ref = whole.process(stamps(7), e, np.zeros(7, dtype=bool)).fault
    split = Detector(10.0, 0.8, 0.004, True, 0.0)
    parts = [split.process(stamps(7)[i:i + 1], e[i:i + 1], np.zeros(1, dtype=bool)).fault
             for i in range(7)]
    np.testing.assert_array_equal(np.concatenate(parts), ref)
    assert ref[5] and not ref[4]


def test_invalid_inputs_fault_even_in_warmup_and_block_reset():
    det = Detector(10.0, 0.8, 0.0, latch=True, warmup_s=1.0)
    d = run(det, [np.nan, np.nan, 1.0], invalid=[False, True, False])
    assert list(d.fault) == [False, True, True]
    assert list(d.level) == [Level.WARMUP, Level.FAULT, Level.FAULT]
    run(det, [np.nan], invalid=[True], t0=0.003)
    assert det.clear_fault() == (False, "inputs still invalid (non-finite readings)")


def test_restart_forgets_latched_fault_and_starts_a_new_warmup():
    det = Detector(10.0, 0.8, 0.0, latch=True, warmup_s=0.002)
    run(det, [1, 1, 1, 20])
    assert det.state.latched
    det.restart()
    d = run(det, [20, 20, 20], t0=10.0)
    assert list(d.level) == [Level.WARMUP, Level.WARMUP, Level.FAULT]


def test_empty_chunk_changes_nothing():
    det = Detector(10.0, 0.8, 0.0, True, 0.0)
    d = det.process(np.zeros(0), np.zeros(0), np.zeros(0, dtype=bool))
    assert d.level.size == 0 and d.fault.size == 0
    assert math.isnan(det.state.warmup_end_s)


def test_invalid_samples_are_never_ok_while_debounced():
    det = Detector(10.0, 0.8, min_violation_s=0.003, latch=True, warmup_s=0.0)
    d = run(det, [1.0, np.nan, np.nan, np.nan, np.nan, np.nan],
            invalid=[False, True, True, True, True, True])
    assert list(d.level) == [Level.OK, Level.WARN, Level.WARN, Level.WARN, Level.FAULT,
                             Level.FAULT]


def test_warmup_waits_for_a_valid_sample():
    det = Detector(10.0, 0.8, 0.0, latch=False, warmup_s=0.002)
    run(det, [np.nan] * 3, invalid=[True] * 3)
    assert math.isnan(det.state.warmup_end_s)
    run(det, [1.0], t0=0.003)
    assert det.state.warmup_end_s == pytest.approx(0.005)


def test_reset_is_refused_while_warming_up_or_over_threshold_in_warmup():
    det = Detector(10.0, 0.8, 0.0, latch=True, warmup_s=0.0)
    run(det, [1, 20])
    assert det.state.latched
    det.restart_warmup()  # e.g. stamps restarted: a new warm-up begins at the next sample
    det.warmup_s = 1.0
    run(det, [1.0, 1.0], t0=5.0)
    assert det.clear_fault() == (
        False, "still warming up; the fault can be reset once decisions resume")
    run(det, [15.0], t0=5.002)
    ok, why = det.clear_fault()
    assert not ok and "still above threshold" in why
