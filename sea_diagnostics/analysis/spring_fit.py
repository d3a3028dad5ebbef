"""
The spring characteristic ``f(D) = K_eq D + c_2 D^2 + ... + c_n D^n`` from healthy data.

The torsional relation stays linear in its coefficients with the higher terms: each power of
the deflection ``D`` (past the gear play, with ``G_r`` known) passes through the same
state-variable filter as the torque (:mod:`.identify`), and least squares gives ``K_eq``
and ``c_2 ... c_n``. The degree is chosen by held-out error, not by the fit: the filtered
samples are cut into ``2 FOLDS`` contiguous blocks, every degree from 1 to ``max_degree`` is
fitted without each fold's two blocks and judged on them, and the lowest degree whose
held-out RMS is within one standard error of the best one's wins (the one-standard-error
rule: a higher degree must earn its terms on data it has not seen). The 95 % band of ``f``
over the deflections the data span is from the Newey-West covariance of the coefficients.

``G_r`` identified by the linear fit absorbs part of a curved characteristic (the deflection
is a small difference of the angles, and a ratio off by 0.1 % tilts it by a tenth of its
size), so with ``refine_gear_ratio`` the ratio is found again with the characteristic: the
fit's RMS is minimised over ``G_r`` (within 1 % of the linear fit's) for the degree chosen,
the held-out errors are worked out again at that ratio (the degree kept), and the ratio's
interval comes with the coefficients' from the relation linearised at the optimum (its
derivative in ``G_r`` one more column).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

from ..core.constraints import dead_zone, spring_torque
from ..core.params import MAX_SPRING_TERMS
from .identify import Z95, filtered_terms, linear_fit

__all__ = ["FOLDS", "MAX_DEGREE", "RANGE_MARGIN_SD", "SpringFit", "fit_spring"]

MAX_DEGREE = MAX_SPRING_TERMS + 1
FOLDS = 5
RANGE_MARGIN_SD = 4.0
"""The written range's margin beyond the data's, in SDs of the deflection's noise."""


@dataclass(frozen=True)
class SpringFit:
    """
    The identified characteristic.

    Attributes
    ----------
    degree : int
        ``n``, chosen (or asked for).
    k_eq : float
        The linear term [N·m/rad].
    terms : tuple of float
        ``c_2 ... c_n`` [N·m/rad^k].
    k_eq_ci95 : float
        Half-width of ``k_eq``'s 95 % interval [N·m/rad].
    range_rad : tuple of float
        The lowest and highest deflection past the play in the data [rad].
    band : float
        The widest 95 % half-width of ``f`` over that range [N·m].
    heldout_rms : tuple of float
        Per degree from 1, the held-out RMS of the filtered relation [N·m].
    heldout_se : tuple of float
        Its standard error over the folds [N·m].
    rms, r2 : float
        The chosen degree's fit over all the data: RMS [N·m] and share of the variance.
    gear_ratio, gear_ratio_ci95 : float
        ``G_r`` the deflection was taken with, and its 95 % interval when it was refined
        with the characteristic (else 0: as given).
    noise_rad : float
        Standard deviation of the deflection's sample-to-sample noise [rad]: from the median
        absolute deviation of its differences, over sqrt(2).

    """

    degree: int
    k_eq: float
    terms: tuple
    k_eq_ci95: float
    range_rad: tuple
    band: float
    heldout_rms: tuple
    heldout_se: tuple
    rms: float
    r2: float
    gear_ratio: float = math.nan
    gear_ratio_ci95: float = 0.0
    noise_rad: float = 0.0

    @property
    def written_range_rad(self) -> tuple:
        """
        Return the range to warn outside of: :attr:`range_rad` widened by 4 noise SDs.

        The ends of the data are its noise's extremes: a run that reaches them again would
        pass them by its noise alone, which is not a deflection the fit has not seen.
        """
        lo, hi = self.range_rad
        return (lo - RANGE_MARGIN_SD * self.noise_rad, hi + RANGE_MARGIN_SD * self.noise_rad)

    def secant_n_m_per_rad(self, d: float) -> float:
        """Return ``f(d) / d``, the characteristic's secant stiffness at ``d`` [N·m/rad]."""
        return spring_torque(d, self.k_eq, self.terms) / d


