"""
``calibrate``: model parameters and thresholds of each joint from healthy recordings.

With several recordings, some identify the model (:mod:`.identify`) and the others are held
out whole (:func:`split_parts`); a single recording is split in time, its end held out. The
monitor's own pipeline, with the identified model, runs over the held-out part, and each
threshold comes from those filtered residuals (:mod:`.thresholds`); what it promises is
reported with the spread over the held-out parts. A model that explains too little of the
data (``min_r2``), or explains the fit part but not the held-out one
(``max_heldout_ratio``), is refused with what to check or record, instead of thresholds that
would trip. Parameters are identified in the order the relations need
them: the torsional spring first (``G_r`` enters the dynamics), then the joint dynamics
(with ``K_SEA`` as given), then the electrical motor.

A parameter counts as identifiable when its estimate is finite and allowed (``> 0``;
``>= 0`` for damping and inductance) and its 95 % confidence interval is within
``max_relative_ci`` of it (of the ripple's amplitude, for its two signed parts). One that
is not is kept from the given parameters, its relation is fitted again with it fixed, and
the table marks it ``kept: not identifiable`` with the estimate the data gave. With
``strict``, nothing is written instead: the error names it and says how to go on (more
varied motion, or ``fixed`` to keep its value on purpose).

Beyond the paper's model, ``friction`` adds a Coulomb term to the joint dynamics,
``backlash`` the gear train's play to the spring, and ``ripple_cycles_per_rev`` a torque
ripple periodic in the motor angle, fitted to the dynamics residual once the rest of that
relation is identified (:func:`~.identify.identify_ripple`). The spring's characteristic
beyond ``K_eq`` is fitted after the linear spring, its degree chosen by held-out error
(:mod:`.spring_fit`, ``spring_degree``).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from ..core.clock import SampleClock
from ..core.detector import Level
from ..core.filters import butter_lowpass_sos, differentiator_sos
from ..core.monitor import JointMonitor
from ..core.params import (CONSTRAINTS, EVALUATIONS, EXCITATION, GAIN_UNITS, PAPER_CONSTRAINTS,
                           RESIDUAL_UNITS, JointParams, MonitorConfig)
from ..core.spec import params_of
from ..core.validation import ParameterError
from ..core.frozen import IMPLIED
from ..core.signals import SENSORS
from ..core.signals import UNITS as SIGNAL_UNITS
from ..io.recording import JointRecord, Recording
from ..io.sample_store import SampleStore, scratch_folder
from .analyze import RESAMPLE_MODES
from .frozen_limits import choose_frozen
from .spill import spill
from .stretches import Stretch, StretchFinder, scan_part
from .spring_fit import MAX_DEGREE, fit_spring
from .sequential_limits import choose_cusum
from .identify import (ALLOWED_ZERO, BACKLASH, FRICTION, RELATION_PARAMETERS, RIPPLE, SIGNED,
                       UNITS, Estimate, IdentificationError, RelationFit, StateVariableFilter,
                       identify_dynamics, identify_electrical, identify_ripple,
                       identify_torsional)
from .moments import Lazy, blocks_of, size_of, window
from .thresholds import (choose_scaled_threshold, choose_threshold, filtered, promise,
                         scaled_process)

__all__ = ["CalibrationOptions", "FIT_HINTS", "JointCalibration", "SPLITS", "calibrate",
           "calibrate_joint", "calibrate_spilled", "calibrated_parameters", "format_calibration",
           "split_parts"]


RIPPLE_FIT = "ripple"
"""The joint dynamics' torque ripple, fitted after the rest of its relation."""

KEYS = MappingProxyType({p.attribute: p.key for p in params_of(JointParams)})
"""Parameter key of each joint parameter attribute (``ripple_sin`` -> ``ripple.sin``)."""

SPLITS = ("auto", "recording", "time")
"""How the data is split between identification and thresholds (:func:`split_parts`)."""


