"""
Least-squares identification of the monitor's model parameters from healthy data.

Each constraint's model is linear in its parameters (or in a reparametrisation of them):

* torsional spring, eq. (3): ``tau_sea = c1 theta_m - K_eq theta_l`` with ``c1 = K_eq / G_r``;
* joint dynamics, eqs. (4)-(8): ``tau_sea = (K_T G_r) i_m - J theta_g'' - B theta_g'`` with the
  gearbox output angle ``theta_g = theta_l + tau_sea / K_SEA`` (``K_SEA`` and ``G_r`` given);
* electrical motor, eq. (10): ``v_m = R i_m + L i_m' + K_e theta_m'``.

Derivatives are not taken from the noisy signals directly. Every term of a relation passes
through the same 4th-order Butterworth low-pass ``F`` (``sF`` and ``s²F`` where a derivative is
needed; the *state-variable filter* method), which leaves a linear relation intact and
removes the noise above the identification band. Each stretch of finite, gap-free samples is
filtered on its own, and its first settling time is dropped unless it starts at rest.

The confidence interval of each coefficient is from the Newey-West (Bartlett kernel)
heteroscedasticity- and autocorrelation-consistent covariance, because the filtered fit
residual is strongly correlated from sample to sample; derived parameters (``G_r``, ``K_T``)
get theirs by the delta method (``K_T``'s takes ``G_r`` as exact: its interval is some
1e-5 relative). The intervals measure what the noise leaves uncertain; they
do not cover a model that is wrong (Coulomb friction, say), which shows in the fit residual.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
from scipy import signal

from ..core.constraints import JointDynamics, dead_zone, spring_torque
from ..core.filters import SosFilter, settling_time_s, tustin_sos
from ..core.params import JointParams
from ..core.spec import params_of
from ..io.recording import BLOCK_SAMPLES
from .block_fit import fit_blocks
from .moments import Moments
from .stretches import as_stretch

__all__ = ["BACKLASH", "Carried", "Estimate", "FRICTION", "IdentificationError",
           "RELATION_PARAMETERS", "RIPPLE", "RelationFit", "SIGNED", "StateVariableFilter",
           "UNITS", "Z95", "filtered_blocks", "filtered_size", "filtered_terms", "fit_relation",
           "fit_terms", "identify_dynamics", "identify_electrical", "identify_ripple",
           "identify_torsional", "linear_fit", "settled", "starts_at_rest"]

Z95 = 1.959963984540054
"""Two-sided 95 % quantile of the standard normal distribution."""

RELATION_PARAMETERS = {
    "torsional_spring": ("k_eq", "gear_ratio"),
    "joint_dynamics": ("inertia", "damping", "k_t"),
    "electrical_motor": ("resistance", "inductance", "k_e"),
}
"""The parameters each constraint's relation identifies."""

FRICTION = "coulomb_friction"
"""The joint-dynamics parameter identified only when friction is asked for."""
BACKLASH = "backlash_rad"
"""The spring parameter identified only when backlash is asked for."""
RIPPLE = ("ripple_sin", "ripple_cos")
"""The joint-dynamics parameters identified when the ripple's harmonic is given."""

_JOINT = {p.attribute: p for p in params_of(JointParams)}
UNITS = MappingProxyType({k: _JOINT[k].unit for k in (
    *(k for ps in RELATION_PARAMETERS.values() for k in ps), FRICTION, BACKLASH, *RIPPLE)})
"""Unit of each identifiable joint parameter, from its definition."""
SIGNED = RIPPLE
"""Identifiable parameters of either sign: judged against the ripple's amplitude."""
ALLOWED_ZERO = tuple(k for k in UNITS if k not in SIGNED and _JOINT[k].low_inclusive)
"""Identifiable parameters that may be 0 (``>= 0``); the others (but :data:`SIGNED`) > 0."""


class IdentificationError(ValueError):
    """The data cannot identify what was asked; the message says what and why."""


@dataclass(frozen=True)
class Estimate:
    """
    One identified (or fixed) parameter.

    Attributes
    ----------
    name : str
        Joint parameter key (``k_eq``, ``gear_ratio``, ...).
    value : float
        Estimate, or the given value when ``fixed``.
    ci95 : float
        Half-width of the 95 % confidence interval, same unit; 0 when fixed.
    fixed : bool
        Taken as given instead of estimated.
    kept : str
        Why a fixed value was kept from the given parameters although it was asked for: the
        estimate and interval the data gave (empty when fixed on request).

    """

    name: str
    value: float
    ci95: float = 0.0
    fixed: bool = False
    kept: str = ""

    @property
    def relative_ci(self) -> float:
        """``ci95 / |value|``; inf for a zero estimate."""
        return self.ci95 / abs(self.value) if self.value else math.inf


