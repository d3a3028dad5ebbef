"""
The real-data path on the Kinova Gen3 log (issue 10, item 6): fit, thresholds, alarms, limits.

``../shared/data/kinova_gen3/joint_4_trapez.csv`` (or the copy of its joint-4 columns in
test/data/), read with config/kinova_gen3_layout.yaml, joint 4 as a rigid joint
(config/kinova_gen3_monitor.yaml), split by time into three parts that never overlap:

1. **fit** (the first half): ``calibrate`` identifies K_T (G_r given), J, B and F_c;
2. **thresholds** (the next quarter): ``calibrate`` sets the threshold from it (its held-out
   part: the fit part plus this one, held-out fraction 1/3);
3. **evaluation** (the last quarter): the calibrated monitor runs over the whole log (so that
   its filters are warm) and only this part is scored: false alarms, and the smallest constant
   bias on ``tau_sea`` and on ``i_m``, injected from the evaluation part's start, that raises a
   fault there (bisection, either sign).

Caution: the log's ``Torque4`` is the controller's model torque of the commanded motion, not a
sensor reading (docs/calibration.md, Real data): these figures test the current against a model
torque. Run: .venv/bin/python bench/kinova.py
"""
import argparse
import dataclasses
import math
import sys

import numpy as np

from _common import CONFIG, ROOT
from sea_diagnostics.analysis.calibrate import CalibrationOptions, calibrate
from sea_diagnostics.core.monitor import JointMonitor
from sea_diagnostics.core.params import MonitorConfig
from sea_diagnostics.io.layouts import load_layout, read_with_layout
from sea_diagnostics.io.param_files import load_node_parameters
from sea_diagnostics.io.recording import JointRecord, Recording

SHARED = ROOT.parent / "shared" / "data" / "kinova_gen3" / "joint_4_trapez.csv"
EXCERPT = ROOT / "test" / "data" / "kinova_gen3_joint_4.csv"
JOINT = "joint_4"


def faults_in(monitor_config, record, start, bias=None):
    """Fault samples of joint_dynamics from index ``start`` on, with ``bias`` from there."""
    signals = dict(record.signals)
    if bias is not None:
        signal, size = bias
        signals[signal] = signals[signal].copy()
        signals[signal][start:] += size
    jm = JointMonitor(monitor_config.joints[0], dataclasses.replace(
        monitor_config.settings, latch_faults=False))
    out = jm.process(record.t, signals)["joint_dynamics"]
    return out, int(np.count_nonzero(np.diff(out.fault[start:].astype(np.int8)) > 0)
                    + out.fault[start])


def smallest_bias(monitor_config, record, start, signal, sign, high, tol=0.01):
    """Smallest |bias| of ``sign`` on ``signal`` that raises a fault in the evaluation part."""
    def detected(size):
        return faults_in(monitor_config, record, start, (signal, sign * size))[1] > 0
    if not detected(high):
        return math.inf
    lo = 0.0
    while high - lo > tol * high:
        mid = 0.5 * (lo + high)
        lo, high = (lo, mid) if detected(mid) else (mid, high)
    return high


def run(path) -> str:
    layout = load_layout(CONFIG / "kinova_gen3_layout.yaml")
    full = read_with_layout(path, layout).joints[JOINT]
    n = full.t.size
    cal_end, eval_start = int(0.75 * n), int(0.75 * n)
    calib = Recording({JOINT: JointRecord(full.t[:cal_end],
                                          {k: v[:cal_end] for k, v in full.signals.items()})})
    flat = load_node_parameters(CONFIG / "kinova_gen3_monitor.yaml", "sea_monitor")
    prior = MonitorConfig.from_mapping(flat)
    options = CalibrationOptions(holdout_fraction=1.0 / 3.0, min_fit_s=2.0, min_heldout_s=1.0)
    (res,) = calibrate([(str(path), calib)], prior, options)
    config = dataclasses.replace(prior, joints=(res.joint,))
    fit = res.fits["joint_dynamics"]
    choice = res.thresholds["joint_dynamics"]
    out, false_alarms = faults_in(config, full, eval_start)
    peak_eval = float(np.nanmax(out.e[eval_start:]))
    lines = [
        f"Kinova Gen3 joint 4, {path.name}: {n} samples at 1 kHz ({n / 1000:.2f} s). Fit on "
        f"0-{0.5 * n / 1000:.2f} s, thresholds from {0.5 * n / 1000:.2f}-{cal_end / 1000:.2f} "
        f"s, evaluation on {eval_start / 1000:.2f}-{n / 1000:.2f} s.", "",
        "| parameter | given | identified | status |", "|---|---|---|---|"]
    for p, e in fit.estimates.items():
        status = e.kept or ("fixed" if e.fixed else f"± {e.ci95:.3g} (95 %)")
        lines.append(f"| {p} | {getattr(prior.joints[0], p):g} | {e.value:.6g} | {status} |")
    lines += ["", "| figure | value |", "|---|---|",
              f"| fit RMS (filtered residual, fit part) | {fit.rms:.3f} N·m |",
              f"| fit R² | {fit.r2:.4f} |",
              f"| monitor residual RMS, threshold part over fit part | "
              f"{res.heldout_ratio['joint_dynamics']:.2f} (refused above 5) |",
              f"| held-out peak of e (threshold part) | {choice.peak:.3f} N·m |",
              f"| threshold | {res.joint.thresholds['joint_dynamics']:.3f} N·m |",
              f"| peak of e on the evaluation part | {peak_eval:.3f} N·m |",
              f"| false alarms on the evaluation part | {false_alarms} |"]
    for signal, unit, high in (("tau_sea", "N·m", 50.0), ("i_m", "A", 5.0)):
        for sign in (+1, -1):
            b = smallest_bias(config, full, eval_start, signal, sign, high)
            lines.append(f"| smallest {'+' if sign > 0 else '-'}bias on {signal} detected in "
                         f"the evaluation part | {b:.3g} {unit} |")
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument("--log", help="the Kinova log (default: ../shared/data, else the "
                                      "excerpt in test/data)")
    args = parser.parse_args()
    path = args.log or (SHARED if SHARED.exists() else EXCERPT)
    from pathlib import Path
    print(run(Path(path)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