@dataclass(frozen=True)
class CalibrationOptions:
    """
    How to calibrate.

    Attributes
    ----------
    identification_cutoff_hz : float
        Band of the state-variable filter [Hz].
    holdout_fraction : float
        Share of each recording (its end) held out for the thresholds, in (0, 1).
    false_alarms_per_hour : float
        Target false-alarm rate of each constraint [1/h].
    margin : float
        Thresholds stay at least ``1 + margin`` times the held-out peak.
    max_relative_ci : float
        Largest 95 % interval, relative to the estimate, of an identifiable parameter.
    fixed : tuple of str
        Parameters kept from the given parameters instead of identified.
    strict : bool
        Refuse, instead of keeping the given value, when a parameter is not identifiable.
    friction : bool
        Identify a Coulomb friction ``F_c`` in the joint dynamics (also done when the given
        parameters have ``coulomb_friction > 0``).
    backlash : bool
        Identify the gear train's play ``backlash_rad`` in the spring (also done when the
        given parameters have ``backlash_rad > 0``).
    spring_degree : int
        The spring characteristic's degree (:mod:`.spring_fit`): 0 chooses it from 1 to 5 by
        held-out error (written as ``spring.terms`` when above 1); 1 keeps the linear
        ``K_eq``; 2-5 fits that degree.
    ripple_cycles_per_rev : float
        ``n`` > 0: identify a torque ripple ``a sin(n theta_m) + c cos(n theta_m)`` in the
        joint dynamics (written with ``ripple.cycles_per_rev`` n); 0: as the given
        parameters say (identified when theirs is > 0).
    min_fit_s : float
        Least usable healthy data for identification, per joint [s]; 0 (the default): no
        floor, the parameters' intervals decide (``max_relative_ci``; a relation whose every
        parameter is undetermined is refused).
    min_heldout_s : float
        Least usable held-out data for thresholds, per joint [s].
    scaled : bool
        Thresholds that scale with each constraint's excitation (``threshold_gain``), instead
        of fixed ones.
    split : str
        ``auto`` (by recording when there are two or more, else by time), ``recording`` or
        ``time`` (:func:`split_parts`).
    min_r2 : float
        Least share of the variance each relation's fit must explain, in [0, 1).
    max_heldout_ratio : float
        Largest held-out residual RMS over the fit part's, >= 1.
    frozen : bool
        Also choose each sensor's frozen-reading check (:mod:`.frozen_limits`).
    frozen_within_s : float
        The longest the noise-only frozen check may take [s], > 0.
    evaluation : str
        ``lowpass`` (the paper's), ``cusum`` or ``both`` for every enabled constraint
        (``evaluation.<c>``); with a CUSUM, its whitening, scale and threshold are chosen from
        the data (:mod:`.sequential_limits`).
    cusum_order : int
        Largest order of the whitening, >= 0.
    cusum_drift : float
        The CUSUM's drift ``k`` [SDs], > 0.
    resample : str
        ``auto`` (stamps that fit no grid at the monitor's rate are resampled onto it), ``on``
        or ``off`` (:func:`~.analyze.on_grid`).

    """

    identification_cutoff_hz: float = 10.0
    holdout_fraction: float = 0.5
    false_alarms_per_hour: float = 1e-3
    margin: float = 0.5
    max_relative_ci: float = 0.1
    fixed: tuple = ()
    strict: bool = False
    friction: bool = False
    backlash: bool = False
    spring_degree: int = 0
    ripple_cycles_per_rev: float = 0.0
    min_fit_s: float = 0.0
    min_heldout_s: float = 10.0
    scaled: bool = False
    split: str = "auto"
    min_r2: float = 0.9
    max_heldout_ratio: float = 5.0
    frozen: bool = True
    frozen_within_s: float = 0.03
    evaluation: str = "lowpass"
    cusum_order: int = 8
    cusum_drift: float = 0.25
    resample: str = "auto"

    def validate(self, fs: float) -> None:
        """Raise :class:`ParameterError` for an option out of range."""
        if not 0.0 < self.identification_cutoff_hz < fs / 2.0:
            raise ParameterError(f"the identification cutoff must be > 0 and < {fs / 2:g} Hz "
                                 f"(half the sample rate), got {self.identification_cutoff_hz}")
        if not 0.0 < self.holdout_fraction < 1.0:
            raise ParameterError(f"the held-out fraction must be > 0 and < 1, got "
                                 f"{self.holdout_fraction}")
        for name in ("false_alarms_per_hour", "max_relative_ci"):
            if not getattr(self, name) > 0.0:
                raise ParameterError(f"{name} must be > 0, got {getattr(self, name)}")
        if not self.min_fit_s >= 0.0:
            raise ParameterError(f"min_fit_s must be >= 0 s (0: no floor), got "
                                 f"{self.min_fit_s}")
        if not self.min_heldout_s > 0.0:
            raise ParameterError(f"min_heldout_s must be > 0 s, got {self.min_heldout_s}")
        if not (math.isfinite(self.ripple_cycles_per_rev) and self.ripple_cycles_per_rev >= 0.0):
            raise ParameterError(f"the ripple's periods per motor revolution must be >= 0 (0: "
                                 f"none), got {self.ripple_cycles_per_rev}")
        if not (isinstance(self.spring_degree, int) and 0 <= self.spring_degree <= MAX_DEGREE):
            raise ParameterError(f"the spring's degree must be an integer from 1 to "
                                 f"{MAX_DEGREE}, or 0 to choose it by held-out error; got "
                                 f"{self.spring_degree!r}")
        if not self.margin >= 0.0:
            raise ParameterError(f"the margin must be >= 0, got {self.margin}")
        if self.split not in SPLITS:
            raise ParameterError(f"the split must be one of {', '.join(SPLITS)}, got "
                                 f"{self.split!r}")
        if not 0.0 <= self.min_r2 < 1.0:
            raise ParameterError(f"min_r2 must be >= 0 and < 1, got {self.min_r2}")
        if not self.max_heldout_ratio >= 1.0:
            raise ParameterError(f"max_heldout_ratio must be >= 1, got "
                                 f"{self.max_heldout_ratio}")
        if not self.frozen_within_s > 0.0:
            raise ParameterError(f"frozen_within_s must be > 0 s, got {self.frozen_within_s}")
        if self.evaluation not in EVALUATIONS:
            raise ParameterError(f"the evaluation must be one of {', '.join(EVALUATIONS)}, got "
                                 f"{self.evaluation!r}")
        if not (isinstance(self.cusum_order, int) and 0 <= self.cusum_order <= 64):
            raise ParameterError(f"the CUSUM's whitening order must be an integer from 0 to "
                                 f"64, got {self.cusum_order!r}")
        if not (math.isfinite(self.cusum_drift) and self.cusum_drift > 0.0):
            raise ParameterError(f"the CUSUM's drift must be > 0 SD, got {self.cusum_drift}")
        if self.resample not in RESAMPLE_MODES:
            raise ParameterError(f"resample must be one of {', '.join(RESAMPLE_MODES)}, got "
                                 f"{self.resample!r}")
        unknown = [p for p in self.fixed if p not in UNITS]
        if unknown:
            raise ParameterError(f"cannot fix {', '.join(unknown)}; fixable: "
                                 f"{', '.join(UNITS)}")


@dataclass(frozen=True)
class JointCalibration:
    """
    The result for one joint.

    Attributes
    ----------
    prior : JointParams
        The parameters given.
    joint : JointParams
        Identified parameters and new thresholds.
    fits : dict
        Constraint name -> :class:`~.identify.RelationFit`.
    thresholds : dict
        Constraint name -> :class:`~.thresholds.ThresholdChoice`.
    promises : dict
        Constraint name -> ``(pooled, lowest, highest)`` false alarms per hour that the
        written threshold promises (:func:`~.thresholds.promise`).
    heldout_ratio : dict
        Constraint name -> the monitor's residual RMS on the held-out data over that on the
        fit part.
    heldout_h : float
        Held-out time the thresholds come from [h].
    frozen : dict
        Sensor -> :class:`~.frozen_limits.FrozenChoice` (empty when not chosen).
    cusum : dict
        Constraint -> :class:`~.sequential_limits.CusumChoice` (empty when not chosen).
    resampled : tuple of str
        A line for each of the joint's recordings that was resampled onto the grid.

    """

    prior: JointParams
    joint: JointParams
    fits: dict
    thresholds: dict
    promises: dict = dataclasses.field(default_factory=dict)
    heldout_h: float = math.nan
    heldout_ratio: dict = dataclasses.field(default_factory=dict)
    frozen: dict = dataclasses.field(default_factory=dict)
    cusum: dict = dataclasses.field(default_factory=dict)
    resampled: tuple = ()