@dataclass(frozen=True)
class RelationFit:
    """
    Identification of one relation.

    Attributes
    ----------
    estimates : dict
        Parameter name -> :class:`Estimate`.
    rms : float
        RMS of the filtered fit residual, in the relation's unit (N·m or V).
    r2 : float
        Fraction of the filtered left-hand side's variance the fit explains.
    samples : int
        Samples used.
    lag : int
        Newey-West truncation lag [samples].
    spring : SpringFit or None
        The torsional relation's characteristic and how its degree was chosen
        (:mod:`.spring_fit`); None where none was fitted.

    """

    estimates: dict
    rms: float
    r2: float
    samples: int
    lag: int
    spring: object = None


class StateVariableFilter:
    """
    ``F``, ``sF`` and ``s²F`` for a 4th-order Butterworth ``F`` at ``cutoff_hz``.

    Parameters
    ----------
    cutoff_hz : float
        Identification band [Hz], below ``fs / 2``.
    fs : float
        Sample rate [Hz].

    """

    ORDER = 4  # leaves s²F strictly proper, so noise above the band still rolls off

    def __init__(self, cutoff_hz: float, fs: float):
        b, a = signal.butter(self.ORDER, 2.0 * math.pi * cutoff_hz, analog=True)
        self._sos = [tustin_sos(np.concatenate([b, np.zeros(k)])[-a.size:], a, fs)
                     for k in range(3)]
        self.settle_samples = int(math.ceil(settling_time_s(self._sos[0], fs) * fs))

    def __call__(self, x: np.ndarray, derivative: int = 0) -> np.ndarray:
        """``s^derivative F`` applied to ``x`` (shape (n,)), started in steady state."""
        return self.filter(derivative).process(x)

    def filter(self, derivative: int = 0) -> SosFilter:
        """Return a fresh ``s^derivative F``, to run over a stretch block by block."""
        return SosFilter(self._sos[derivative])


class Carried:
    """
    A term whose value at a sample depends on the stretch's samples before it.

    ``start()`` returns a fresh function of a block's signals, called on each block of one
    stretch in order (a filter's state, say, carried from block to block).
    """

    def __init__(self, start):
        self.start = start


def linear_fit(y: np.ndarray, columns: dict) -> tuple:
    """
    Least squares ``y ~ sum_k c_k columns[k]`` with Newey-West covariance.

    :func:`~.block_fit.fit_blocks` over the rows in blocks of
    :data:`~sea_diagnostics.io.recording.BLOCK_SAMPLES`.

    Parameters
    ----------
    y : ndarray, shape (n,)
        Left-hand side to fit (the regressand).
    columns : dict
        Name -> regressor, shape (n,).

    Returns
    -------
    coef : dict
        Name -> coefficient.
    cov : ndarray, shape (p, p)
        Covariance of the coefficients, in the order of ``columns``.
    residual : ndarray, shape (n,)
    lag : int

    """
    names = list(columns)
    a = np.column_stack([columns[k] for k in names]) if names else np.empty((y.size, 0))

    def blocks():
        return ((a[k:k + BLOCK_SAMPLES], y[k:k + BLOCK_SAMPLES])
                for k in range(0, y.size, BLOCK_SAMPLES))
    coef, cov, _, _, lag = fit_blocks(blocks, len(names))
    return dict(zip(names, coef)), cov, y - a @ coef, lag


def filtered_blocks(stretches, svf: StateVariableFilter, terms: dict, skips=None):
    """
    Apply the state-variable filter to each stretch, block by block.

    Parameters
    ----------
    stretches : list of Stretch or dict
        Finite, gap-free stretches (:func:`~.stretches.as_stretch`).
    svf : StateVariableFilter
        The filter applied, carried from block to block within a stretch; its first
        ``settle_samples`` outputs of each stretch are dropped, unless the stretch starts at
        rest (:func:`starts_at_rest`).
    terms : dict
        Term name -> (function of a block's signals giving the term, derivative order); the
        function may be a :class:`Carried`.
    skips : list of int, optional
        The outputs dropped at each stretch's start, as :func:`settled` gives them (which
        reads each stretch once more): given, for a caller that filters them many times.

    Yields
    ------
    dict
        Term name -> filtered samples of one block (none empty), in order.

    """
    stretches = [as_stretch(s) for s in stretches]
    for s, skip in zip(stretches, settled(stretches, svf, terms) if skips is None else skips):
        filters = {k: svf.filter(order) for k, (_, order) in terms.items()}
        makers = {k: _fresh(make) for k, (make, _) in terms.items()}
        for b in s.blocks():
            out = {k: filters[k].process(makers[k](b)) for k in terms}
            n = next(iter(b.values())).size
            cut = min(skip, n)
            skip -= cut
            if cut < n:
                yield {k: v[cut:] for k, v in out.items()}


