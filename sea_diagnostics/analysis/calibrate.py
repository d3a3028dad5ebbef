"""
``calibrate``: model parameters and thresholds of each joint from healthy recordings.

Each recording of each joint is split in time: the first ``1 - holdout_fraction`` identifies
the model (:mod:`.identify`), the rest is held out; the monitor's own pipeline, with the
identified model, runs over the held-out part, and each threshold comes from those filtered
residuals (:mod:`.thresholds`). Parameters are identified in the order the relations need
them: the torsional spring first (``G_r`` enters the dynamics), then the joint dynamics
(with ``K_SEA`` as given), then the electrical motor.

A parameter counts as identifiable when its estimate is finite and allowed (``> 0``;
``>= 0`` for damping and inductance) and its 95 % confidence interval is within
``max_relative_ci`` of it. One that is not is kept from the given parameters, its relation is
fitted again with it fixed, and the table marks it ``kept: not identifiable`` with the
estimate the data gave. With ``strict``, nothing is written instead: the error names it and
says how to go on (more varied motion, or ``fixed`` to keep its value on purpose).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from ..core.clock import place_on_grid
from ..core.detector import Level
from ..core.filters import differentiator_sos
from ..core.monitor import JointMonitor
from ..core.params import (CONSTRAINTS, EXCITATION, GAIN_UNITS, RESIDUAL_UNITS, JointParams,
                           MonitorConfig)
from ..core.validation import ParameterError
from .analyze import joint_records
from .identify import (ALLOWED_ZERO, FRICTION, RELATION_PARAMETERS, UNITS, Estimate,
                       IdentificationError, RelationFit, StateVariableFilter, finite_stretches,
                       identify_dynamics, identify_electrical, identify_torsional)
from .thresholds import choose_scaled_threshold, choose_threshold

__all__ = ["CalibrationOptions", "JointCalibration", "calibrate", "calibrated_parameters",
           "format_calibration"]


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
    min_fit_s, min_heldout_s : float
        Least usable healthy data for identification and for thresholds, per joint [s].
    scaled : bool
        Thresholds that scale with each constraint's excitation (``threshold_gain``), instead
        of fixed ones.

    """

    identification_cutoff_hz: float = 10.0
    holdout_fraction: float = 0.5
    false_alarms_per_hour: float = 1e-3
    margin: float = 0.5
    max_relative_ci: float = 0.1
    fixed: tuple = ()
    strict: bool = False
    friction: bool = False
    min_fit_s: float = 10.0
    min_heldout_s: float = 10.0
    scaled: bool = False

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
        for name in ("min_fit_s", "min_heldout_s"):
            if not getattr(self, name) > 0.0:
                raise ParameterError(f"{name} must be > 0 s, got {getattr(self, name)}")
        if not self.margin >= 0.0:
            raise ParameterError(f"the margin must be >= 0, got {self.margin}")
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

    """

    prior: JointParams
    joint: JointParams
    fits: dict
    thresholds: dict


def _split(record, fraction: float) -> tuple:
    n = record.t.size
    cut = int(round(n * (1.0 - fraction)))
    head = {k: v[:cut] for k, v in record.signals.items()}
    tail = {k: v[cut:] for k, v in record.signals.items()}
    return (record.t[:cut], head), (record.t[cut:], tail)


def _stretches(parts, grids, inputs, min_samples: int) -> list:
    out = []
    for (_, signals), (steps, _) in zip(parts, grids):
        x = np.stack([signals[k] for k in inputs])
        out += [{k: signals[k][s] for k in inputs}
                for s in finite_stretches(steps, x, min_samples)]
    return out


def _unidentifiable(fit: RelationFit, options) -> list:
    """Return the estimated parameters of ``fit`` that the data does not identify."""
    bad = []
    for e in fit.estimates.values():
        if e.fixed:
            continue
        low_ok = e.value >= 0.0 if e.name in ALLOWED_ZERO else e.value > 0.0
        if not (math.isfinite(e.value) and low_ok and e.relative_ci <= options.max_relative_ci):
            bad.append(e)
    return bad


def _described(e: Estimate) -> str:
    return f"{e.value:.6g} ± {e.ci95:.3g} {UNITS[e.name]} (95 %)"


def _not_identifiable(joint: str, bad, options, sources: str) -> IdentificationError:
    described = "; ".join(f"{joint}.{e.name} = {_described(e)}" for e in bad)
    return IdentificationError(
        f"{sources}: not identifiable from this data: {described}. An identifiable "
        f"parameter needs an allowed value and a 95 % interval within "
        f"{options.max_relative_ci:.0%} of it. Record longer or more varied motion, or "
        f"keep the value from --params with --fix {','.join(e.name for e in bad)}")


def _fit(c: str, joint: JointParams, stretches, svf, fixed: dict, values: dict,
         friction) -> RelationFit:
    """Fit the relation of constraint ``c``, with the parameters of ``fixed`` as given."""
    if c == "torsional_spring":
        return identify_torsional(stretches, svf, fixed)
    if c == "joint_dynamics":
        return identify_dynamics(stretches, svf, fixed,
                                 values.get("gear_ratio", joint.gear_ratio), joint.k_sea,
                                 friction)
    return identify_electrical(stretches, svf, fixed, joint.velocity_source == "measured")


def _fit_keeping(c: str, joint: JointParams, stretches, svf, options, values, sources,
                 friction=None) -> RelationFit:
    """
    Fit the relation of ``c``, keeping the given value of each parameter it cannot identify.

    A parameter that is not identifiable is fixed at its value in ``joint`` and the relation
    fitted again, until every estimated parameter is identifiable; each kept one is marked
    with the estimate that made it so. With ``options.strict`` the first one raises.
    """
    names = RELATION_PARAMETERS[c] + ((FRICTION,) if friction is not None else ())
    fixed = {p: getattr(joint, p) for p in names if p in options.fixed}
    kept = {}
    while True:
        fit = _fit(c, joint, stretches, svf, fixed, values, friction)
        bad = _unidentifiable(fit, options)
        if not bad:
            break
        if options.strict:
            raise _not_identifiable(joint.name, bad, options, sources)
        for e in bad:
            fixed[e.name] = getattr(joint, e.name)
            kept[e.name] = e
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
    grids = [place_on_grid(t, settings.sample_rate_hz) for t, _ in fit_parts]  # once per part
    fs = float(np.median([rate for _, rate in grids]))
    channels = JointMonitor(joint, settings).channels  # for the signals each constraint reads
    svf = StateVariableFilter(options.identification_cutoff_hz, fs)
    min_samples = svf.settle_samples + int(fs)  # at least 1 s left after settling
    values, fits = {}, {}
    for c in CONSTRAINTS:
        if c not in joint.constraints:
            continue
        stretches = _stretches(fit_parts, grids, channels[c].inputs, min_samples)
        usable_s = sum(next(iter(s.values())).size - svf.settle_samples for s in stretches) / fs
        if usable_s < options.min_fit_s:
            raise IdentificationError(
                f"{sources}: joint {joint.name} has {usable_s:.1f} s of finite, gap-free data "
                f"for the {c} model (stretches of at least {min_samples / fs:.2f} s count, in "
                f"the first {1 - options.holdout_fraction:.0%} of each recording), at least "
                f"{options.min_fit_s:g} s needed; record more healthy operation or hold out a "
                f"smaller share")
        friction = None
        if c == "joint_dynamics" and (options.friction or joint.coulomb_friction > 0.0):
            friction = (differentiator_sos(settings.differentiator_cutoff_hz, fs),
                        joint.coulomb_velocity_rad_s)
        fit = _fit_keeping(c, joint, stretches, svf, options, values, sources, friction)
        values.update({p: e.value for p, e in fit.estimates.items()})
        fits[c] = fit
    return values, fits


def _heldout_residuals(joint: JointParams, settings, parts) -> dict:
    """
    Constraint -> (r, e, a) stretches after warm-up, over the held-out parts.

    ``a`` is the filtered magnitude of the constraint's excitation: the limit of a monitor
    whose thresholds are 0 and gains 1 (:mod:`~..core.evaluation`), which the residuals do not
    depend on.
    """
    probe = dataclasses.replace(
        joint, thresholds=MappingProxyType(dict.fromkeys(joint.constraints, 0.0)),
        **{f"threshold_gain_{c}": 1.0 for c in CONSTRAINTS})
    out = {c: ([], [], []) for c in joint.constraints}
    for t, signals in parts:
        outputs = JointMonitor(probe, settings).process(t, signals)
        for c, o in outputs.items():
            ok = (o.level != Level.WARMUP) & ~o.invalid & np.isfinite(o.e)
            edges = np.flatnonzero(np.diff(np.concatenate([[0], ok.astype(np.int8), [0]])))
            for a, b in zip(edges[::2], edges[1::2]):
                if b - a > 1:
                    for k, x in enumerate((o.r, o.e, o.limit)):
                        out[c][k].append(x[a:b])
    return out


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


def calibrate(recordings, config: MonitorConfig, options: CalibrationOptions) -> list:
    """
    Calibrate every joint of ``config`` from healthy ``recordings``.

    Parameters
    ----------
    recordings : list of (str, Recording)
        Source name (for messages) and recording; every one must hold every joint.
    config : MonitorConfig
        The parameters to start from: structure, settings, fixed values.
    options : CalibrationOptions
        How to calibrate; range-checked first, the cutoff against the sample rate of ``config``.

    Returns
    -------
    list of JointCalibration
        One per joint, in the order of ``config``.

    Raises
    ------
    RecordingError, IdentificationError, ParameterError
        For a recording that does not fit the parameters, too little data, a parameter that
        is not identifiable, or an option out of range.

    """
    fs = config.settings.sample_rate_hz
    options.validate(fs)
    sources = ", ".join(s for s, _ in recordings)
    per_joint = {j.name: [] for j in config.joints}
    for source, rec in recordings:
        for joint, record, _ in joint_records(rec, config, source):
            per_joint[joint.name].append(_split(record, options.holdout_fraction))
    results = []
    for prior in config.joints:
        fit_parts = [f for f, _ in per_joint[prior.name]]
        heldout = [h for _, h in per_joint[prior.name]]
        values, fits = _identify(prior, config.settings, fit_parts, options, sources)
        joint = dataclasses.replace(prior, **values)
        residuals = _heldout_residuals(joint, config.settings, heldout)
        choices = {}
        for c, (r_seg, e_seg, a_seg) in residuals.items():
            usable_s = sum(e.size for e in e_seg) / fs
            if usable_s < options.min_heldout_s:
                raise IdentificationError(
                    f"{sources}: joint {prior.name} has {usable_s:.1f} s of held-out data "
                    f"after warm-up for the {c} threshold, at least {options.min_heldout_s:g} "
                    f"s needed; record more healthy operation or hold out a larger share")
            if options.scaled:
                choices[c] = choose_scaled_threshold(
                    e_seg, a_seg, fs, options.false_alarms_per_hour, options.margin,
                    _gain_from_intervals(c, fits[c]))
            else:
                choices[c] = choose_threshold(r_seg, e_seg, fs,
                                              config.settings.filter_cutoff_hz,
                                              config.settings.filter_mode,
                                              options.false_alarms_per_hour, options.margin)
            if not choices[c].threshold > 0.0:
                raise IdentificationError(
                    f"{sources}: joint {prior.name}: the held-out {c} residual is zero "
                    f"throughout, so no threshold can be set from it; are the readings real?")
        thresholds = {c: _round_up(ch.threshold) for c, ch in choices.items()}
        gains = {f"threshold_gain_{c}": _round_up(ch.gain) for c, ch in choices.items()}
        joint = dataclasses.replace(joint, thresholds=MappingProxyType(thresholds), **gains)
        results.append(JointCalibration(prior=prior, joint=joint, fits=fits,
                                        thresholds=choices))
    return results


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
            out[f"{j.name}.{p}"] = float(getattr(j, p))
        for c, v in j.thresholds.items():
            out[f"{j.name}.threshold.{c}"] = float(f"{v:.6g}")
            key = f"{j.name}.threshold_gain.{c}"
            if j.threshold_gains[c] or key in flat:  # fixed thresholds stay as they were written
                out[key] = float(f"{j.threshold_gains[c]:.6g}")
    return out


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
    lines += ["", "| joint | constraint | fit RMS | R² | threshold given | held-out peak | "
                  "Rice level | new threshold |", "|---|---|---|---|---|---|---|---|"]
    for res in results:
        for c, ch in res.thresholds.items():
            unit = RESIDUAL_UNITS[c]
            fit = res.fits.get(c)
            new = f"{res.joint.thresholds[c]:.4g} {unit}"
            if options.scaled:
                new += (f" + {res.joint.threshold_gains[c]:.4g} x LPF abs({EXCITATION[c]}) "
                        f"(intervals: {ch.gain_ci:.3g} {GAIN_UNITS[c]})")
            lines.append(
                f"| {res.joint.name} | {c} | {fit.rms:.4g} {unit} | {fit.r2:.6f} | "
                f"{res.prior.thresholds[c]:g} {unit} | {ch.peak:.4g} {unit} | "
                f"{ch.rice:.4g} {unit} | {new} |")
    lines.append("")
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
    kept = [f"{res.joint.name}.{e.name}" for res in results for fit in res.fits.values()
            for e in fit.estimates.values() if e.kept]
    if kept:
        lines.append(f"Kept from --params because this data cannot identify them: "
                     f"{', '.join(kept)}. Record longer or more varied motion to identify "
                     f"them, or name them with --fix to keep them on purpose; --strict refuses "
                     f"instead.")
    return "\n".join(lines)