def _split(part, fraction: float) -> tuple:
    """Return the first ``1 - fraction`` of a part and the rest, as parts."""
    cut = int(round(part.size * (1.0 - fraction)))
    return part.sub(0, cut), part.sub(cut, part.size)


def _as_part(part):
    """Return ``part`` as a part: ``(t, signals)`` becomes a record, the others stay."""
    return JointRecord(*part) if isinstance(part, tuple) else part


def _unidentifiable(fit: RelationFit, options) -> list:
    """Return the estimated parameters of ``fit`` that the data does not identify."""
    bad = []
    for e in fit.estimates.values():
        if e.fixed:
            continue
        if e.name in SIGNED:  # either sign, judged against the amplitude of the pair
            size = math.hypot(*(fit.estimates[p].value for p in RIPPLE))
            ok = math.isfinite(e.value) and e.ci95 <= options.max_relative_ci * size
        else:
            low_ok = e.value >= 0.0 if e.name in ALLOWED_ZERO else e.value > 0.0
            ok = (math.isfinite(e.value) and low_ok
                  and e.relative_ci <= options.max_relative_ci)
        if not ok:
            bad.append(e)
    return bad


def _described(e: Estimate) -> str:
    unit = UNITS[e.name]
    return f"{e.value:.6g} ± {e.ci95:.3g}{' ' + unit if unit else ''} (95 %)"


def _not_identifiable(joint: str, bad, options, sources: str) -> IdentificationError:
    described = "; ".join(f"{joint}.{e.name} = {_described(e)}" for e in bad)
    return IdentificationError(
        f"{sources}: not identifiable from this data: {described}. An identifiable "
        f"parameter needs an allowed value and a 95 % interval within "
        f"{options.max_relative_ci:.0%} of it. Record longer or more varied motion, or "
        f"keep the value from --params with --fix {','.join(e.name for e in bad)}")


def _determines_none(joint: str, c: str, bad, options, sources: str) -> IdentificationError:
    described = "; ".join(f"{joint}.{e.name} = {_described(e)}" for e in bad)
    return IdentificationError(
        f"{sources}: this data determines none of the {c} model's parameters ({described}; "
        f"identifiable: a 95 % interval within {options.max_relative_ci:.0%} of the value). "
        f"How much data is enough depends on how much it excites the joint, not on its "
        f"length: record motion that moves the joint through its range, at varied speeds, or "
        f"keep the given model with --fix {','.join(e.name for e in bad)}")


def _fit(c: str, joint: JointParams, settings, stretches, svf, fixed: dict, values: dict,
         friction, optional) -> RelationFit:
    """
    Fit the relation of constraint ``c``, with the parameters of ``fixed`` as given.

    ``c`` ``ripple`` is the joint dynamics' torque ripple, fitted to the dynamics residual
    of the parameters identified so far (``values``).
    """
    if c == RIPPLE_FIT:
        return identify_ripple(stretches, dataclasses.replace(joint, **values), settings, fixed)
    if c == "torsional_spring":
        return identify_torsional(stretches, svf, fixed, joint.gear_ratio,
                                  BACKLASH in optional and BACKLASH not in fixed,
                                  joint.spring_terms)
    if c == "joint_dynamics":
        return identify_dynamics(stretches, svf, fixed,
                                 values.get("gear_ratio", joint.gear_ratio), joint.k_sea,
                                 friction)
    return identify_electrical(stretches, svf, fixed, joint.velocity_source == "measured")


def _optional(c: str, joint: JointParams, options) -> tuple:
    """Return the parameters beyond the paper's model that ``c``'s relation identifies."""
    if c == "torsional_spring" and (options.backlash or joint.backlash_rad > 0.0):
        return (BACKLASH,)
    if c == "joint_dynamics" and (options.friction or joint.coulomb_friction > 0.0):
        return (FRICTION,)
    if c == RIPPLE_FIT:
        return RIPPLE
    return ()


def _fit_keeping(c: str, joint: JointParams, settings, stretches, svf, options, values,
                 sources, friction=None) -> RelationFit:
    """
    Fit the relation of ``c``, keeping the given value of each parameter it cannot identify.

    A parameter that is not identifiable is fixed at its value in ``joint`` and the relation
    fitted again, until every estimated parameter is identifiable; each kept one is marked
    with the estimate that made it so. With ``options.strict`` the first one raises.
    """
    optional = _optional(c, joint, options)
    names = RELATION_PARAMETERS.get(c, ()) + optional
    fixed = {p: getattr(joint, p) for p in names if p in options.fixed}

    def keep_spring_whole():
        # A given characteristic kept with its K_eq keeps its G_r: a linear fit of G_r would
        # take in the curve.
        if c == "torsional_spring" and "k_eq" in fixed and joint.spring_terms:
            fixed["gear_ratio"] = joint.gear_ratio
    keep_spring_whole()
    kept = {}
    while True:
        fit = _fit(c, joint, settings, stretches, svf, fixed, values, friction, optional)
        bad = _unidentifiable(fit, options)
        if not bad:
            break
        if options.strict:
            raise _not_identifiable(joint.name, bad, options, sources)
        for e in bad:
            fixed[e.name] = getattr(joint, e.name)
            kept[e.name] = e
        keep_spring_whole()
        if c in RELATION_PARAMETERS and kept and \
                all(p in kept or p in options.fixed for p in names):
            # The data determine nothing of this model: not calibrated, whatever its length.
            # (A G_r held only to keep a given spring whole was determined: no refusal.)
            raise _determines_none(joint.name, c, [kept[p] for p in names if p in kept],
                                   options, sources)
    estimates = {p: dataclasses.replace(e, kept=_described(kept[p])) if p in kept else e
                 for p, e in fit.estimates.items()}
    return dataclasses.replace(fit, estimates=estimates)


