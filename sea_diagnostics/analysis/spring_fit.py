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
from .block_fit import RowQR, fit_blocks
from .identify import Z95, filtered_blocks, filtered_size
from .moments import Moments, select
from .stretches import as_stretch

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


def _terms(gear_ratio: float, half: float, degree: int, extra=None) -> dict:
    """Return the torque's and the deflection's powers' terms (and ``extra``'s)."""
    def deflection(s):
        return dead_zone(s["theta_m"] / gear_ratio - s["theta_l"], half)
    terms = {"tau_sea": (lambda s: s["tau_sea"], 0)}
    for k in range(1, degree + 1):
        terms[f"d{k}"] = (lambda s, k=k: deflection(s) ** k, 0)
    terms.update(extra(deflection) if extra else {})
    return terms


def _lstsq(qr: RowQR) -> np.ndarray:
    """Return the least-squares coefficients of the rows ``qr`` took (columns scaled)."""
    coef_s, scale, _, _ = qr.solve()
    return coef_s / scale


def _folds(stretches, svf, terms: dict, n: int, top: int) -> tuple:
    """
    Each fold's factor of ``[d1 ... d_top tau]``, and the torque's moments.

    The ``n`` filtered samples are cut into ``2 FOLDS`` contiguous blocks; fold ``k`` holds
    blocks ``k`` and ``k + FOLDS``, apart in time.
    """
    qrs = [RowQR(top) for _ in range(FOLDS)]
    torque = Moments()
    offset = 0
    for f in filtered_blocks(stretches, svf, terms):
        y = f["tau_sea"]
        a = _design(f, top)
        torque.add(y)
        block = np.minimum((offset + np.arange(y.size)) * (2 * FOLDS) // n, 2 * FOLDS - 1)
        edges = np.flatnonzero(np.diff(block)) + 1
        for lo, hi in zip(np.concatenate([[0], edges]), np.concatenate([edges, [y.size]])):
            qrs[int(block[lo]) % FOLDS].add(a[lo:hi], y[lo:hi])
        offset += y.size
    return qrs, torque


def _choose(qrs, top: int, max_degree: int, degree) -> tuple:
    """Held-out RMS and its standard error per degree, and the degree chosen (or given)."""
    errors = np.empty((top, FOLDS))
    for deg in range(1, top + 1):
        columns = list(range(deg))
        for k in range(FOLDS):
            train = RowQR(top)
            for j in range(FOLDS):
                if j != k:
                    train.merge(qrs[j])
            coef = _lstsq(train.subset(columns))
            out = qrs[k].subset(columns)
            errors[deg - 1, k] = np.sqrt(out.rss_of(coef) / out.n)
    rms_cv = np.sqrt(np.mean(errors ** 2, axis=1))
    se = errors.std(axis=1, ddof=1) / math.sqrt(FOLDS)
    if degree is None:
        best = int(np.argmin(rms_cv[:max_degree]))
        degree = 1 + int(np.flatnonzero(rms_cv[:max_degree] <= rms_cv[best] + se[best])[0])
    return rms_cv, se, degree


def _refined_ratio(stretches, svf, gear_ratio: float, half: float, degree: int) -> float:
    """``G_r`` that minimises the fit's RMS with a characteristic of ``degree``."""
    def rss(g):
        qr = RowQR(degree)
        for f in filtered_blocks(stretches, svf, _terms(g, half, degree)):
            qr.add(_design(f, degree), f["tau_sea"])
        return qr.solve()[3]
    res = minimize_scalar(rss, bounds=(0.99 * gear_ratio, 1.01 * gear_ratio),
                          method="bounded", options={"xatol": 1e-7 * gear_ratio})
    return float(res.x)


def _deflections(stretches, gear_ratio: float, half: float):
    """Return a function giving the deflection past the play per block, and its steps."""
    def blocks(steps: bool):
        for s in map(as_stretch, stretches):
            last = math.nan
            for b in s.blocks():
                d = dead_zone(b["theta_m"] / gear_ratio - b["theta_l"], half)
                if steps:
                    yield np.diff(d) if math.isnan(last) else np.diff(d, prepend=last)
                else:
                    yield d
                last = float(d[-1]) if d.size else last
    return blocks


def _median(blocks) -> float:
    """Return the median of the values ``blocks()`` gives (:func:`~.moments.select`)."""
    n = sum(x.size for x in blocks())
    if not n:
        return math.nan
    if n % 2:
        return select(blocks, n // 2)
    return 0.5 * (select(blocks, n // 2 - 1) + select(blocks, n // 2))


def _noise(stretches, gear_ratio: float, half: float) -> float:
    """Return the deflection's noise SD: the MAD of its steps over sqrt 2 (or their SD)."""
    steps = _deflections(stretches, gear_ratio, half)

    def step_blocks():
        return steps(True)
    centre = _median(step_blocks)
    mad = _median(lambda: (np.abs(x - centre) for x in step_blocks()))
    noise = 1.4826 * mad / math.sqrt(2.0)
    if noise == 0.0:  # a quantised deflection at rest half the time: its steps' spread
        spread = Moments()
        for x in step_blocks():
            spread.add(x)
        noise = spread.std / math.sqrt(2.0)
    return float(noise)


def fit_spring(stretches, svf, gear_ratio: float, backlash_rad: float = 0.0,
               max_degree: int = MAX_DEGREE, degree: int | None = None,
               refine_gear_ratio: bool = False) -> SpringFit:
    """
    Identify the characteristic from healthy stretches, block by block.

    Parameters
    ----------
    stretches : list of Stretch or dict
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

    Notes
    -----
    The folds' errors come from each fold's triangular factor of the powers and the torque
    (:class:`~.block_fit.RowQR`), every degree from the factor's leading columns; the
    deflection noise's median absolute deviation is exact (:func:`~.moments.select`).

    """
    if not 1 <= max_degree <= MAX_DEGREE:
        raise ValueError(f"the spring's degree must be from 1 to {MAX_DEGREE}, got "
                         f"{max_degree}")
    if degree is not None and not 1 <= degree <= MAX_DEGREE:
        raise ValueError(f"the spring's degree must be from 1 to {MAX_DEGREE}, got {degree}")
    stretches = [as_stretch(s) for s in stretches]
    top = max(max_degree, degree or 1)
    half = 0.5 * backlash_rad
    terms = _terms(gear_ratio, half, top)
    n = filtered_size(stretches, svf, terms)
    if n < 4 * FOLDS * top:
        raise ValueError(f"{n} filtered samples are too few to choose the spring's degree "
                         f"(at least {4 * FOLDS * top})")
    qrs, torque = _folds(stretches, svf, terms, n, top)
    rms_cv, se, chosen = _choose(qrs, top, max_degree, degree)
    g_ci = 0.0
    if refine_gear_ratio and chosen > 1:
        gear_ratio = _refined_ratio(stretches, svf, gear_ratio, half, chosen)
        # the held-out errors again at that ratio; the degree stays the one it was found for
        qrs, torque = _folds(stretches, svf, _terms(gear_ratio, half, top), n, top)
        rms_cv, se, chosen = _choose(qrs, top, max_degree, chosen)

    def rows():
        for f in filtered_blocks(stretches, svf, _terms(gear_ratio, half, chosen)):
            yield _design(f, chosen), f["tau_sea"]
    c, cov, rss, n_fit, _ = fit_blocks(rows, chosen)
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

        def with_dg():
            for f in filtered_blocks(stretches, svf, _terms(gear_ratio, half, chosen, extra)):
                a = _design(f, chosen)
                yield np.column_stack([a, f["dg"]]), f["tau_sea"] - a @ c
        _, cov_g, _, _, _ = fit_blocks(with_dg, chosen + 1)
        cov = cov_g[:chosen, :chosen]
        g_ci = float(Z95 * math.sqrt(cov_g[chosen, chosen]))
    deflections = _deflections(stretches, gear_ratio, half)
    lo, hi = math.inf, -math.inf
    for d in deflections(False):
        if d.size:
            lo, hi = min(lo, float(np.min(d))), max(hi, float(np.max(d)))
    noise = _noise(stretches, gear_ratio, half)
    grid = np.linspace(lo, hi, 101)
    g = np.column_stack([grid ** k for k in range(1, chosen + 1)])
    var = np.einsum("ij,jk,ik->i", g, cov, g)
    band = float(Z95 * np.sqrt(np.max(var))) if np.all(np.isfinite(var)) else math.inf
    rms = math.sqrt(rss / n_fit)
    var_y = torque.var
    return SpringFit(degree=chosen, k_eq=float(c[0]), terms=tuple(float(v) for v in c[1:]),
                     k_eq_ci95=float(Z95 * math.sqrt(cov[0, 0])), range_rad=(lo, hi),
                     band=band, heldout_rms=tuple(float(v) for v in rms_cv),
                     heldout_se=tuple(float(v) for v in se), rms=rms,
                     r2=1.0 - rms ** 2 / var_y if var_y > 0 else math.nan, noise_rad=noise,
                     gear_ratio=float(gear_ratio), gear_ratio_ci95=g_ci)
