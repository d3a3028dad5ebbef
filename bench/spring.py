"""
The spring characteristic against the linear K_eq (issue 15): thresholds and detection limits.

Two plants: the paper's (eq. (15), whose K2 term is below the noise here) and a curved one,
the paper's with ``plant.spring_terms`` c_2 = -2e5 N·m/rad², c_3 = 1e7 N·m/rad³ added (a
spring some 17 % softer at 8 mrad than at zero). For each, ``calibrate`` fits 120 s of one
healthy run (seed ``--seed``, the calibration set; ``--fix inductance``) twice: with the
characteristic chosen by held-out error (the default) and with the linear ``K_eq``
(``--spring-degree 1``). Then, on other runs (random trajectories, loads and noise; seeds
from ``--seed`` + 100, the evaluation set, never seen by the calibration): the false alarms
of the torsional constraint over ``--hours`` of healthy operation, the least threshold with
none there (its peak filtered residual), and, over ``--trials`` fault trials per size (a
``tau_sea`` bias from 4-6 s), the least size the torsional constraint detects in every trial.

A third case calibrates the curved plant on a run at 20 N·m of gravity load, lighter than any
evaluation joint's (25-45 N·m), so that their deflections leave the range it was fitted over:
the characteristic as written (``spring.range_rad``: outside it the residual is evaluated
less the extrapolation's band) against the same with the range taken out (the polynomial
extrapolated silently), and the linear ``K_eq``.

Run: .venv/bin/python bench/spring.py [--hours 1] [--trials 8] [--seed 6101]
"""
import argparse
import contextlib
import dataclasses
import io
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from _common import CONFIG, cli, paper_configs, random_joint, run_batch
from sea_diagnostics.core.params import MonitorConfig
from sea_diagnostics.io.param_files import load_node_parameters
from sea_diagnostics.sim.faults import FaultSpec

CURVED = (-2.0e5, 1.0e7)
SIZES = (0.1, 0.2, 0.3, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0)  # tau_sea bias [N·m]
TRIAL_S, HEALTHY_S = 8.0, 120.0
LIGHT = 20.0  # [N·m]: a calibration run lighter than every evaluation joint (25-45 N·m)


def calibrated(terms, seed: int, tmp: Path, gravity_torque=None) -> dict:
    """
    Return {label: MonitorConfig} calibrated on 120 s of the plant with ``terms``.

    With ``gravity_torque``, the calibration run holds that load instead of the plant's, and
    the characteristic is given twice: as written (with ``spring.range_rad``) and with the
    range taken out (extrapolated silently).
    """
    doc = yaml.safe_load((CONFIG / "paper_simulator.yaml").read_text(encoding="utf-8"))
    plant = doc["sea_simulator"]["ros__parameters"]["sea_joint"]["plant"]
    plant["spring_terms"] = list(terms)
    if gravity_torque is not None:
        plant["gravity_torque"] = gravity_torque
    sim, rec = tmp / "sim.yaml", tmp / "healthy.mcap"
    sim.write_text(yaml.safe_dump(doc), encoding="utf-8")
    out = {}
    with contextlib.redirect_stdout(io.StringIO()):
        if cli(["record", str(rec), "--params", str(sim), "--duration-s", "120",
                "--seed", str(seed)]) != 0:
            raise RuntimeError("record failed")
        for label, extra in (("characteristic", []), ("linear K_eq", ["--spring-degree", "1"])):
            path = tmp / f"{len(out)}.yaml"
            if cli(["calibrate", str(rec), "--out", str(path), "--fix", "inductance",
                    *extra]) != 0:
                raise RuntimeError("calibrate failed")
            out[label] = MonitorConfig.from_mapping(load_node_parameters(path, "sea_monitor"))
    if gravity_torque is not None:
        m = out["characteristic"]
        out = {"characteristic, range written": m,
               "characteristic, range taken out": dataclasses.replace(m, joints=(
                   dataclasses.replace(m.joints[0], spring_range_rad=()),)),
               "linear K_eq": out["linear K_eq"]}
    return out