def _identify(joint: JointParams, settings, fit_parts, options, sources) -> tuple:
    """
    Identify the relations of the enabled constraints; returns (values, fits).

    The filters run at the rate the data was taken at (median over the parts), so that a
    driver off its nominal rate gives the derivatives per real second, as the monitor takes
    them (``docs/method.md``, Timing).
    """
    channels = JointMonitor(joint, settings).channels  # for the signals each constraint reads
    inputs = {c: tuple(channels[c].inputs) for c in PAPER_CONSTRAINTS if c in joint.constraints}
    # one pass over each part: its rate, and its stretches for every constraint
    scans = [scan_part(p, settings.sample_rate_hz, set(inputs.values())) for p in fit_parts]
    fs = float(np.median([rate for rate, _ in scans]))
    svf = StateVariableFilter(options.identification_cutoff_hz, fs)
    min_samples = svf.settle_samples + int(fs)  # at least 1 s left after settling
    values, fits = {}, {}
    # The paper's relations hold every model parameter; the constraints beyond them share them.
    for c in PAPER_CONSTRAINTS:
        if c not in joint.constraints:
            continue
        stretches = [Stretch(p, a, b) for p, (_, found) in zip(fit_parts, scans)
                     for a, b in found[inputs[c]] if b - a >= min_samples]
        usable_s = sum(s.size - svf.settle_samples for s in stretches) / fs
        if usable_s <= 0.0 or usable_s < options.min_fit_s:
            need = (f"at least {options.min_fit_s:g} s needed" if options.min_fit_s > 0.0
                    else "one is needed")
            raise IdentificationError(
                f"{sources}: joint {joint.name} has {usable_s:.1f} s of finite, gap-free data "
                f"for the {c} model (stretches of at least {min_samples / fs:.2f} s count, in "
                f"the first {1 - options.holdout_fraction:.0%} of each recording), {need}; "
                f"record more healthy operation or hold out a smaller share")
        friction = None
        if c == "joint_dynamics" and FRICTION in _optional(c, joint, options):
            friction = (differentiator_sos(settings.differentiator_cutoff_hz, fs),
                        joint.coulomb_velocity_rad_s)
        fit = _fit_keeping(c, joint, settings, stretches, svf, options, values, sources,
                           friction)
        values.update({p: e.value for p, e in fit.estimates.items()})
        k_eq = fit.estimates.get("k_eq")
        if c == "torsional_spring" and k_eq is not None and not k_eq.fixed:
            # (a K_eq fixed or kept keeps the given spring, its characteristic included)
            fit = _with_characteristic(fit, joint, stretches, svf, options, values, sources)
            values["spring_terms"] = fit.spring.terms if fit.spring is not None else ()
            # A characteristic holds where it was fitted: outside, the monitor warns
            # (a linear K_eq extrapolates as itself, and gets no range).
            values["spring_range_rad"] = fit.spring.written_range_rad \
                if values["spring_terms"] else ()
            values.update({p: e.value for p, e in fit.estimates.items()})
        if c == "joint_dynamics" and joint.ripple_cycles_per_rev > 0.0:
            ripple = _fit_keeping(RIPPLE_FIT, joint, settings, stretches, svf, options, values,
                                  sources)
            values.update({p: e.value for p, e in ripple.estimates.items()})
            fit = dataclasses.replace(fit, estimates={**fit.estimates, **ripple.estimates})
        fits[c] = fit
    return values, fits


def _with_characteristic(fit: RelationFit, joint: JointParams, stretches, svf, options,
                         values: dict, sources: str) -> RelationFit:
    """
    ``fit`` with the spring's characteristic beyond ``K_eq``, where the data choose one.

    Left as it is when ``K_eq`` is fixed or kept (not identifiable), when the degree asked
    is 1, when the held-out error chooses degree 1 (the linear fit's ``K_eq`` and ``G_r``
    then stand, as before characteristics), and when the characteristic's linear term is
    not identifiable (``strict``: refused). Otherwise ``K_eq`` is the characteristic's linear
    term, ``G_r`` found again with it where the linear fit identified it, the play as the
    linear fit (or the given parameters) have it.
    """
    e = fit.estimates.get("k_eq")
    if e is None or e.fixed or e.kept or options.spring_degree == 1:
        return fit  # (a K_eq this data cannot identify is kept, and no curve fitted on it)
    g_r = values.get("gear_ratio", joint.gear_ratio)
    play = values.get(BACKLASH, joint.backlash_rad)
    ratio = fit.estimates.get("gear_ratio")
    refine = ratio is not None and not ratio.fixed and not ratio.kept
    spring = fit_spring(stretches, svf, g_r, play, degree=options.spring_degree or None,
                        refine_gear_ratio=refine)
    if spring.degree == 1:
        return dataclasses.replace(fit, spring=spring)
    curved = dataclasses.replace(e, value=spring.k_eq, ci95=spring.k_eq_ci95)
    if _unidentifiable(dataclasses.replace(fit, estimates={"k_eq": curved}), options):
        # The curve's linear term is not identified (its slope at zero, pushed back from
        # one-signed data): the linear spring stands, unless strict.
        if options.strict:
            raise _not_identifiable(joint.name, [curved], options, sources)
        return fit
    estimates = {**fit.estimates, "k_eq": curved}
    if refine:
        estimates["gear_ratio"] = dataclasses.replace(ratio, value=spring.gear_ratio,
                                                      ci95=spring.gear_ratio_ci95)
    return dataclasses.replace(fit, estimates=estimates, rms=spring.rms, r2=spring.r2,
                               spring=spring)


def _monitor_residuals(joint: JointParams, settings, parts, store: SampleStore,
                       label: str) -> dict:
    """
    Constraint -> per part, the stretches after warm-up, as parts of ``r``, ``e`` and ``a``.

    The monitor runs over each part block by block, and its outputs go to ``store`` (keys
    ``label``, the part's index and the constraint). ``a`` is the filtered magnitude of the
    constraint's excitation: the limit of a monitor whose thresholds are 0 and gains 1
    (:mod:`~..core.evaluation`), which the residuals do not depend on; every constraint
    evaluated by the low-pass, whatever the given file says. A stretch ends where samples
    were lost (its lags and differences would span them).
    """
    probe = dataclasses.replace(
        joint, thresholds=MappingProxyType(dict.fromkeys(joint.constraints, 0.0)),
        cusum=MappingProxyType({}), **{f"threshold_gain_{c}": 1.0 for c in CONSTRAINTS})
    out = {c: [] for c in joint.constraints}
    for i, part in enumerate(parts):
        monitor = JointMonitor(probe, settings)
        clock = SampleClock(settings.sample_rate_hz)
        finders = {c: StretchFinder() for c in joint.constraints}
        for b in part.blocks():
            lost = clock.process(b.t)[0] > 1
            for c, o in monitor.process(b.t, b.signals).items():
                ok = (o.level != Level.WARMUP) & ~o.invalid & np.isfinite(o.e)
                # a sample after lost ones begins a stretch of its own
                finders[c].add(np.where(lost, 2, 1), ok)
                outputs = {"r": o.r, "e": o.e, "a": o.limit}
                store.append(f"{label}{i}-{c}", JointRecord(b.t, outputs))
        for c, finder in finders.items():
            whole = store.part(f"{label}{i}-{c}")
            out[c].append([whole.sub(a, b) for a, b in finder.finish()])
    return out


