"""
The gap rule: when consecutive stamps have samples missing between them.

Stamps ``dt_s`` apart at a nominal rate ``fs`` have ``round(dt_s fs) - 1`` samples missing;
there is a gap when at least one is, that is when ``dt_s fs >= 1.5``: stamps at least one and
a half periods apart. The filters, the detector's warm-up and calibration's stretches all use
this rule, through these two functions.
"""
from __future__ import annotations

import numpy as np

__all__ = ["GAP_PERIODS", "is_gap", "missing_samples"]

GAP_PERIODS = 1.5
"""Stamps at least this many nominal periods apart have a sample missing between them."""


def is_gap(dt_s, sample_rate_hz: float):
    """
    Whether stamps ``dt_s`` apart [s] have samples missing between them.

    ``dt_s`` may be a float (gives a bool) or an array (gives a bool array).

    Examples
    --------
    >>> is_gap(0.0014, 1000.0), is_gap(0.0016, 1000.0)
    (False, True)

    """
    return dt_s * sample_rate_hz >= GAP_PERIODS


def missing_samples(dt_s, sample_rate_hz: float):
    """
    Return how many samples are missing between stamps ``dt_s`` apart [s].

    ``dt_s`` is a float or an array. The count is 0 when none is missing (or less, for
    stamps closer than a period).

    Examples
    --------
    >>> missing_samples(0.004, 1000.0)
    3

    """
    if isinstance(dt_s, float):
        return round(dt_s * sample_rate_hz) - 1
    return np.rint(np.asarray(dt_s) * sample_rate_hz).astype(np.int64) - 1