def evaluate(base, monitors: dict, hours: float, trials: int, seed: int,
             healthy_s: float = HEALTHY_S, sizes=SIZES) -> list:
    """Return a table row per monitor: thresholds, false alarms, least clean threshold, limit."""
    rng = np.random.default_rng(seed)
    root = np.random.SeedSequence(seed)
    mons = list(monitors.values())
    k = mons[0].joints[0].constraints.index("torsional_spring")
    members = max(1, int(math.ceil(hours * 3600.0 / (healthy_s - 3.0))))
    joints = [random_joint(base, rng, FaultSpec()) for _ in range(members)]
    _, fa, peak, counted_s = run_batch(joints, root.spawn(members), mons, healthy_s,
                                       [math.inf] * members)
    healthy_h = members * counted_s / 3600.0
    joints, starts, given = [], [], sizes
    sizes = []
    for size in given:
        for _ in range(trials):
            start = float(rng.uniform(4.0, 6.0))
            joints.append(random_joint(base, rng, FaultSpec("tau_sea", "bias", start, size)))
            starts.append(start)
            sizes.append(size)
    first, _, _, _ = run_batch(joints, root.spawn(len(joints)), mons, TRIAL_S, starts)
    sizes, starts = np.array(sizes), np.array(starts)
    rows = []
    for c, (label, m) in enumerate(monitors.items()):
        j = m.joints[0]
        threshold = j.thresholds["torsional_spring"]
        detected = np.isfinite(first[c, :, k]) & (first[c, :, k] - starts <= 2.0)
        limit = math.nan  # the least size from which on every size is detected every time
        for s in reversed(given):
            if not detected[sizes == s].all():
                break
            limit = s
        terms = ", ".join(f"{t:.4g}" for t in j.spring_terms) or "-"
        rows.append(f"| {label} | {j.k_eq:.5g}; {terms} | {threshold:.4g} | "
                    f"{int(fa[c, :, k].sum())} in {healthy_h:.2f} h | "
                    f"{peak[c, :, k].max() * threshold:.4g} | {limit:g} |")
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--hours", type=float, default=1.0, help="healthy time per plant [h]")
    ap.add_argument("--trials", type=int, default=8, help="fault trials per size")
    ap.add_argument("--seed", type=int, default=6101, help="the calibration run's seed")
    ap.add_argument("--quick", action="store_true", help="20 s healthy, 1 trial of 2 sizes")
    args = ap.parse_args()
    hours, trials = (20.0 / 3600.0, 1) if args.quick else (args.hours, args.trials)
    short = dict(healthy_s=20.0, sizes=(0.5, 2.0)) if args.quick else {}
    t0 = time.perf_counter()
    sim, _ = paper_configs()
    lines = ["| plant | calibration | K_eq [N·m/rad]; spring.terms | torsional threshold [N·m] "
             "| false alarms (evaluation set) | least threshold with none [N·m] | `tau_sea` "
             "bias detected in every trial from [N·m] |", "|---|---|---|---|---|---|---|"]
    for plant, terms, load in (("paper, eq. (15)", (), None), ("curved", CURVED, None),
                               (f"curved, calibrated at {LIGHT:g} N·m", CURVED, LIGHT)):
        base = sim.joints[0]
        base = dataclasses.replace(base, plant=dataclasses.replace(base.plant,
                                                                   spring_terms=terms))
        with tempfile.TemporaryDirectory() as tmp:
            monitors = calibrated(terms, args.seed, Path(tmp), load)
        for row in evaluate(base, monitors, hours, trials, args.seed + 100, **short):
            lines.append(f"| {plant} {row}")
    lines += ["", f"Calibrated on 120 s of one run (seed {args.seed}, the calibration set); "
                  f"evaluated on {hours:.3g} h of healthy runs and {trials} trials per bias size "
                  f"(sizes {', '.join(f'{s:g}' for s in short.get('sizes', SIZES))} N·m, 8 s, "
                  f"bias from 4-6 s, "
                  f"detected within 2 s) of other random joints, seeds from {args.seed + 100} "
                  f"(the evaluation set); {time.perf_counter() - t0:.0f} s."]
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