def _column(part, name: str) -> Lazy:
    """Return one signal of a stored part as a segment read block by block."""
    return Lazy(part.size, lambda: part.column(name))


def _pooled(per_part, name: str) -> list:
    """Return signal ``name`` of the stretches of every part, as segments."""
    return [_column(seg, name) for part in per_part for seg in part]


def _rms(segments) -> float:
    n = sum(map(size_of, segments))
    total = sum(float(np.dot(x, x)) for seg in segments for x in blocks_of(seg))
    return math.sqrt(total / n) if n else math.nan


def _gain_from_intervals(c: str, fit: RelationFit) -> float:
    """
    Return the error per unit of excitation that the 95 % intervals of ``fit`` allow.

    Spring: ``ci(K_eq) / K_eq`` of ``tau_sea``; dynamics: ``ci(K_T) / K_T + ci(G_r) / G_r``
    of the motor torque; electrical: ``ci(R)`` volts per ampere.
    """
    est = fit.estimates
    if c == "electrical_motor":
        return est["resistance"].ci95 if "resistance" in est else 0.0
    names = ("k_eq",) if c == "torsional_spring" else ("k_t", "gear_ratio")
    return sum(est[p].relative_ci for p in names if p in est and est[p].ci95 > 0.0)


FIT_HINTS = MappingProxyType({
    "torsional_spring": "check that tau_sea and the deflection theta_m / G_r - theta_l follow "
                        "the package's sign convention in N·m and rad (docs/method.md); a "
                        "spring that is not linear over this range is not in the model",
    "joint_dynamics": "check the signs and units of i_m (A) and tau_sea (N·m) and the gear "
                      "ratio; dry friction needs --friction, a joint without a series spring "
                      "transmission: rigid; record motion through the joint's speed range",
    "electrical_motor": "check that v_m is the motor's terminal voltage and i_m its current, "
                        "in V and A, and that velocity_source says where dtheta_m comes from",
})
"""What to check when a constraint's model does not explain the data."""


def _check_fit(joint: str, c: str, fit: RelationFit, options, sources: str) -> None:
    if not fit.r2 >= options.min_r2:
        raise IdentificationError(
            f"{sources}: joint {joint}: the {c} model explains only {max(fit.r2, 0.0):.1%} of "
            f"the variance in this data (R² {fit.r2:.3f}, at least {options.min_r2:g} "
            f"needed; fit RMS {fit.rms:.4g} {RESIDUAL_UNITS[c]}), so its thresholds would "
            f"either trip or see nothing; {FIT_HINTS[c]}. --min-r2 lowers the bar")


def _check_generalises(joint: str, c: str, fit_rms: float, held_rms: float, options,
                       sources: str) -> None:
    if held_rms > options.max_heldout_ratio * fit_rms:
        raise IdentificationError(
            f"{sources}: joint {joint}: the {c} model fitted here does not carry over to the "
            f"held-out data: residual RMS {held_rms:.4g} {RESIDUAL_UNITS[c]} held out against "
            f"{fit_rms:.4g} on the fit part (more than {options.max_heldout_ratio:g}x); "
            f"record the conditions of the held-out part (loads, speeds, temperatures) in the "
            f"fit part too, or {FIT_HINTS[c]}")


def _quarters(seg) -> list:
    """Return ``seg`` cut into four in time, as :func:`numpy.array_split` cuts an array."""
    q, r = divmod(size_of(seg), 4)
    edges = np.cumsum([0] + [q + (k < r) for k in range(4)])
    return [window(seg, int(edges[k]), int(edges[k + 1])) for k in range(4)]


def _promise_parts(parts) -> list:
    """Return the stretches of each held-out part; one part is cut into quarters in time."""
    if len(parts) == 1:
        quarters = [_quarters(seg) for seg in parts[0]]
        parts = [[q[k] for q in quarters if size_of(q[k])] for k in range(4)]
    return parts


def calibrate_joint(prior: JointParams, settings, fit_parts, heldout_parts,
                    options: CalibrationOptions, sources: str) -> "JointCalibration":
    """
    Calibrate one joint: identify on ``fit_parts``, set thresholds on ``heldout_parts``.

    Each part is a :class:`~sea_diagnostics.io.recording.JointRecord`, a stored part
    (:class:`~sea_diagnostics.io.sample_store.StoredPart`) or ``(t, signals)``, read block by
    block; the monitor's residuals go to a temporary folder while the joint is calibrated.
    See :func:`calibrate`, which calls this once per joint (in another process, or on a Dask
    worker, when it is given a ``map``).
    """
    with scratch_folder() as scratch:
        return _calibrate_joint(prior, settings, [_as_part(p) for p in fit_parts],
                                [_as_part(p) for p in heldout_parts], options, sources,
                                SampleStore(scratch))


