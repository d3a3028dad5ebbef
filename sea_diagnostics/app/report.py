"""Tables and figures of scenario results (the paper's Figs. 3-5 and their siblings)."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..core.isolation import describe_suspects
from ..core.params import RESIDUAL_UNITS
from ..core.signals import UNITS

__all__ = ["format_table", "plot_analysis", "write_figures"]


def _fmt(x: float, spec: str = ".3f") -> str:
    return "-" if math.isnan(x) else format(x, spec)


def format_table(results) -> str:
    """
    Markdown table: one row per scenario and constraint.

    Columns: scenario, faulty sensor and kind, fault time [s], constraint, whether it must raise
    the fault, first detection [s], delay [s], peak filtered residual over threshold. A second
    table gives, per scenario with a fault raised, the sensor(s) isolation names and since
    when.
    """
    head = ("| scenario | fault | fault time [s] | constraint | expected | first detection [s] "
            "| delay [s] | peak e / threshold |")
    lines = [head, "|" + "---|" * 8]
    isolated = ["", "| scenario | fault | suspects | isolated at [s] | delay [s] | right |",
                "|" + "---|" * 6]
    for r in results:
        f = r.scenario.fault
        fault = f"{f.sensor} {f.kind}" if f.active else "none"
        t0 = f.start_s if f.active else math.nan
        for c, s in r.summary.items():
            delay = s.detection_s - t0 if f.active else math.nan
            lines.append(
                f"| {r.scenario.name} | {fault} | {_fmt(t0, '.1f')} | {c} | "
                f"{'yes' if c in r.scenario.expect else 'no'} | {_fmt(s.detection_s)} | "
                f"{_fmt(delay)} | {_fmt(s.peak / s.threshold, '.2f')} |")
        if any(s.detected for s in r.summary.values()):
            right = "yes" if r.suspects == (f.sensor,) else "no"
            isolated.append(f"| {r.scenario.name} | {fault} | {describe_suspects(r.suspects)} "
                            f"| {_fmt(r.isolated_s)} | {_fmt(r.isolated_s - t0)} | {right} |")
    return "\n".join(lines + (isolated if len(isolated) > 3 else []))


def write_figures(results, out_dir) -> list:
    """
    Write one PNG per scenario and return the paths written.

    Each shows every constraint's filtered residual against its threshold, with the fault time
    and first detection marked, and the faulty sensor's reading (``tau_sea`` for the nominal
    run), against the truth where it is known.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    paths = []
    for r in results:
        f = r.scenario.fault
        n = len(r.outputs) + 1
        fig, axes = plt.subplots(n, 1, figsize=(8, 2.2 * n), sharex=True)
        t = r.output_t
        for ax, (c, out) in zip(axes, r.outputs.items()):
            s = r.summary[c]
            ax.plot(t, out.e, lw=1.0, label=f"filtered residual e ({c})")
            ax.axhline(s.threshold, color="r", ls="--", lw=1.0, label="threshold")
            if f.active:
                ax.axvline(f.start_s, color="k", ls=":", lw=1.0, label="fault start")
            if s.detected:
                ax.axvline(s.detection_s, color="m", lw=1.0, label="detection")
            ax.set_ylabel(f"e [{RESIDUAL_UNITS[c]}]")
            top = max(2.0 * s.threshold, np.nanpercentile(out.e, 99.5) * 1.1)
            ax.set_ylim(0.0, top)
            ax.legend(loc="upper left", fontsize=7)
        sensor = f.sensor if f.active else "tau_sea"
        ax = axes[-1]
        ax.plot(r.samples.t, r.samples.measured[sensor], lw=0.8, label=f"{sensor} reading")
        if sensor in r.samples.true:
            ax.plot(r.samples.t, r.samples.true[sensor], lw=0.8, ls="--", label=f"{sensor} true")
        if f.active:
            ax.axvline(f.start_s, color="k", ls=":", lw=1.0)
        ax.set_ylabel(f"{sensor} [{UNITS[sensor]}]")
        ax.set_xlabel("t [s]")
        ax.legend(loc="upper left", fontsize=7)
        title = f"{r.scenario.name}: " + (f"{f.sensor} {f.kind} from {f.start_s:g} s"
                                          if f.active else "no fault")
        if any(s.detected for s in r.summary.values()):
            title += (f"; isolated: {describe_suspects(r.suspects)}"
                      + (f" at {r.isolated_s:.3f} s" if r.suspects else ""))
        paths.append(_save(fig, title, out_dir / f"{r.scenario.name}.png"))
    return paths


def plot_analysis(envelopes, reports, out_dir) -> list:
    """
    Write one PNG per joint of an analysis and return the paths written.

    Each shows every constraint's filtered residual and threshold, with the detection marked,
    drawn from their min/max envelope per time column (:mod:`~..analysis.envelope`): a band
    from the least to the largest value in each column, so every peak shows however long the
    recording.

    Parameters
    ----------
    envelopes : dict
        joint -> :class:`~..analysis.envelope.Envelope` of ``e:<constraint>`` and
        ``limit:<constraint>`` (:attr:`~..analysis.analyze.Analysis.envelopes`).
    reports : list of ConstraintReport
        The analysis' reports.
    out_dir : path-like
        Created if missing.

    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for joint, env in envelopes.items():
        t, lo, hi = env.columns()
        if not t.size:
            continue
        mine = {r.constraint: r for r in reports if r.joint == joint}
        fig, axes = plt.subplots(len(mine), 1, figsize=(8, 2.2 * len(mine)), sharex=True,
                                 squeeze=False)
        t0 = env.t0
        for ax, (c, rep) in zip(axes[:, 0], mine.items()):
            ax.fill_between(t - t0, lo[f"e:{c}"], hi[f"e:{c}"], step="mid", lw=0.8,
                            color="C0", label=f"filtered residual e ({c})")
            ax.step(t - t0, hi[f"limit:{c}"], where="mid", color="r", ls="--", lw=1.0,
                    label="threshold")
            if rep.fault:
                ax.axvline(rep.detection_s - t0, color="m", lw=1.0, label="detection")
            ax.set_ylabel(f"e [{RESIDUAL_UNITS[c]}]")
            ax.legend(loc="upper left", fontsize=7)
        axes[-1, 0].set_xlabel(f"t - {t0:.3f} [s]")
        title = joint + (f": isolated {describe_suspects(next(iter(mine.values())).suspects)}"
                         if any(r.fault for r in mine.values()) else "")
        paths.append(_save(fig, title, out_dir / f"{joint}.png"))
    return paths


def _save(fig, title: str, path: Path) -> Path:
    import matplotlib.pyplot as plt

    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
