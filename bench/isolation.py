"""
Isolation by seeded Monte Carlo: how often the faulty sensor is named, alone, and how soon.

The trials of bench/detection.py (config/paper_simulator.yaml; each trial with its own seed, a
random trajectory, load and sensor noise; every sensor x fault kind over a range of sizes,
the fault from a random time in 4-6 s of 8 s), monitored with latching on by three
configurations: the paper's; calibrated (``calibrate`` on 60 s of one healthy trajectory);
and calibrated with the motor-side dynamics (``motor_dynamics``) enabled too. Nothing is
tuned on these trials or the healthy hours, which only evaluate.

Per trial, the isolation at the end (:mod:`sea_diagnostics.core.isolation`):

* **alone**: the faulty sensor is the only suspect;
* **ambiguous**: several suspects, the faulty one among them;
* **wrong**: suspects that leave the faulty sensor out;
* **none**: no single sensor explains it (no suspect while a fault is raised).

A trial whose monitor raised a fault before the fault's start (a false alarm) is left out
of these classes, and counted. Time to isolate: from the first fault raised after the start
to the sample from which the faulty sensor was the only suspect. A size is at least twice the
detection limit when it is at least twice the smallest size of its kind that every trial of
that configuration detected. Healthy: ``--hours`` of healthy runs with latching on; any
suspect named counts.

Run: .venv/bin/python bench/isolation.py [--quick] [--trials 20] [--hours 2]
"""
import argparse
import math
import sys
import time

import numpy as np

from _common import calibrated_monitor, paper_configs, random_joint
from detection import TRIAL_S, cases
from sea_diagnostics.core.isolation import IsolationOutput, summarise
from sea_diagnostics.core.monitor import JointMonitor
from sea_diagnostics.core.signals import SENSORS
from sea_diagnostics.sim.faults import FaultSpec
from sea_diagnostics.sim.simulation import BatchSimulation

CLASSES = ("alone", "ambiguous", "wrong", "none")
HEALTHY_S = 95.0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--trials", type=int, default=20, help="trials per fault case")
    ap.add_argument("--hours", type=float, default=2.0, help="healthy time")
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--quick", action="store_true", help="1 trial per case, 0.02 h healthy")
    ap.add_argument("--out", help="also write the tables to this markdown file")
    ap.add_argument("--details", help="write every trial not isolated alone to this file")
    ap.add_argument("--evaluation", choices=("cusum", "both"),
                    help="instead of the paper's configuration and motor_dynamics: the "
                         "calibrated one against the same with this evaluation")
    args = ap.parse_args()
    if args.quick:
        args.trials, args.hours = 1, 0.02
    text = run(args.trials, args.hours, args.seed, args.details, args.evaluation)
    print(text)
    if args.out:
        with open(args.out, "w", encoding="utf-8") as f:
            f.write(text + "\n")
    return 0


