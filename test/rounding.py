"""One notion of "equal to rounding" for the tests that compare two paths through the monitor."""
import numpy as np


def assert_close(actual, desired):
    """
    Assert equality to rounding: 1e-9 relative, or 1e-9 of the largest magnitude (at least 1).

    The residuals subtract terms much larger than themselves: ``K_SEA theta_l`` (some 7e3 N·m)
    in joint dynamics, the back-EMF ``K_e dtheta_m`` (some 7 V, scaled by the clock's period
    estimate, which is exact only to rounding) in the electrical constraint. Their rounding is
    that of those terms, not of the residual, so an absolute floor of 1e-9 (N·m, V) is kept.
    """
    desired = np.asarray(desired, dtype=float)
    scale = np.nanmax(np.abs(desired)) if np.isfinite(desired).any() else 1.0
    np.testing.assert_allclose(actual, desired, rtol=1e-9, atol=1e-9 * max(1.0, scale),
                               equal_nan=True)