def _calibrate_joint(prior, settings, fit_parts, heldout_parts, options, sources,
                     store) -> "JointCalibration":
    fs = settings.sample_rate_hz
    if options.ripple_cycles_per_rev > 0.0:
        prior = dataclasses.replace(prior, ripple_cycles_per_rev=options.ripple_cycles_per_rev)
    values, fits = _identify(prior, settings, fit_parts, options, sources)
    for c, fit in fits.items():
        _check_fit(prior.name, c, fit, options, sources)
    joint = dataclasses.replace(prior, **values)
    held = _monitor_residuals(joint, settings, heldout_parts, store, "held")
    fitted = _monitor_residuals(joint, settings, fit_parts, store, "fit")
    choices, promises, ratios = {}, {}, {}
    for c, per_part in held.items():
        r_seg, e_seg, a_seg = (_pooled(per_part, k) for k in ("r", "e", "a"))
        usable_s = sum(map(size_of, e_seg)) / fs
        if usable_s < options.min_heldout_s:
            raise IdentificationError(
                f"{sources}: joint {prior.name} has {usable_s:.1f} s of held-out data after "
                f"warm-up for the {c} threshold, at least {options.min_heldout_s:g} s needed; "
                f"record more healthy operation or hold out a larger share")
        fit_rms, held_rms = _rms(_pooled(fitted[c], "r")), _rms(r_seg)
        ratios[c] = held_rms / fit_rms
        _check_generalises(prior.name, c, fit_rms, held_rms, options, sources)
        if options.scaled:
            choices[c] = choose_scaled_threshold(
                e_seg, a_seg, fs, options.false_alarms_per_hour, options.margin,
                _gain_from_intervals(c, fits[c]))
        else:
            choices[c] = choose_threshold(r_seg, e_seg, fs, settings.filter_cutoff_hz,
                                          settings.filter_mode, options.false_alarms_per_hour,
                                          options.margin)
        if not choices[c].threshold > 0.0:
            raise IdentificationError(
                f"{sources}: joint {prior.name}: the held-out {c} residual is zero "
                f"throughout, so no threshold can be set from it; are the readings real?")
    thresholds = {c: _round_up(ch.threshold) for c, ch in choices.items()}
    gains = {c: _round_up(ch.gain) for c, ch in choices.items()}
    for c, per_part in held.items():
        # The written threshold's rate; the Rice process of a scaled one is e - gain a,
        # and filter_then_abs's fixed one is the signed filtered residual.
        if options.scaled:
            z = [[scaled_process(_column(seg, "e"), _column(seg, "a"), gains[c])
                  for seg in part] for part in per_part]
            two_sided = False
        elif settings.filter_mode == "filter_then_abs":
            sos = butter_lowpass_sos(settings.filter_cutoff_hz, fs)
            z = [[filtered(_column(seg, "r"), sos) for seg in part] for part in per_part]
            two_sided = True
        else:
            z, two_sided = [[_column(seg, "e") for seg in part] for part in per_part], False
        promises[c] = promise(_promise_parts(z), fs, thresholds[c], two_sided)
    joint = dataclasses.replace(joint, thresholds=MappingProxyType(thresholds),
                                **{f"threshold_gain_{c}": g for c, g in gains.items()})
    frozen = {}
    if options.frozen:
        read = {k for ch in JointMonitor(joint, settings).channels.values() for k in ch.inputs}
        frozen = choose_frozen(joint, fs, heldout_parts, [s for s in SENSORS if s in read],
                               options.false_alarms_per_hour, options.margin,
                               options.frozen_within_s)
        joint = dataclasses.replace(
            joint, **{f"frozen_max_repeats_{s}": ch.max_repeats for s, ch in frozen.items()},
            **{f"frozen_tolerance_{s}": float(f"{ch.tolerance:.4g}") for s, ch in frozen.items()},
            **{f"frozen_motion_{s}": _round_up(ch.motion) for s, ch in frozen.items()
               if s in IMPLIED})
    cusum = {}
    joint = dataclasses.replace(joint, cusum=MappingProxyType({}))  # (the given file's)
    if options.evaluation != "lowpass":
        cusum = choose_cusum(joint, settings, {c: _pooled(p, "r") for c, p in fitted.items()},
                             heldout_parts, options.false_alarms_per_hour, options.margin,
                             options.cusum_order, options.cusum_drift)
        joint = dataclasses.replace(joint, cusum=MappingProxyType(
            {c: dataclasses.replace(ch.params, threshold=_round_up(ch.params.threshold),
                                    beside=options.evaluation == "both")
             for c, ch in cusum.items()}))
    heldout_h = sum(p.size for p in heldout_parts) / fs / 3600.0
    return JointCalibration(prior=prior, joint=joint, fits=fits, thresholds=choices,
                            promises=promises, heldout_h=heldout_h, heldout_ratio=ratios,
                            frozen=frozen, cusum=cusum)


def split_parts(records, options: CalibrationOptions) -> tuple:
    """
    ``(fit parts, held-out parts, how)`` of one joint's records (records or stored parts).

    By recording (``split`` ``recording``, or ``auto`` with two or more): the last
    ``round(n x holdout_fraction)`` recordings, at least one and at most ``n - 1``, are held
    out whole. By time (``time``, or ``auto`` with one): the end of each recording.
    """
    n = len(records)
    if options.split == "recording" or (options.split == "auto" and n >= 2):
        if n < 2:
            raise ParameterError("--split recording needs at least 2 recordings, got 1")
        held = min(n - 1, max(1, round(n * options.holdout_fraction)))
        parts = [_as_part(r) for r in records]
        return parts[:n - held], parts[n - held:], "recording"
    pairs = [_split(_as_part(r), options.holdout_fraction) for r in records]
    return [f for f, _ in pairs], [h for _, h in pairs], "time"


def calibrate(recordings, config: MonitorConfig, options: CalibrationOptions,
              map_fn=map, folder=None, ship: bool = False) -> list:
    """
    Calibrate every joint of ``config`` from healthy ``recordings``.

    Each recording is read once, block by block, into a store on disk (:func:`~.spill.spill`),
    and each joint is then calibrated from its own samples, read back block by block: memory
    does not grow with the recordings' length.

    Parameters
    ----------
    recordings : list of (str, Recording or iterable of Recording)
        Source name (for messages) and recording, or its blocks in order
        (``io.formats.iter_recording``); every one must hold every joint.
    config : MonitorConfig
        The parameters to start from: structure, settings, fixed values.
    options : CalibrationOptions
        How to calibrate; range-checked first, the cutoff against the sample rate of ``config``.
    map_fn : callable
        ``map_fn(function, *iterables)``, as the built-in ``map`` (the default, in this
        process); the joints are calibrated through it, so a process pool's or a Dask client's
        map runs them in parallel with the same results.
    folder : path, optional
        Where the samples go (about 48 bytes per sample and joint); default a temporary
        folder, removed at the end.
    ship : bool
        Read each joint's samples here and hand them to ``map_fn`` whole, for workers that
        cannot read this machine's disk (a Dask cluster); else they get where they are.

    Returns
    -------
    list of JointCalibration
        One per joint, in the order of ``config``.

    Raises
    ------
    RecordingError, IdentificationError, ParameterError
        For a recording that does not fit the parameters, too little data, a model that does
        not explain the data, a parameter that is not identifiable, or an option out of
        range.

    """
    options.validate(config.settings.sample_rate_hz)
    with scratch_folder() as scratch:
        where = scratch if folder is None else folder
        spilled = [spill(source, [rec] if isinstance(rec, Recording) else rec, config, where,
                         f"r{k}", options.resample)
                   for k, (source, rec) in enumerate(recordings)]
        return calibrate_spilled(spilled, config, options, map_fn, ship)