def simulate(joints, seeds, monitors, duration_s, starts, chunk=1000):
    """
    Simulate and monitor with latching on; per configuration and member, what isolation said.

    Returns
    -------
    list of list of dict
        ``[config][member]``: ``detected_s`` (first fault raised at or after its start, NaN
        when none), ``early`` (a fault raised before it), ``suspects``, ``since_s``.

    """
    sim = BatchSimulation(joints, seeds)
    mons = [[JointMonitor(cfg.joints[0], cfg.settings) for _ in joints] for cfg in monitors]
    t_parts = [[] for _ in joints]
    iso = [[[] for _ in joints] for _ in monitors]
    first = np.full((len(monitors), len(joints)), np.nan)
    early = np.zeros((len(monitors), len(joints)), dtype=bool)
    n = int(round(duration_s * 1000.0))
    for done in range(0, n, chunk):
        pieces = sim.advance(min(chunk, n - done))
        for j, piece in enumerate(pieces):
            t_parts[j].append(piece.t)
        for c, row in enumerate(mons):
            for j, (jm, piece) in enumerate(zip(row, pieces)):
                out = jm.process(piece.t, piece.measured)
                iso[c][j].append(jm.isolation)
                raised = np.logical_or.reduce([o.fault for o in out.values()])
                before = piece.t < starts[j]
                early[c, j] |= bool(np.any(raised & before))
                after = np.flatnonzero(raised & ~before)
                if after.size and math.isnan(first[c, j]):
                    first[c, j] = piece.t[after[0]]
    result = []
    for c, row in enumerate(mons):
        result.append([])
        for j, jm in enumerate(row):
            t = np.concatenate(t_parts[j])
            suspects, since = summarise(t, IsolationOutput.concatenate(iso[c][j]),
                                        jm.isolator.signals)
            result[c].append({"detected_s": first[c, j], "early": bool(early[c, j]),
                              "suspects": suspects, "since_s": since,
                              "evidence": {s: (e.rejected_s, e.by, round(e.worst, 3))
                                           for s, e in jm.isolator.evidence.items()}})
    return result


def classify(sensor: str, r: dict) -> str:
    """Return the class of one trial: :data:`CLASSES`, ``missed`` or ``early``."""
    if r["early"]:
        return "early"  # a false alarm before the fault: its isolation is not the fault's
    if math.isnan(r["detected_s"]):
        return "missed"
    s = r["suspects"]
    if not s:
        return "none"
    if sensor not in s:
        return "wrong"
    return "alone" if s == (sensor,) else "ambiguous"


