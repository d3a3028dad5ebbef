"""
Malformed ``JointState`` messages, for fuzzing the monitor's inputs.

The seeded fuzz test of the node (``test/nodes/test_monitor_fuzz.py``) and the abuse benchmark
(``bench/abuse.py``, which times the callback on them) draw from the same generator, so the
cost reported is the cost of what the test proves harmless.
"""
from __future__ import annotations

import math

from sensor_msgs.msg import JointState

__all__ = ["KINDS", "SPECIALS", "malformed_joint_state"]

SPECIALS = (math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, -0.0, 1e12)
"""Float values a broken driver may send: every IEEE special, extremes, a subnormal."""

KINDS = ("arrays of random lengths", "no names", "a name twice", "an unknown name",
         "a name twice among an unknown one", "a long unknown name",
         "arrays of float specials")
"""The defects, in the order of the kind drawn."""


def malformed_joint_state(rng, joint: str, k: int) -> JointState:
    """
    Return one malformed message for ``joint``: which defect, and how, drawn from ``rng``.

    Parameters
    ----------
    rng : numpy.random.Generator
        Seeded generator; the same seed gives the same messages.
    joint : str
        A joint the monitor watches, so that some defects reach its supervision.
    k : int
        The message's index, which moves the plausible stamps forward.

    Returns
    -------
    sensor_msgs.msg.JointState
        Stamps among zero, plausible, negative and the largest ``int32`` seconds; one of
        :data:`KINDS`, with values of random normal size (sd 1000) or from :data:`SPECIALS`.

    """
    msg = JointState()
    kind = int(rng.integers(len(KINDS)))
    msg.header.stamp.sec = int(rng.choice([0, 1, 1_000 + k // 1000, 2**31 - 1, -5,
                                           1_700_000_000]))
    msg.header.stamp.nanosec = int(rng.integers(0, 2**32))
    names = {0: [joint], 1: [], 2: [joint, joint], 3: ["ghost"], 4: [joint, "ghost", joint],
             5: ["x" * int(rng.integers(1, 200))], 6: [joint]}[kind]
    msg.name = names
    for field in ("position", "velocity", "effort"):
        n = int(rng.integers(0, 4)) if kind in (0, 6) else len(names)
        values = rng.choice(SPECIALS, n) if kind == 6 else rng.normal(0.0, 1e3, n)
        setattr(msg, field, [float(v) for v in values])
    return msg
