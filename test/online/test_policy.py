"""The runtime-change policy: what each change does to detection, and what each policy accepts."""
import pytest

from sea_diagnostics.core.params import monitor_parameters
from sea_diagnostics.online.policy import (NEUTRAL_KEYS, POLICIES, Change, describe, direction,
                                           review)

J = ("elbow",)


@pytest.mark.parametrize("name, old, new, expected", [
    ("elbow.threshold.torsional_spring", 12.0, 6.0, "tighter"),
    ("elbow.threshold.torsional_spring", 12.0, 1e9, "looser"),
    ("elbow.threshold_gain.joint_dynamics", 0.0, 0.05, "looser"),
    ("stale_timeout_s", 0.5, 0.2, "tighter"),
    ("min_violation_s", 0.0, 0.1, "looser"),
    ("latch_faults", True, False, "looser"),
    ("reset_hold_s", 0.0, 2.0, "tighter"),
    ("stale_is_fault", False, True, "tighter"),
    ("elbow.constraints", ["joint_dynamics"], ["torsional_spring", "joint_dynamics"], "tighter"),
    ("elbow.constraints", ["torsional_spring", "joint_dynamics"], ["joint_dynamics"], "looser"),
    ("elbow.constraints", ["torsional_spring"], ["joint_dynamics"], "undetermined"),
    ("elbow.k_eq", 4583.7, 5729.6, "undetermined"),
    ("filter.cutoff_hz", 5.0, 8.0, "undetermined"),
    ("elbow.threshold.torsional_spring", None, 6.0, "undetermined"),  # not set before
    ("diagnostic_period_s", 0.5, 0.1, "neutral"),
    ("warn_fraction", 0.8, 0.5, "neutral"),
    ("elbow.k_eq", 4583.7, 4583.7, "neutral"),  # the same value
    # A CUSUM: a lower h or drift sums more evidence; a lower sigma weighs each sample more
    # (in the residual's unit, it lowers both the drift k sigma and the threshold h sigma).
    # a lower h raises sooner, but lowers the cap 2 h, so a fault can clear sooner
    ("elbow.cusum.threshold.joint_dynamics", 40.0, 30.0, "undetermined"),
    ("elbow.cusum.drift.joint_dynamics", 0.25, 0.5, "looser"),
    ("elbow.cusum.sigma.electrical_motor", 0.03, 0.02, "tighter"),
    ("elbow.cusum.mean.electrical_motor", 0.0, 0.01, "undetermined"),
    ("elbow.cusum.whitening.electrical_motor", [0.4], [0.3], "undetermined"),
    ("elbow.evaluation.torsional_spring", "lowpass", "cusum", "undetermined"),
])
def test_direction_of_each_kind_of_change(name, old, new, expected):
    assert direction(name, old, new, J) == expected


def test_a_joint_named_like_a_setting_is_told_apart():
    # "elbow.threshold..." is a joint's; without the joint list the prefix is not stripped.
    assert direction("elbow.threshold.torsional_spring", 12.0, 6.0, ()) == "undetermined"


def test_every_neutral_key_is_a_parameter_of_the_monitor():
    assert NEUTRAL_KEYS <= set(monitor_parameters(["j"]))


def test_each_policy_accepts_what_it_says():
    neutral = Change("diagnostic_period_s", 0.5, 0.1, "neutral")
    tighter = Change("elbow.threshold.torsional_spring", 12.0, 6.0, "tighter")
    looser = Change("latch_faults", True, False, "looser")
    unknown = Change("elbow.k_eq", 1.0, 2.0, "undetermined")
    assert review("locked", [neutral]) == (True, "")
    ok, why = review("locked", [neutral, tighter])
    assert not ok and why == (
        "refused by runtime_change_policy locked (only changes that cannot decide a fault are "
        "accepted): elbow.threshold.torsional_spring: 12.0 -> 6.0 (tighter)")
    assert review("tighten_only", [neutral, tighter]) == (True, "")
    ok, why = review("tighten_only", [tighter, looser, unknown])
    assert not ok
    assert why.endswith("latch_faults: True -> False (looser); elbow.k_eq: 1.0 -> 2.0 "
                        "(undetermined)")
    assert review("open", [neutral, tighter, looser, unknown]) == (True, "")
    assert POLICIES == ("locked", "tighten_only", "open")
    assert describe(looser) == "latch_faults: True -> False (looser)"


def test_an_unknown_policy_is_an_error():
    with pytest.raises(ValueError, match=r"runtime_change_policy must be one of locked, "
                                         r"tighten_only, open, got 'lax'"):
        review("lax", [])