def calibrate_spilled(spilled, config: MonitorConfig, options: CalibrationOptions,
                      map_fn=map, ship: bool = False) -> list:
    """
    Calibrate every joint of ``config`` from recordings already in a store.

    :func:`calibrate` after its reading: ``spilled`` is each recording's
    :class:`~.spill.Spilled`, in order (:func:`~.spill.spill`, which may run in other
    processes of the same machine); the other parameters are :func:`calibrate`'s.
    """
    options.validate(config.settings.sample_rate_hz)
    sources = ", ".join(s.source for s in spilled)
    splits = []
    for j in config.joints:
        fit, held, _ = split_parts([s.parts[j.name] for s in spilled], options)
        if ship:
            fit, held = [p.load() for p in fit], [p.load() for p in held]
        splits.append((fit, held))
    n = len(config.joints)
    results = map_fn(calibrate_joint, config.joints, [config.settings] * n,
                     [f for f, _ in splits], [h for _, h in splits], [options] * n,
                     [sources] * n)
    return [dataclasses.replace(res, resampled=tuple(s.notes[res.joint.name] for s in spilled
                                                     if s.notes[res.joint.name]))
            for res in results]


def _round_up(x: float, digits: int = 4) -> float:
    """``x`` rounded up to ``digits`` significant digits, so a threshold is never lowered."""
    if x <= 0.0:
        return x
    q = 10.0 ** (math.floor(math.log10(x)) - digits + 1)
    return math.ceil(x / q) * q


def calibrated_parameters(flat: dict, results) -> dict:
    """Return the monitor's flat parameters ``flat`` with each joint's calibrated values put in."""
    out = dict(flat)
    for res in results:
        j = res.joint
        for p in (p for fit in res.fits.values() for p in fit.estimates):
            out[f"{j.name}.{KEYS[p]}"] = float(getattr(j, p))
        if j.ripple_cycles_per_rev > 0.0:
            out[f"{j.name}.ripple.cycles_per_rev"] = float(j.ripple_cycles_per_rev)
        if j.spring_terms or res.prior.spring_terms or f"{j.name}.spring.terms" in flat:
            out[f"{j.name}.spring.terms"] = [float(f"{c:.9g}") for c in j.spring_terms]
        if j.spring_range_rad or f"{j.name}.spring.range_rad" in flat:
            out[f"{j.name}.spring.range_rad"] = [float(f"{a:.9g}") for a in j.spring_range_rad]
        for c, v in j.thresholds.items():
            out[f"{j.name}.threshold.{c}"] = float(f"{v:.6g}")
            key = f"{j.name}.threshold_gain.{c}"
            if j.threshold_gains[c] or key in flat:  # fixed thresholds stay as they were written
                out[key] = float(f"{j.threshold_gains[c]:.6g}")
        # The evaluation is the one asked: a given file's CUSUM belongs to the model it had.
        for key in [k for k in out if k.startswith((f"{j.name}.evaluation.",
                                                    f"{j.name}.cusum."))]:
            del out[key]
        for c, p in j.cusum.items():
            out[f"{j.name}.evaluation.{c}"] = "both" if p.beside else "cusum"
            out[f"{j.name}.cusum.threshold.{c}"] = float(f"{p.threshold:.6g}")
            out[f"{j.name}.cusum.sigma.{c}"] = float(f"{p.sigma:.6g}")
            out[f"{j.name}.cusum.mean.{c}"] = float(f"{p.mean:.6g}")
            out[f"{j.name}.cusum.drift.{c}"] = float(p.drift)
            out[f"{j.name}.cusum.whitening.{c}"] = [float(f"{a:.9g}") for a in p.whitening]
        for s in res.frozen:
            out[f"{j.name}.frozen.max_repeats.{s}"] = int(j.frozen_max_repeats[s])
            if s in IMPLIED:
                out[f"{j.name}.frozen.motion.{s}"] = float(f"{j.frozen_motion[s]:.6g}")
            out[f"{j.name}.frozen.tolerance.{s}"] = float(j.frozen_tolerance[s])
    return out


def _rate(x: float) -> str:
    return "< 1e-06" if x < 1e-6 else f"{x:.2g}"