def _design(f: dict, degree: int) -> np.ndarray:
    return np.column_stack([f[f"d{k}"] for k in range(1, degree + 1)])


def _lstsq(a: np.ndarray, y: np.ndarray) -> np.ndarray:
    scale = np.sqrt(np.mean(a * a, axis=0))
    scale[scale == 0.0] = 1.0
    coef, *_ = np.linalg.lstsq(a / scale, y, rcond=None)
    return coef / scale


def _filtered(stretches, svf, gear_ratio: float, half: float, degree: int, extra=None,
              torque: bool = True):
    """Return the filtered torque and powers of the deflection (and ``extra``'s terms)."""
    def deflection(s):
        return dead_zone(s["theta_m"] / gear_ratio - s["theta_l"], half)
    terms = {"tau_sea": (lambda s: s["tau_sea"], 0)} if torque else {}
    for k in range(1, degree + 1):
        terms[f"d{k}"] = (lambda s, k=k: deflection(s) ** k, 0)
    terms.update(extra(deflection) if extra else {})
    return filtered_terms(stretches, svf, terms)


def _choose(f: dict, top: int, max_degree: int, degree) -> tuple:
    """Held-out RMS and its standard error per degree, and the degree chosen (or given)."""
    y = f["tau_sea"]
    n = y.size
    block = np.minimum(np.arange(n) * (2 * FOLDS) // n, 2 * FOLDS - 1)
    fold = block % FOLDS  # two blocks each, apart in time
    errors = np.empty((top, FOLDS))
    for deg in range(1, top + 1):
        a = _design(f, deg)
        for k in range(FOLDS):
            out = fold == k
            coef = _lstsq(a[~out], y[~out])
            errors[deg - 1, k] = np.sqrt(np.mean((y[out] - a[out] @ coef) ** 2))
    rms_cv = np.sqrt(np.mean(errors ** 2, axis=1))
    se = errors.std(axis=1, ddof=1) / math.sqrt(FOLDS)
    if degree is None:
        best = int(np.argmin(rms_cv[:max_degree]))
        degree = 1 + int(np.flatnonzero(rms_cv[:max_degree] <= rms_cv[best] + se[best])[0])
    return rms_cv, se, degree


def _refined_ratio(stretches, svf, y: np.ndarray, gear_ratio: float, half: float,
                   degree: int) -> float:
    """``G_r`` that minimises the fit's RMS with a characteristic of ``degree``; ``y``: F{tau}."""
    def rss(g):
        a = _design(_filtered(stretches, svf, g, half, degree, torque=False), degree)
        return float(np.sum((y - a @ _lstsq(a, y)) ** 2))
    res = minimize_scalar(rss, bounds=(0.99 * gear_ratio, 1.01 * gear_ratio),
                          method="bounded", options={"xatol": 1e-7 * gear_ratio})
    return float(res.x)


def fit_spring(stretches, svf, gear_ratio: float, backlash_rad: float = 0.0,
               max_degree: int = MAX_DEGREE, degree: int | None = None,
               refine_gear_ratio: bool = False) -> SpringFit:
    """
    Identify the characteristic from healthy stretches.

    Parameters
    ----------
    stretches : list of dict
        Finite, gap-free stretches of ``theta_m``, ``theta_l``, ``tau_sea`` (as
        :func:`~.identify.identify_torsional` takes them).
    svf : StateVariableFilter
        The identification filter.
    gear_ratio : float
        ``G_r``, known or identified by the linear fit [-].
    backlash_rad : float
        The gear play ``b``, taken out of the deflection as the monitor does [rad].
    max_degree : int
        The highest degree tried, 1 to :data:`MAX_DEGREE`.
    degree : int, optional
        Fit this degree instead of choosing one (the held-out errors are still reported).
    refine_gear_ratio : bool
        Find ``G_r`` again with a characteristic of degree above 1 (``gear_ratio`` is then
        the linear fit's, the search's start).

    Returns
    -------
    SpringFit

    Raises
    ------
    ValueError
        For a degree out of range, or too few samples to hold out.

    """
    if not 1 <= max_degree <= MAX_DEGREE:
        raise ValueError(f"the spring's degree must be from 1 to {MAX_DEGREE}, got "
                         f"{max_degree}")
    if degree is not None and not 1 <= degree <= MAX_DEGREE:
        raise ValueError(f"the spring's degree must be from 1 to {MAX_DEGREE}, got {degree}")
    top = max(max_degree, degree or 1)
    half = 0.5 * backlash_rad
    f = _filtered(stretches, svf, gear_ratio, half, top)
    n = f["tau_sea"].size
    if n < 4 * FOLDS * top:
        raise ValueError(f"{n} filtered samples are too few to choose the spring's degree "
                         f"(at least {4 * FOLDS * top})")
    rms_cv, se, chosen = _choose(f, top, max_degree, degree)
    g_ci = 0.0
    if refine_gear_ratio and chosen > 1:
        gear_ratio = _refined_ratio(stretches, svf, f["tau_sea"], gear_ratio, half, chosen)
        f = _filtered(stretches, svf, gear_ratio, half, top)
        # the held-out errors again at that ratio; the degree stays the one it was found for
        rms_cv, se, chosen = _choose(f, top, max_degree, chosen)
    y = f["tau_sea"]
    columns = {f"d{k}": f[f"d{k}"] for k in range(1, chosen + 1)}
    coef, cov, residual, _ = linear_fit(y, columns)
    c = np.array([coef[f"d{k}"] for k in range(1, chosen + 1)])
    if refine_gear_ratio and chosen > 1:
        # The relation linearised at the optimum: d f / d G_r = -f'(D) D'(d) theta_m / G_r^2.
        slope = np.polynomial.polynomial.polyder(np.concatenate([[0.0], c]))

        def extra(deflection):
            def column(s):
                d = s["theta_m"] / gear_ratio - s["theta_l"]
                moving = np.abs(d) > half
                return -np.polynomial.polynomial.polyval(deflection(s), slope) * moving \
                    * s["theta_m"] / gear_ratio ** 2
            return {"dg": (column, 0)}
        dg = _filtered(stretches, svf, gear_ratio, half, 0, extra, torque=False)["dg"]
        _, cov_g, _, _ = linear_fit(residual, {**columns, "dg": dg})
        cov = cov_g[:chosen, :chosen]
        g_ci = float(Z95 * math.sqrt(cov_g[chosen, chosen]))
    d_all = np.concatenate([dead_zone(s["theta_m"] / gear_ratio - s["theta_l"], half)
                            for s in stretches])
    lo, hi = float(np.min(d_all)), float(np.max(d_all))
    steps = np.concatenate([np.diff(dead_zone(s["theta_m"] / gear_ratio - s["theta_l"], half))
                            for s in stretches])
    noise = 1.4826 * float(np.median(np.abs(steps - np.median(steps)))) / math.sqrt(2.0)
    if noise == 0.0:  # a quantised deflection at rest half the time: its steps' spread
        noise = float(np.std(steps)) / math.sqrt(2.0)
    grid = np.linspace(lo, hi, 101)
    g = np.column_stack([grid ** k for k in range(1, chosen + 1)])
    var = np.einsum("ij,jk,ik->i", g, cov, g)
    band = float(Z95 * np.sqrt(np.max(var))) if np.all(np.isfinite(var)) else math.inf
    rms = float(np.sqrt(np.mean(residual ** 2)))
    var_y = float(np.var(y))
    return SpringFit(degree=chosen, k_eq=float(c[0]), terms=tuple(float(v) for v in c[1:]),
                     k_eq_ci95=float(Z95 * math.sqrt(cov[0, 0])), range_rad=(lo, hi),
                     band=band, heldout_rms=tuple(float(v) for v in rms_cv),
                     heldout_se=tuple(float(v) for v in se), rms=rms,
                     r2=1.0 - rms ** 2 / var_y if var_y > 0 else math.nan, noise_rad=noise,
                     gear_ratio=float(gear_ratio), gear_ratio_ci95=g_ci)