def filtered_terms(stretches, svf: StateVariableFilter, terms: dict) -> dict:
    """Return :func:`filtered_blocks` end to end: term name -> filtered samples, shape (n,)."""
    out = {k: [] for k in terms}
    for block in filtered_blocks(stretches, svf, terms):
        for k, v in block.items():
            out[k].append(v)
    return {k: np.concatenate(v) if v else np.empty(0) for k, v in out.items()}


def settled(stretches, svf: StateVariableFilter, terms: dict) -> list:
    """Return the filtered outputs dropped at each stretch's start (:func:`starts_at_rest`)."""
    return [0 if starts_at_rest(s, svf, terms) else svf.settle_samples for s in stretches]


def filtered_size(stretches, svf: StateVariableFilter, terms: dict) -> int:
    """Return the samples :func:`filtered_blocks` gives, without filtering."""
    stretches = [as_stretch(s) for s in stretches]
    return sum(max(0, s.size - skip)
               for s, skip in zip(stretches, settled(stretches, svf, terms)))


def starts_at_rest(stretch, svf: StateVariableFilter, terms: dict) -> bool:
    """
    Whether every differentiated signal of ``stretch`` is still over its first samples.

    The filters start in steady state, as if each signal had been constant before the
    stretch: exact for a joint at rest, a transient for one in motion, which the caller then
    drops. At rest means: over the first tenth of the filter's settling time, each signal
    that ``terms`` differentiates moves by less than 1e-3 of its range over the stretch. A
    log that starts with the joint at rest thus keeps its first acceleration, which may be
    shorter than the settling time.
    """
    stretch = as_stretch(stretch)
    probe = max(2, svf.settle_samples // 10)
    differentiated = [make for make, order in terms.values() if order]
    if not differentiated:
        return True
    if stretch.size <= probe:
        return False
    low = np.full(len(differentiated), np.inf)
    high = -low
    makers = [_fresh(make) for make in differentiated]
    for b in stretch.blocks():
        for j, make in enumerate(makers):
            x = make(b)
            low[j], high[j] = min(low[j], float(np.min(x))), max(high[j], float(np.max(x)))
    head = stretch.part.load(stretch.start, stretch.start + probe).signals
    for j, make in enumerate(differentiated):
        span = high[j] - low[j]
        if span > 0.0 and np.ptp(_fresh(make)(head)) > 1e-3 * span:
            return False
    return True


def _fresh(make):
    return make.start() if isinstance(make, Carried) else make


def _derived(name, coef_names, coef, cov, func):
    """Estimate ``func(coef)`` with a delta-method interval; ``func`` takes a dict."""
    values = np.array([coef[k] for k in coef_names])
    value = func(dict(zip(coef_names, values)))
    grad = np.empty(values.size)
    for k in range(values.size):
        h = 1e-6 * max(abs(values[k]), 1e-12)
        v = values.copy()
        v[k] += h
        grad[k] = (func(dict(zip(coef_names, v))) - value) / h
    var = float(grad @ cov @ grad)
    return Estimate(name, float(value), Z95 * math.sqrt(var) if math.isfinite(var) else math.inf)


def fit_terms(blocks, names, params: dict) -> RelationFit:
    """
    Fit a relation given block by block, and map its coefficients to parameters.

    Parameters
    ----------
    blocks : callable
        ``blocks()`` returns a fresh iterator over ``(columns, y, lhs)`` per block:
        ``columns`` a dict name -> regressor, ``y`` the left-hand side to fit (fixed terms
        moved into it), ``lhs`` the relation's filtered left-hand side before that (R² is
        relative to it); each shape (k,). Called three times (:func:`~.block_fit.fit_blocks`),
        once with no ``names``.
    names : sequence of str
        The columns fitted, in order; empty fits nothing.
    params : dict
        Parameter name -> function of the coefficient dict giving its value.

    """
    names = list(names)
    lhs = Moments()
    first = [True]

    def rows():
        # The first pass also takes the left-hand side's variance, for R².
        seen, first[0] = first[0], False
        for columns, y, left in blocks():
            if seen:
                lhs.add(left)
            a = np.column_stack([columns[k] for k in names]) if names \
                else np.empty((y.size, 0))
            yield a, y

    if not names:
        rss, n = 0.0, 0
        for _, y in rows():
            rss, n = rss + float(np.dot(y, y)), n + y.size
        coef, cov, lag = {}, None, 0
    else:
        c, cov, rss, n, lag = fit_blocks(rows, len(names))
        coef = dict(zip(names, c))
    rms = math.sqrt(rss / n) if n else math.nan
    var = lhs.var
    r2 = (1.0 - rms ** 2 / var) if var > 0 else math.nan
    estimates = {p: _derived(p, names, coef, cov, f) for p, f in params.items()} if names \
        else {}
    return RelationFit(estimates, rms, r2, n, lag)


def fit_relation(y: np.ndarray, columns: dict, params: dict, lhs=None) -> RelationFit:
    """
    Fit ``y`` on ``columns`` and map coefficients to parameters (:func:`fit_terms`, arrays).

    Parameters
    ----------
    y, columns
        As for :func:`linear_fit`; an empty ``columns`` fits nothing.
    params : dict
        Parameter name -> function of the coefficient dict giving its value.
    lhs : ndarray, optional
        The relation's filtered left-hand side before fixed terms were moved into ``y``; R²
        is relative to it. Default ``y``.

    """
    lhs = y if lhs is None else lhs

    def blocks():
        for k in range(0, y.size, BLOCK_SAMPLES):
            sl = slice(k, k + BLOCK_SAMPLES)
            yield {c: v[sl] for c, v in columns.items()}, y[sl], lhs[sl]
    return fit_terms(blocks, list(columns), params)


def _designs(stretches, svf, terms: dict, design):
    """
    Return ``blocks()``: ``design(f)`` of each block ``f`` of filtered ``terms``, afresh.

    Whether each stretch starts at rest is judged once, for every pass of the fit.
    """
    stretches = [as_stretch(s) for s in stretches]
    skips = settled(stretches, svf, terms)

    def blocks():
        return (design(f) for f in filtered_blocks(stretches, svf, terms, skips))
    return blocks


def _relation(stretches, svf, terms: dict, design, names, params: dict) -> RelationFit:
    """
    Fit the relation ``design`` makes of each block of filtered ``terms`` (:func:`fit_terms`).

    ``design(f)`` takes a dict term -> filtered block and returns ``(columns, y, lhs)``.
    """
    return fit_terms(_designs(stretches, svf, terms, design), names, params)


def identify_torsional(stretches, svf, fixed: dict, gear_ratio: float,
                       backlash: bool = False, terms=()) -> RelationFit:
    """
    Fit eq. (3) as ``tau_sea = c1 theta_m - K_eq theta_l - d sign(theta_m / G_r - theta_l)``.

    ``c1 = K_eq / G_r``; ``d = K_eq b / 2`` is the gear train's play (``backlash_rad`` b)
    outside its dead zone, fitted only with ``backlash``. ``fixed`` may hold k_eq,
    gear_ratio and backlash_rad; a fixed play ``b`` is taken out of the motor angle first
    (``theta_m - G_r b / 2 sign``, with ``gear_ratio`` [-], the given G_r, for the sign and
    for that correction), as the monitor takes it out of the deflection. With ``k_eq`` and
    ``gear_ratio`` both fixed, ``terms`` are the given characteristic's ``c_2 ... c_n``
    (:func:`~..core.constraints.spring_torque`), which the fixed part then holds.
    """
    def sign(s):
        return np.sign(s["theta_m"] / gear_ratio - s["theta_l"])

    play = 0.0 if backlash else fixed.get(BACKLASH, 0.0)
    signals = {"tau_sea": (lambda s: s["tau_sea"], 0), "theta_l": (lambda s: s["theta_l"], 0),
               "theta_m": (lambda s: s["theta_m"] - 0.5 * play * gear_ratio * sign(s), 0)}
    if backlash:
        signals["sign"] = (sign, 0)
    curve = terms and "k_eq" in fixed and "gear_ratio" in fixed
    if curve:
        def given(s):
            d = dead_zone(s["theta_m"] / fixed["gear_ratio"] - s["theta_l"], 0.5 * play)
            return spring_torque(d, fixed["k_eq"], terms)
        signals["given"] = (given, 0)
    if curve or ("k_eq" in fixed and "gear_ratio" in fixed):
        names, params = [], {}
    elif "gear_ratio" in fixed:
        names, params = ["k_eq"], {"k_eq": lambda c: c["k_eq"]}
    elif "k_eq" in fixed:
        names, params = ["c1"], {"gear_ratio": lambda c: fixed["k_eq"] / c["c1"]}
    else:
        names = ["c1", "k_eq"]
        params = {"k_eq": lambda c: c["k_eq"], "gear_ratio": lambda c: c["k_eq"] / c["c1"]}
    if backlash:
        params[BACKLASH] = (lambda c: 2.0 * c["d"] / c["k_eq"]) if "k_eq" in names \
            else (lambda c: 2.0 * c["d"] / fixed["k_eq"])
        names = names + ["d"]

    def design(f):
        y, th_m, th_l = f["tau_sea"], f["theta_m"], f["theta_l"]
        if curve:
            y_fit, columns = y - f["given"], {}
        elif "k_eq" in fixed and "gear_ratio" in fixed:
            y_fit, columns = y - fixed["k_eq"] * (th_m / fixed["gear_ratio"] - th_l), {}
        elif "gear_ratio" in fixed:
            y_fit, columns = y, {"k_eq": th_m / fixed["gear_ratio"] - th_l}
        elif "k_eq" in fixed:
            y_fit, columns = y + fixed["k_eq"] * th_l, {"c1": th_m}
        else:
            y_fit, columns = y, {"c1": th_m, "k_eq": -th_l}
        if backlash:
            columns["d"] = -f["sign"]
        return columns, y_fit, y
    fit = _relation(stretches, svf, signals, design, names, params)
    kept = RELATION_PARAMETERS["torsional_spring"]
    if backlash or BACKLASH in fixed:
        kept = kept + (BACKLASH,)
    return _with_fixed(fit, fixed, kept)


def _moved(columns: dict, y, fixed: dict, scale: dict) -> tuple:
    """Move the fixed parameters' terms of a relation linear in them into ``y``."""
    for p in list(columns):
        if p in fixed:
            y = y - fixed[p] * scale.get(p, 1.0) * columns.pop(p)
    return columns, y


def _linear_relation(blocks, names, fixed: dict, scale: dict, kept) -> RelationFit:
    """
    Fit a relation linear in its parameters: ``y = sum_p (p * scale_p) columns[p]``.

    ``blocks()`` yields ``(columns, y)`` per block, every parameter of ``names`` a column
    (in that order); the estimates are those of ``kept``, the fixed ones as given.
    """
    free = [p for p in names if p not in fixed]

    def fitted():
        for columns, y in blocks():
            yield (*_moved(dict(columns), y, fixed, scale), y)
    fit = fit_terms(fitted, free, {p: (lambda c, p=p: c[p] / scale.get(p, 1.0))
                                   for p in free})
    return _with_fixed(fit, fixed, kept)


def _filtered_relation(stretches, svf, terms, design, names, fixed, scale, kept):
    return _linear_relation(_designs(stretches, svf, terms, design), names, fixed, scale,
                            kept)


def identify_dynamics(stretches, svf, fixed: dict, gear_ratio: float, k_sea: float,
                      friction=None) -> RelationFit:
    """
    Fit eqs. (4)-(8) as ``tau_sea = (K_T G_r) i_m - J theta_g'' - B theta_g'``.

    Parameters
    ----------
    stretches, svf, fixed
        As for :func:`identify_torsional`.
    gear_ratio : float
        G_r, to give K_T from the coefficient of ``i_m``.
    k_sea : float
        K_SEA [N·m/rad], for the gearbox output angle ``theta_g = theta_l + tau_sea / K_SEA``.
    friction : tuple (velocity filter, w_c) or None
        When given, the relation gains ``- F_c tanh(w_g / w_c)``, with ``w_g`` the gearbox
        output velocity from the velocity filter (the monitor's differentiator, a
        :class:`~sea_diagnostics.core.filters.SosFilter` description) and ``w_c`` [rad/s],
        and ``coulomb_friction`` (F_c) is identified too.

    """
    def theta_g(s):
        return s["theta_l"] + s["tau_sea"] / k_sea
    terms = {"tau_sea": (lambda s: s["tau_sea"], 0), "i_m": (lambda s: s["i_m"], 0),
             "d1": (theta_g, 1), "d2": (theta_g, 2)}
    names = RELATION_PARAMETERS["joint_dynamics"]
    if friction is not None:
        velocity_sos, w_c = friction

        def start():
            velocity = SosFilter(velocity_sos)  # over the stretch, block by block
            return lambda s: np.tanh(velocity.process(theta_g(s)) / w_c)
        terms["sign"] = (Carried(start), 0)
        names = names + (FRICTION,)

    def design(f):
        columns = {"k_t": f["i_m"], "inertia": -f["d2"], "damping": -f["d1"]}
        if friction is not None:
            columns[FRICTION] = -f["sign"]
        return columns, f["tau_sea"]
    order = ("k_t", "inertia", "damping") + names[3:]  # the columns' order
    return _filtered_relation(stretches, svf, terms, design, order, fixed,
                              {"k_t": gear_ratio}, names)


def identify_ripple(stretches, joint: JointParams, settings, fixed: dict) -> RelationFit:
    """
    Fit the torque ripple ``a sin(n theta_m) + c cos(n theta_m)`` to the dynamics residual.

    The ripple is periodic in the motor angle, so in motion it lies far above the
    identification band, and it matters where the joint's resonance amplifies it. It is
    therefore fitted to what it leaves in the monitor's own residual, over the full band:
    ``r2`` is linear in ``(a, c)``, ``r2(a, c) = r2(0, 0) - a P{sin} - c P{cos}``, so the
    columns are the residual's change for ``a = 1`` and for ``c = 1``, computed by the
    monitor's generator itself (:class:`~sea_diagnostics.core.constraints.JointDynamics`, with
    ``joint``'s other parameters), over each stretch block by block. Each stretch drops the
    generator's settling time.

    Parameters
    ----------
    stretches : list of Stretch or dict
        Finite, gap-free stretches of ``theta_m``, ``theta_l``, ``tau_sea``, ``i_m``.
    joint : JointParams
        The identified joint, with ``ripple_cycles_per_rev`` n > 0.
    settings : MonitorSettings
        The filters' rate and the differentiator.
    fixed : dict
        ``ripple_sin`` or ``ripple_cos`` to keep at a given value instead of fitting.

    Returns
    -------
    RelationFit
        ``ripple_sin`` (a) and ``ripple_cos`` (c) [N·m]; ``rms`` and ``r2`` of the residual
        that remains, relative to the residual without ripple.

    """
    def model(a, c):
        return JointDynamics(dataclasses.replace(joint, ripple_sin=a, ripple_cos=c), settings)

    def blocks():
        for s in map(as_stretch, stretches):
            models = [model(0.0, 0.0), model(1.0, 0.0), model(0.0, 1.0)]
            skip = int(math.ceil(models[0].settling_time_s * settings.sample_rate_hz))
            for b in s.blocks():
                base, with_a, with_c = (m.residual(b) for m in models)
                n = base.size
                cut = min(skip, n)
                skip -= cut
                if cut < n:
                    yield {"ripple_sin": (base - with_a)[cut:],
                           "ripple_cos": (base - with_c)[cut:]}, base[cut:]
    return _linear_relation(blocks, RIPPLE, fixed, {}, RIPPLE)


def identify_electrical(stretches, svf, fixed: dict, measured_velocity: bool) -> RelationFit:
    """Eq. (10) as ``v_m = R i_m + L i_m' + K_e theta_m'``."""
    velocity = (lambda s: s["dtheta_m"], 0) if measured_velocity else (lambda s: s["theta_m"], 1)
    terms = {"v_m": (lambda s: s["v_m"], 0), "i": (lambda s: s["i_m"], 0),
             "di": (lambda s: s["i_m"], 1), "w": velocity}

    def design(f):
        return {"resistance": f["i"], "inductance": f["di"], "k_e": f["w"]}, f["v_m"]
    names = RELATION_PARAMETERS["electrical_motor"]
    return _filtered_relation(stretches, svf, terms, design, names, fixed, {}, names)


def _with_fixed(fit: RelationFit, fixed: dict, names) -> RelationFit:
    estimates = {p: fit.estimates[p] if p in fit.estimates else Estimate(p, fixed[p], fixed=True)
                 for p in names}
    return RelationFit(estimates, fit.rms, fit.r2, fit.samples, fit.lag)