def run(trials: int, hours: float, seed: int, details=None, evaluation=None) -> str:
    t0 = time.perf_counter()
    sim, paper = paper_configs()
    # Calibrated from the same 60 s of one healthy trajectory; nothing is tuned on the trials.
    if evaluation:
        monitors = [calibrated_monitor(), calibrated_monitor(evaluation=evaluation)]
        labels = ["calibrated", f"calibrated, evaluation {evaluation}"]
    else:
        monitors = [paper, calibrated_monitor(),
                    calibrated_monitor(constraints=paper.joints[0].constraints
                                       + ("motor_dynamics",))]
        labels = ["paper", "calibrated", "calibrated + motor_dynamics"]
    base = sim.joints[0]
    base_noise = {s: base.sensors[s].noise_std for s in SENSORS}
    rng = np.random.default_rng(seed)
    root = np.random.SeedSequence(seed + 1)  # not the detection bench's streams

    members = max(1, int(math.ceil(hours * 3600.0 / (HEALTHY_S - 3.0))))
    healthy = simulate([random_joint(base, rng, FaultSpec()) for _ in range(members)],
                       root.spawn(members), monitors, HEALTHY_S, [math.inf] * members)
    healthy_h = members * (HEALTHY_S - 3.0) / 3600.0

    all_cases = cases(base_noise)
    joints, starts, index = [], [], []
    for ci, (sensor, kind, mag, _) in enumerate(all_cases):
        for _ in range(trials):
            start = float(rng.uniform(4.0, 6.0))
            joints.append(random_joint(base, rng, FaultSpec(sensor, kind, start, mag)))
            starts.append(start)
            index.append(ci)
    trials_out = simulate(joints, root.spawn(len(joints)), monitors, TRIAL_S, starts)
    index, starts = np.array(index), np.array(starts)

    lines = [f"Monte Carlo: {len(joints)} fault trials ({trials} per case, {TRIAL_S:g} s, "
             f"fault from 4-6 s) and {healthy_h:.2f} h of healthy runs ({members} runs of "
             f"{HEALTHY_S:g} s), seed {seed}; {time.perf_counter() - t0:.0f} s.", ""]
    lines += ["| configuration | healthy runs naming a suspect | healthy runs with a fault "
              "raised |", "|---|---|---|"]
    for c, lab in enumerate(labels):
        named = sum(1 for r in healthy[c] if r["suspects"])
        raised = sum(1 for r in healthy[c] if r["early"])
        lines.append(f"| {lab} | {named} of {members} | {raised} of {members} |")
    head = "| sensor | fault | size | " + " | ".join(
        f"{lab}: detected / alone / ambiguous / wrong / none | {lab}: time to isolate "
        f"median / p95 [ms]" for lab in labels) + " |"
    lines += ["", head, "|---|---|---|" + "---|---|" * len(labels)]
    # The detection limit per configuration, sensor and kind: the smallest size every trial
    # detected (sizes as the grid gives them; for gains |1 - g|).
    limit = {}
    stats = {}
    early_total = [0] * len(labels)
    for ci, (sensor, kind, mag, label) in enumerate(all_cases):
        sel = np.flatnonzero(index == ci)
        cells = []
        for c, lab in enumerate(labels):
            cls = [classify(sensor, trials_out[c][k]) for k in sel]
            counts = {k: cls.count(k) for k in CLASSES}
            detected = len(cls) - cls.count("missed") - cls.count("early")
            early_total[c] += cls.count("early")
            size = abs(1.0 - mag) if kind == "gain" else abs(mag)
            if detected == len(cls) - cls.count("early") and detected \
                    and kind in ("bias", "drift", "gain", "noise"):
                key = (c, sensor, kind)
                limit[key] = min(limit.get(key, math.inf), size)
            stats[(c, ci)] = (counts, detected, len(cls), size)
            delays = [(trials_out[c][k]["since_s"] - trials_out[c][k]["detected_s"]) * 1e3
                      for k, x in zip(sel, cls) if x == "alone"]
            cells.append(f"{detected} / " + " / ".join(str(counts[k]) for k in CLASSES))
            cells.append(f"{np.median(delays):.0f} / {np.percentile(delays, 95):.0f}"
                         if delays else "-")
        lines.append(f"| {sensor} | {kind} | {label} | " + " | ".join(cells) + " |")
    if details:
        with open(details, "w", encoding="utf-8") as f:
            for c, lab in enumerate(labels):
                for k, ci in enumerate(index):
                    sensor, kind, mag, label = all_cases[ci]
                    r = trials_out[c][k]
                    cls = classify(sensor, r)
                    if cls not in ("alone", "missed", "early"):
                        f.write(f"{lab} | {sensor} {kind} {label} start {starts[k]:.3f} | "
                                f"{cls} {r['suspects']} detected {r['detected_s']:.3f} | "
                                f"{r['evidence']}\n")
    lines += ["", "Trials left out because a false alarm came before the fault: "
              + ", ".join(f"{lab} {n}" for lab, n in zip(labels, early_total)) + "."]
    lines += ["", "At sizes at least twice the detection limit (stuck and dropout: every "
                  "size), of the detected trials:", "",
              "| configuration | trials | alone | ambiguous | wrong | none | cases under "
              "95 % alone |", "|---|---|---|---|---|---|---|"]
    for c, lab in enumerate(labels):
        tot = dict.fromkeys(CLASSES, 0)
        weak = []
        for ci, (sensor, kind, mag, label) in enumerate(all_cases):
            counts, detected, n_trials, size = stats[(c, ci)]
            lim = limit.get((c, sensor, kind))
            if kind in ("stuck", "dropout") or (lim is not None and size >= 2.0 * lim):
                for k in CLASSES:
                    tot[k] += counts[k]
                if detected and counts["alone"] < 0.95 * detected:
                    weak.append(f"{sensor} {kind} {label} ({counts['alone']}/{detected})")
        n = sum(tot.values())
        lines.append(f"| {lab} | {n} | " + " | ".join(
            f"{tot[k]} ({100.0 * tot[k] / n:.1f} %)" if n else "0" for k in CLASSES)
            + f" | {'; '.join(weak) or 'none'} |")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