def format_calibration(results, options: CalibrationOptions) -> str:
    """Markdown tables: parameters given and identified, then thresholds."""
    lines = ["| joint | parameter | given | identified | 95 % interval | status |",
             "|---|---|---|---|---|---|"]
    for res in results:
        for c, fit in res.fits.items():
            for e in fit.estimates.values():
                unit = UNITS[e.name]
                if e.kept:
                    status = f"estimate {e.kept} | kept: not identifiable |"
                elif e.fixed:
                    status = "- | fixed |"
                else:
                    status = f"± {e.ci95:.3g} ({e.relative_ci:.2%}) | identified |"
                lines.append(
                    f"| {res.joint.name} | {e.name} [{unit or '-'}] | "
                    f"{getattr(res.prior, e.name):.6g} | {e.value:.6g} | " + status)
    springs = [(res.joint.name, res.fits["torsional_spring"].spring) for res in results
               if "torsional_spring" in res.fits and res.fits["torsional_spring"].spring]
    if springs:
        lines += ["", "| joint | spring degree | held-out RMS by degree 1, 2, ... [N·m] | "
                      "K_eq, spring.terms | deflection range [rad] | 95 % band [N·m] | "
                      "secant stiffness at the range's ends [N·m/rad] |",
                  "|---|---|---|---|---|---|---|"]
        for name, sp in springs:
            cv = ", ".join(f"{v:.4g} ± {e:.2g}" for v, e in zip(sp.heldout_rms, sp.heldout_se))
            ends = ", ".join(f"{sp.secant_n_m_per_rad(d):.6g}" if d else "-"
                             for d in sp.range_rad)
            lines.append(f"| {name} | {sp.degree} | {cv} | {sp.k_eq:.6g}"
                         f"{''.join(f', {c:.6g}' for c in sp.terms)} | "
                         f"{sp.range_rad[0]:.4g} to {sp.range_rad[1]:.4g} | {sp.band:.3g} | "
                         f"{ends} |")
        lines.append("Spring characteristic: the lowest degree whose held-out error (5 folds "
                     "of the fit part) is within a standard error of the best; degree 1 is "
                     "the linear K_eq, as identified above. Above degree 1 the deflection "
                     "range, widened by 4 SDs of the deflection's noise, is written as "
                     "spring.range_rad: outside it the monitor warns and evaluates the "
                     "residual less the extrapolation's band.")
    lines += ["", "| joint | constraint | fit RMS | R² | held-out / fit RMS | threshold given "
                  "| held-out peak | Rice level | new threshold | promised false alarms per hour "
                  "(held-out parts) |", "|---|---|---|---|---|---|---|---|---|---|"]
    for res in results:
        for c, ch in res.thresholds.items():
            unit = RESIDUAL_UNITS[c]
            fit = res.fits.get(c)
            new = f"{res.joint.thresholds[c]:.4g} {unit}"
            if options.scaled:
                new += (f" + {res.joint.threshold_gains[c]:.4g} x LPF abs({EXCITATION[c]}) "
                        f"(intervals: {ch.gain_ci:.3g} {GAIN_UNITS[c]})")
            pooled, low, high = res.promises[c]
            # (a constraint beyond the paper's three has no relation of its own to fit)
            rms, r2 = (f"{fit.rms:.4g} {unit}", f"{fit.r2:.6f}") if fit else ("-", "-")
            ratio = f"{res.heldout_ratio[c]:.2f}" if c in res.heldout_ratio else "-"
            lines.append(
                f"| {res.joint.name} | {c} | {rms} | {r2} | "
                f"{ratio} | {res.prior.thresholds[c]:g} {unit} | "
                f"{ch.peak:.4g} {unit} | "
                f"{ch.rice:.4g} {unit} | {new} | {_rate(pooled)} ({_rate(low)} to "
                f"{_rate(high)}) |")
    lines.append("")
    held = min(res.heldout_h for res in results)
    lines.append(f"Promised: Rice's rate at the written threshold from all held-out data, and "
                 f"from each held-out part alone (each recording, or quarters of one). The "
                 f"held-out data ({held:.2g} h) shows no crossing, which alone bounds the rate "
                 f"only below {3.0 / held:.2g} per hour (95 %): the promise rests on the "
                 f"Gaussian model of the residual.")
    if options.scaled:
        lines.append(f"Thresholds base + gain x excitation for {options.false_alarms_per_hour:g}"
                     f" false alarms per hour per constraint: the gain with the lowest mean "
                     f"threshold over the held-out data plus what the parameters' 95 % "
                     f"intervals allow; the base from Rice's formula on e - gain x excitation,"
                     f" and at least its held-out peak plus {options.margin:g} x its size.")
    else:
        lines.append(f"Thresholds for {options.false_alarms_per_hour:g} false alarms per hour "
                     f"per constraint (Rice's formula on the held-out filtered residual), and "
                     f"at least {1 + options.margin:g} x the held-out peak.")
    if any(res.frozen for res in results):
        lines += ["", "| joint | sensor | repeats of the one before | most in a row | "
                      "frozen.max_repeats | frozen.tolerance | frozen.motion | how |",
                  "|---|---|---|---|---|---|---|---|"]
        for res in results:
            for s, ch in res.frozen.items():
                motion = f"{ch.motion:.4g} {SIGNAL_UNITS[s]}" if ch.motion else "-"
                tol = f"{ch.tolerance:.4g} {SIGNAL_UNITS[s]}" if ch.tolerance else "-"
                lines.append(f"| {res.joint.name} | {s} | {ch.share:.2%} | {ch.longest} | "
                             f"{ch.max_repeats or 'not checked'} | {tol} | {motion} | "
                             f"{ch.how} |")
        lines.append(f"Frozen readings: a reading repeated (within frozen.tolerance of the "
                     f"one before) more than frozen.max_repeats "
                     f"times in a row (while the spring relation moved it by more than "
                     f"frozen.motion) is a fault of its sensor; from the held-out data, for "
                     f"{options.false_alarms_per_hour:g} false alarms per hour and at least "
                     f"{1 + options.margin:g} x what it showed.")
    if any(res.cusum for res in results):
        lines += ["", "| joint | constraint | whitening order | 1 - sum(a) | sigma | shift per SD "
                      "| allowance's gain | held-out peak | Siegmund h | cusum.threshold |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        for res in results:
            for c, ch in res.cusum.items():
                unit = RESIDUAL_UNITS[c]
                p = res.joint.cusum[c]
                lines.append(f"| {res.joint.name} | {c} | {len(p.whitening)} | "
                             f"{ch.dc_gain:.3g} | {p.sigma:.4g} {unit} | "
                             f"{ch.shift_per_sd:.4g} {unit} | "
                             f"{res.joint.threshold_gains[c]:.4g} {GAIN_UNITS[c]} | "
                             f"{ch.peak:.4g} | "
                             f"{ch.siegmund:.4g} | {p.threshold:.4g} |")
        lines.append(f"CUSUM evaluation: the residual whitened by an autoregressive model of "
                     f"the fit part, in SDs of its innovations, summed with drift "
                     f"{options.cusum_drift:g} SD; h from Siegmund's approximation for "
                     f"{options.false_alarms_per_hour:g} false alarms per hour, and at least "
                     f"{1 + options.margin:g} x the held-out peak. A constant shift of the "
                     f"residual moves the statistic by (its size / shift per SD - drift) per "
                     f"sample; with --scaled-thresholds the drift grows by the threshold's gain "
                     f"x LPF abs(excitation) / shift per SD.")
    resampled = [line for res in results for line in res.resampled]
    if resampled:
        lines += ["", "Resampled (stamps that fit no grid at the monitor's rate; "
                      "docs/recordings.md, Irregular stamps):", *(f"- {x}" for x in resampled)]
    kept = [f"{res.joint.name}.{e.name}" for res in results for fit in res.fits.values()
            for e in fit.estimates.values() if e.kept]
    if kept:
        lines.append(f"Kept from --params because this data cannot identify them: "
                     f"{', '.join(kept)}. Record longer or more varied motion to identify "
                     f"them, or name them with --fix to keep them on purpose; --strict refuses "
                     f"instead.")
    return "\n".join(lines)
