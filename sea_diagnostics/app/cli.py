"""
The ``sea-diagnostics`` command line tool.

Subcommands: ``demo``, ``record`` (a simulated recording), ``analyze`` (the monitor's pipeline
over a recording), ``calibrate`` (model parameters and thresholds from healthy recordings).

``demo``
    Runs the paper's scenarios (``config/paper_scenarios.yaml``): the ``simulator`` and
    ``monitor`` nodes as two processes, as ``ros2 run`` starts them (``--offline``: through the
    core in this process), prints a table of detections and writes one figure per scenario.

A user's mistake (a bad parameter, a missing file) prints ``error: ...`` and exits with 2.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..analysis.identify import IdentificationError
from ..core.params import MonitorConfig
from ..core.resample import RESAMPLE_MODES
from ..core.validation import ParameterError
from ..io.package_files import PackageFileError, config_dir
from ..io.param_files import (MONITOR_NODE, SIMULATOR_NODE, load_monitor_config,
                              load_node_parameters, load_simulation_config)
from ..io.recording import RecordingError
from ..io.sample_store import StoreError, scratch_folder
from ..sim.simulation import SimulationConfig

__all__ = ["build_parser", "main"]


def _demo(args) -> int:
    from ..analysis.scenarios import load_scenarios, run_scenario
    from ..core.isolation import describe_suspects
    from .report import format_table, write_figures

    cfg = Path(args.config_dir) if args.config_dir else config_dir()
    monitor = load_monitor_config(cfg / "paper_monitor.yaml")
    simulator = load_simulation_config(cfg / "paper_simulator.yaml")
    duration, scenarios = load_scenarios(cfg / "paper_scenarios.yaml")
    if args.offline:
        results = [run_scenario(s, simulator, monitor, duration) for s in scenarios]
    else:
        from ..nodes.demo import run_all  # imports rclpy
        print(f"running {len(scenarios)} scenarios of {duration:g} s through the monitor and "
              f"simulator nodes, two at a time ...", flush=True)
        results = run_all(scenarios, cfg, duration)
    print(format_table(results))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "detections.md").write_text(format_table(results) + "\n", encoding="utf-8")
    for path in write_figures(results, out):
        print(f"wrote {path}")
    failures = [f"{r.scenario.name}: {c} {'missed' if c in r.scenario.expect else 'false alarm'}"
                for r in results for c, s in r.summary.items()
                if s.detected != (c in r.scenario.expect)]
    failures += [f"{r.scenario.name}: isolated {describe_suspects(r.suspects)}, not "
                 f"{r.scenario.fault.sensor}" for r in results
                 if r.scenario.expect and r.suspects != (r.scenario.fault.sensor,)]
    for line in failures:
        print(f"unexpected: {line}", file=sys.stderr)
    return 1 if failures else 0


def _write_atomically(out: Path, write) -> None:
    """
    Write ``out`` with ``write(path)`` so that a failure leaves no output file.

    ``write`` writes a temporary file next to ``out``, which is then renamed to ``out``.
    """
    import os

    tmp = out.with_name(out.name + ".partial")
    try:
        write(tmp)
        os.replace(tmp, out)
    except OSError as exc:
        raise ParameterError(f"{out}: cannot write: {exc.strerror}") from None
    finally:
        if tmp.is_file():
            tmp.unlink()


def _record(args) -> int:
    import dataclasses

    from ..io.formats import FORMATS, write_recording
    from ..io.recording import JointRecord, Recording
    from ..sim.faults import FaultSpec
    from ..sim.simulation import Simulation

    out = Path(args.out)
    if out.suffix.lower() not in FORMATS:
        raise ParameterError(f"{out}: the output must end in .mcap or .csv")
    params = load_node_parameters(Path(args.params) if args.params else
                                  config_dir() / "paper_simulator.yaml", SIMULATOR_NODE)
    if args.seed is not None:
        params["seed"] = args.seed
    config = SimulationConfig.from_mapping(params)
    if args.fault_sensor:
        fault = FaultSpec.from_mapping({"sensor": args.fault_sensor, "kind": args.fault_kind,
                                        "start_s": args.fault_start_s,
                                        "magnitude": args.fault_magnitude}, "--fault-")
        config = dataclasses.replace(config, joints=tuple(
            dataclasses.replace(j, fault=fault) for j in config.joints))
    chunks = Simulation(config).run(args.duration_s)
    rec = Recording({name: JointRecord(t=args.stamp_origin_s + c.t, signals=c.measured)
                     for name, c in chunks.items()})
    _write_atomically(out, lambda path: write_recording(path, rec, suffix=out.suffix))
    n = next(iter(rec.joints.values())).t.size
    print(f"wrote {out}: {len(rec.joints)} joints x {n} samples")
    return 0


def _spill_one(path, blocks, config, folder, key, resample) -> tuple:
    """
    Read one recording into the store in ``folder``: ``(Spilled, the reader's notes)``.

    A task of :class:`~.parallel.Runner`, so that recordings are read in parallel.
    """
    from ..analysis.spill import spill

    notes = []
    return spill(path, blocks(path, notes), config, folder, key, resample), notes


def _runner(args):
    from .parallel import Runner
    return Runner(jobs=args.jobs, scheduler=args.scheduler)


def _blocks(args):
    """Return a picklable function ``f(path, notes)`` giving a recording's blocks."""
    if not args.layout:
        from ..io.formats import iter_recording
        return iter_recording
    import functools

    from ..io.layouts import load_layout
    return functools.partial(_layout_blocks, layout=load_layout(args.layout))


def _layout_blocks(path, notes, layout):
    from ..io.layouts import iter_with_layout
    return iter_with_layout(path, layout)


PLOT_COLUMNS = 1000
"""Time columns of an analysis figure's envelope (its axes are about 800 pixels wide)."""


def _analyze_one(path, blocks, config, plots, resample="auto") -> tuple:
    """
    Analyse one recording: ``(text, exit code)``; a bad input is reported, not raised.

    A task of :class:`~.parallel.Runner`, so that recordings run in parallel. The recording
    is read block by block (bounded memory); one whose reading fails part way is reported
    for what was read, marked incomplete, exit code 2.
    """
    from ..analysis.analyze import analyze_blocks, format_reports

    notes = []
    try:
        done = analyze_blocks(blocks(path, notes), config, source=str(path),
                              resample=resample, columns=PLOT_COLUMNS if plots else 0,
                              notes=notes)
    except (ParameterError, RecordingError) as exc:
        return f"error: {exc}", 2
    lines = [*(f"resampled: {x}" if "resampled onto" in x else f"note: {x}"
               for x in done.notes), *([""] if done.notes else []),
             format_reports(done.reports)]
    if plots:
        from .report import plot_analysis
        lines += [f"wrote {p}" for p in plot_analysis(done.envelopes, done.reports,
                                                      Path(plots))]
    faults = [r for r in done.reports if r.fault]
    lines.append(f"{len(faults)} of {len(done.reports)} constraints raised a fault" if faults
                 else "healthy: no constraint raised a fault")
    if done.incomplete:
        lines += ["", f"INCOMPLETE: {done.incomplete}", "analysed: " + "; ".join(
            f"{j} {n} samples" + (f", {a:.3f} to {b:.3f} s" if n else "")
            for j, (n, a, b) in done.analysed.items())]
        return "\n".join(lines), 2
    return "\n".join(lines), 1 if faults else 0


def _damage(text: str) -> str:
    """Return the error of an analysis' ``INCOMPLETE:`` line (:func:`_analyze_one`), or ""."""
    return text.split("\nINCOMPLETE: ")[1].split("\n")[0] if "\nINCOMPLETE: " in text else ""


def _analyze(args) -> int:
    config = load_monitor_config(args.params)
    paths = args.recordings
    plots = [None] * len(paths) if not args.plots else (
        [args.plots] if len(paths) == 1 else [str(Path(args.plots) / Path(p).stem)
                                              for p in paths])
    with _runner(args) as runner:
        done = runner.map(_analyze_one, paths, [_blocks(args)] * len(paths),
                          [config] * len(paths), plots, [args.resample] * len(paths),
                          label="recordings")
    if len(paths) == 1:
        text, code = done[0]
        print(text, file=sys.stderr if text.startswith("error: ") else sys.stdout)
        if _damage(text):
            print(f"error: {_damage(text)}", file=sys.stderr)
        return code
    for path, (text, _) in zip(paths, done):
        print(f"### {path}\n\n{text}\n")
        if _damage(text):
            print(f"error: {_damage(text)}", file=sys.stderr)
    codes = [code for _, code in done]
    partial = sum(bool(_damage(text)) for text, _ in done)
    print(f"{len(paths)} recordings: {codes.count(0)} healthy, {codes.count(1)} with a fault, "
          f"{codes.count(2) - partial} not analysed (bad input)"
          + (f", {partial} analysed only up to damage in the file" if partial else ""))
    return max(codes)


def _calibrate(args) -> int:
    from ..analysis.calibrate import (CalibrationOptions, calibrate_spilled,
                                      calibrated_parameters, format_calibration)
    from ..io.param_files import dump_node_parameters

    out = Path(args.out)
    params_path = Path(args.params) if args.params else config_dir() / "paper_monitor.yaml"
    flat = load_node_parameters(params_path, MONITOR_NODE)
    config = MonitorConfig.from_mapping(flat)
    fixed = tuple(p.strip() for group in args.fix or [] for p in group.split(",") if p.strip())
    options = CalibrationOptions(
        identification_cutoff_hz=args.identification_cutoff_hz,
        holdout_fraction=args.holdout_fraction, false_alarms_per_hour=args.false_alarms_per_hour,
        margin=args.margin, max_relative_ci=args.max_relative_ci, fixed=fixed,
        strict=args.strict, friction=args.friction, backlash=args.backlash,
        spring_degree=0 if args.spring_degree == "auto" else int(args.spring_degree),
        ripple_cycles_per_rev=args.ripple_cycles_per_rev, scaled=args.scaled_thresholds,
        min_fit_s=args.min_fit_s, min_heldout_s=args.min_heldout_s, split=args.split,
        min_r2=args.min_r2, max_heldout_ratio=args.max_heldout_ratio,
        frozen=not args.no_frozen, frozen_within_s=args.frozen_within_s,
        evaluation=args.evaluation,
        cusum_order=args.cusum_order, cusum_drift=args.cusum_drift, resample=args.resample)
    paths = [str(p) for p in args.recordings]
    options.validate(config.settings.sample_rate_hz)
    n = len(paths)
    with _runner(args) as runner, scratch_folder() as tmp:
        # Each recording is read once into the store (in parallel on this machine: a
        # cluster's workers may not see its disk), each joint calibrated from it.
        reading = (lambda fn, *it: list(map(fn, *it))) if runner.remote else \
            (lambda fn, *it: runner.map(fn, *it, label="reading"))
        done = reading(_spill_one, paths, [_blocks(args)] * n, [config] * n, [tmp] * n,
                       [f"r{k}" for k in range(n)], [args.resample] * n)
        for _, notes in done:
            for line in notes:
                print(f"note: {line}")
        results = calibrate_spilled([s for s, _ in done], config, options,
                                    map_fn=lambda fn, *it: runner.map(fn, *it, label="joints"),
                                    ship=runner.remote)
    table = format_calibration(results, options)
    print(table)
    new = calibrated_parameters(flat, results)
    MonitorConfig.from_mapping(new)  # what monitor will check at start
    header = (f"Monitor parameters calibrated by `sea-diagnostics calibrate` from "
              f"{', '.join(args.recordings)}\nstarting from {params_path}.\n\n{table}\n\n"
              f"Load with: ros2 run sea_diagnostics monitor --ros-args --params-file {out.name}")
    text = dump_node_parameters(MONITOR_NODE, new, header)
    _write_atomically(out, lambda path: path.write_text(text, encoding="utf-8"))
    print(f"wrote {out}")
    return 0


LAYOUT_HELP = ("read the recordings as CSV logs in the column layout this YAML file describes "
               "(docs/recordings.md; config/kinova_gen3_layout.yaml is one) instead of by "
               "their suffix")


RESAMPLE_ARG = dict(
    choices=RESAMPLE_MODES, default="auto",
    help="put each joint's stamps on the monitor's grid (settings.sample_rate_hz) by linear "
         "interpolation, never across an interval over settings.max_bridged_gap_s: auto "
         "(default) when they fit no grid at that rate, as an irregularly sampled log's, on "
         "always, off never (docs/recordings.md, Irregular stamps)")


def build_parser() -> argparse.ArgumentParser:
    """Build the argument parser of ``sea-diagnostics``."""
    parser = argparse.ArgumentParser(
        prog="sea-diagnostics",
        description="Model-based sensor diagnostics for series elastic actuator joints.")
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser(
        "demo", help="run the paper's scenarios on the simulated joint and plot them",
        description="For each fault of config/paper_scenarios.yaml, start the simulator "
                    "(config/paper_simulator.yaml) and the monitor (config/paper_monitor.yaml) "
                    "as two processes, record what the monitor publishes, print when each "
                    "constraint raised the fault, and write one figure per scenario. Exits 1 "
                    "if a constraint missed a fault it should see or raised one it should not.")
    demo.add_argument("--offline", action="store_true",
                      help="run the scenarios through the core in this process instead of "
                           "through the monitor and simulator nodes")
    demo.add_argument("--out", default="results", help="folder for figures and the table "
                                                       "(default: results)")
    demo.add_argument("--config-dir", default=None,
                      help="folder holding paper_monitor.yaml, paper_simulator.yaml and "
                           "paper_scenarios.yaml (default: the package's config)")
    demo.set_defaults(func=_demo)

    rec = sub.add_parser(
        "record", help="write a simulated recording (MCAP or CSV)",
        description="Simulate the joints of a simulator parameter file (default: the "
                    "package's paper_simulator.yaml) and write their readings as MCAP, with the "
                    "five input topics as `ros2 bag record -s mcap` writes them, or as CSV "
                    "(columns t,joint,theta_m,dtheta_m,theta_l,tau_sea,i_m,v_m), chosen by the "
                    "output's suffix. A fault given here applies to every joint.")
    rec.add_argument("out", help="output file, .mcap or .csv")
    rec.add_argument("--params", help="simulator parameter file")
    rec.add_argument("--duration-s", type=float, default=60.0, help="simulated time [s]")
    rec.add_argument("--seed", type=int, help="override the file's seed")
    rec.add_argument("--stamp-origin-s", type=float, default=1000.0,
                     help="stamp of the first sample [s] (default 1000)")
    rec.add_argument("--fault-sensor", help="theta_m, theta_l, tau_sea, i_m or v_m")
    rec.add_argument("--fault-kind", default="bias",
                     help="bias, stuck, drift, gain, noise, dropout or flicker (default "
                          "bias)")
    rec.add_argument("--fault-start-s", type=float, default=0.0, help="fault start [s]")
    rec.add_argument("--fault-magnitude", type=float, default=0.0, help="fault size")
    rec.set_defaults(func=_record)

    ana = sub.add_parser(
        "analyze", help="run the monitor's pipeline over a recording",
        description="Run the monitor's pipeline (the same core the monitor node runs) over an "
                    "MCAP or CSV recording with the monitor parameters of --params, and print "
                    "per joint and constraint the first violation, the detection, the time "
                    "over threshold and the peak filtered residual against the threshold. "
                    "Exits 0 when healthy, 1 when a fault is found, 2 on a bad input, so it "
                    "can gate a test pipeline.")
    ana.add_argument("recordings", nargs="+", help=".mcap or .csv recordings")
    ana.add_argument("--params", required=True, help="monitor parameter file (joints.yaml)")
    ana.add_argument("--plots", help="folder for one figure per joint (with several "
                                     "recordings, a folder per recording in it)")
    ana.add_argument("--layout", help=LAYOUT_HELP)
    ana.add_argument("--resample", **RESAMPLE_ARG)
    _parallel_arguments(ana, "recordings")
    ana.set_defaults(func=_analyze)

    cal = sub.add_parser(
        "calibrate", help="fit model parameters and thresholds to healthy recordings",
        description="Identify each joint's model parameters by least squares from healthy "
                    "recordings (K_eq and G_r from the torsional spring, J, B and K_T from the "
                    "joint dynamics with K_SEA as given, R, L and K_e from the electrical "
                    "motor), each with a 95 %% confidence interval, and set each threshold "
                    "from the filtered residuals of held-out healthy data (whole recordings "
                    "when there are several, else the end of the one) for a target "
                    "false-alarm rate, with what it promises. Writes a parameter file that "
                    "the monitor loads unchanged. A parameter the data cannot identify keeps "
                    "its value from --params and is marked 'kept: not identifiable' (with "
                    "--strict nothing is written instead); too little data, or a model "
                    "that cannot explain the data, writes nothing. Each recording is read "
                    "once, block by block, into a temporary folder (TMPDIR; about 48 bytes "
                    "per sample and joint), so that memory does not grow with its length. "
                    "Exits 0 on success, 2 on a bad input.")
    cal.add_argument("recordings", nargs="+", help="healthy .mcap or .csv recordings")
    cal.add_argument("--out", required=True, help="parameter file to write (joints.yaml)")
    cal.add_argument("--params", help="monitor parameters to start from: joints, settings, "
                                      "constraints, fixed values (default: the package's "
                                      "paper_monitor.yaml)")
    cal.add_argument("--false-alarms-per-hour", type=float, default=1e-3,
                     help="target false-alarm rate per constraint [1/h] (default 0.001)")
    cal.add_argument("--margin", type=float, default=0.5,
                     help="keep thresholds at least (1 + margin) x the held-out peak, for "
                          "motions the recordings do not show (default 0.5)")
    cal.add_argument("--holdout-fraction", type=float, default=0.5,
                     help="share held out for the thresholds: of the recordings, or of each "
                          "recording at its end (--split; default 0.5)")
    cal.add_argument("--fix", action="append", metavar="PARAM[,PARAM...]",
                     help="keep these parameters from --params instead of identifying them "
                          "(k_eq, gear_ratio, inertia, damping, k_t, resistance, inductance, "
                          "k_e)")
    cal.add_argument("--identification-cutoff-hz", type=float, default=10.0,
                     help="band of the identification filter [Hz] (default 10)")
    cal.add_argument("--max-relative-ci", type=float, default=0.1,
                     help="largest 95 %% interval, relative to the estimate, of an "
                          "identifiable parameter (default 0.1)")
    cal.add_argument("--friction", action="store_true",
                     help="identify a Coulomb friction F_c in the joint dynamics, written as "
                          "coulomb_friction (done anyway when --params gives "
                          "coulomb_friction > 0)")
    cal.add_argument("--backlash", action="store_true",
                     help="identify the gear train's play in the spring constraint, written as "
                          "backlash_rad (done anyway when --params gives backlash_rad > 0)")
    cal.add_argument("--spring-degree", choices=("auto", "1", "2", "3", "4", "5"),
                     default="auto",
                     help="degree of the spring characteristic tau_sea = f(deflection), "
                          "written as k_eq and spring.terms: auto (default) chooses it by "
                          "held-out error; 1 is the linear K_eq")
    cal.add_argument("--ripple-cycles-per-rev", type=float, default=0.0, metavar="N",
                     help="identify a torque ripple a sin(N theta_m) + c cos(N theta_m) in the "
                          "joint dynamics, N periods per motor revolution (cogging: the slot "
                          "count; commutation: 6 x the pole pairs), written as ripple.* "
                          "(default 0: as --params says)")
    cal.add_argument("--min-fit-s", type=float, default=0.0,
                     help="least usable healthy data for identification, per joint [s] "
                          "(default 0: no floor; the parameters' 95 %% intervals decide, "
                          "--max-relative-ci)")
    cal.add_argument("--min-heldout-s", type=float, default=10.0,
                     help="least usable held-out data for the thresholds, per joint [s] "
                          "(default 10)")
    cal.add_argument("--layout", help=LAYOUT_HELP)
    cal.add_argument("--resample", **RESAMPLE_ARG)
    cal.add_argument("--scaled-thresholds", action="store_true",
                     help="thresholds that grow with each constraint's excitation (tau_sea, "
                          "i_m), written as threshold_gain, instead of fixed ones")
    cal.add_argument("--strict", action="store_true",
                     help="refuse, and write nothing, when a parameter is not identifiable, "
                          "instead of keeping its value from --params")
    cal.add_argument("--split", choices=("auto", "recording", "time"), default="auto",
                     help="hold out whole recordings (the last --holdout-fraction of them), "
                          "or the end of each; auto: by recording when there are two or more "
                          "(default)")
    cal.add_argument("--min-r2", type=float, default=0.9,
                     help="refuse when a constraint's model explains less of the variance "
                          "(default 0.9)")
    cal.add_argument("--max-heldout-ratio", type=float, default=5.0,
                     help="refuse when a residual's RMS on the held-out data is more than "
                          "this times the fit part's (default 5)")
    cal.add_argument("--no-frozen", action="store_true",
                     help="do not choose the frozen-reading check (frozen.max_repeats, "
                          "frozen.motion); by default each sensor's is set from the held-out "
                          "data")
    cal.add_argument("--frozen-within-s", type=float, default=0.03,
                     help="check a sensor by its repeats alone when its noise rules out a "
                          "healthy run this long [s]; else by the spring relation's motion, "
                          "or not at all (default 0.03)")
    cal.add_argument("--evaluation", choices=("lowpass", "cusum", "both"), default="lowpass",
                     help="how every enabled constraint's residual is evaluated (written as "
                          "evaluation.<c>): the paper's low-pass and threshold; a CUSUM on "
                          "the whitened residual, its whitening, scale and threshold from the "
                          "data; or both, a fault when either is over (default lowpass)")
    cal.add_argument("--cusum-order", type=int, default=8,
                     help="largest order of the CUSUM's whitening (default 8)")
    cal.add_argument("--cusum-drift", type=float, default=0.25,
                     help="the CUSUM's drift k: half the shift detected fastest, in SDs of "
                          "the whitened residual (default 0.25)")
    _parallel_arguments(cal, "recordings read, then joints", workers_read=False)
    cal.set_defaults(func=_calibrate)
    return parser


def _parallel_arguments(parser, what: str, workers_read: bool = True) -> None:
    parser.add_argument("--jobs", type=int, default=None,
                        help=f"local processes for the {what} (default: one per core; 1: "
                             f"all in this process)")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help=f"run the {what} on a Dask cluster (dask.distributed) whose "
                             f"scheduler is at ADDRESS (tcp://host:8786); " + (
                                 "its workers must see the recordings' paths" if workers_read
                                 else "the recordings are read here and each joint's samples "
                                      "sent to a worker"))


def main(argv=None) -> int:
    """Entry point; returns the exit code."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ParameterError, RecordingError, IdentificationError, StoreError,
            PackageFileError) as exc:  # a user's mistake, or the configuration not installed
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except RuntimeError as exc:  # a node process that failed in the main job
        print(f"error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
