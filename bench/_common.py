"""
Shared by the benches.

The package's configuration, a calibrated one, random joints, and Monte Carlo batches
monitored with several configurations.
"""
import dataclasses
import math
import sys
import tempfile
import types
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from sea_diagnostics.app.cli import main as cli  # noqa: E402
from sea_diagnostics.io.param_files import load_node_parameters  # noqa: E402
from sea_diagnostics.core.frozen import FROZEN  # noqa: E402
from sea_diagnostics.core.monitor import JointMonitor  # noqa: E402
from sea_diagnostics.core.params import MonitorConfig  # noqa: E402
from sea_diagnostics.core.signals import SENSORS  # noqa: E402
from sea_diagnostics.sim.sensors import SensorSpec  # noqa: E402
from sea_diagnostics.sim.simulation import BatchSimulation, SimulationConfig  # noqa: E402

CONFIG = ROOT / "config"


def paper_configs():
    """Return the (simulator, monitor) configurations of config/paper_*.yaml."""
    sim = SimulationConfig.from_mapping(
        load_node_parameters(CONFIG / "paper_simulator.yaml", "sea_simulator"))
    monitor = MonitorConfig.from_mapping(
        load_node_parameters(CONFIG / "paper_monitor.yaml", "sea_monitor"))
    return sim, monitor


def calibrated_monitor(margin=None, friction=False, constraints=None, evaluation="lowpass"):
    """
    Return the monitor that ``sea-diagnostics calibrate`` fits, as a MonitorConfig.

    It is fitted to 60 s of healthy simulated data (``record`` with seed 1, then
    ``calibrate --fix inductance``, with ``--friction`` when ``friction``), starting from
    config/paper_monitor.yaml with ``constraints`` enabled when given (a threshold of 1 for
    each added one, which calibrate replaces), each evaluated as ``evaluation`` says.
    """
    import contextlib
    import io

    import yaml

    with tempfile.TemporaryDirectory() as tmp:
        rec, out = Path(tmp) / "healthy.mcap", Path(tmp) / "joints.yaml"
        extra = ([] if margin is None else ["--margin", str(margin)]) \
            + (["--friction"] if friction else []) + ["--evaluation", evaluation]
        if constraints:
            doc = yaml.safe_load((CONFIG / "paper_monitor.yaml").read_text(encoding="utf-8"))
            joint = doc["sea_monitor"]["ros__parameters"]["sea_joint"]
            joint["constraints"] = list(constraints)
            joint["threshold"] = {c: joint["threshold"].get(c, 1.0) for c in constraints}
            start = Path(tmp) / "start.yaml"
            start.write_text(yaml.safe_dump(doc), encoding="utf-8")
            extra += ["--params", str(start)]
        with contextlib.redirect_stdout(io.StringIO()):  # the benches print their own tables
            if cli(["record", str(rec), "--duration-s", "60", "--seed", "1"]) != 0:
                raise RuntimeError("record failed")
            if cli(["calibrate", str(rec), "--out", str(out), "--fix", "inductance",
                    *extra]) != 0:
                raise RuntimeError("calibrate failed")
        return MonitorConfig.from_mapping(load_node_parameters(out, "sea_monitor"))


def random_trajectory(base, rng):
    """
    Return ``base`` with centre, amplitudes, frequencies and phases drawn around the paper's.

    Centre 0.6-1.0 rad, amplitudes 0.3-0.6 and 0.05-0.15 rad, frequencies 0.15-0.35 and
    0.5-0.8 Hz, phases uniform.
    """
    return dataclasses.replace(
        base, center=float(rng.uniform(0.6, 1.0)),
        amplitudes=(float(rng.uniform(0.3, 0.6)), float(rng.uniform(0.05, 0.15))),
        frequencies_hz=(float(rng.uniform(0.15, 0.35)), float(rng.uniform(0.5, 0.8))),
        phases=tuple(float(p) for p in rng.uniform(0.0, 2.0 * math.pi, 2)))


def random_joint(base, rng, fault, loads=True, noise=True):
    """
    Return ``base`` with a random trajectory and ``fault``, and optionally random loads and noise.

    With ``loads``, a random gravity torque (25-45 N·m) and load inertia (0.4-0.9 kg·m²); with
    ``noise``, each sensor's noise standard deviation times 0.8-1.25.
    """
    plant = dataclasses.replace(base.plant, gravity_torque=float(rng.uniform(25.0, 45.0)),
                                load_inertia=float(rng.uniform(0.4, 0.9))) if loads \
        else base.plant
    sensors = {k: SensorSpec(v.noise_std * float(rng.uniform(0.8, 1.25)), v.quantum)
               for k, v in base.sensors.items()} if noise else base.sensors
    return dataclasses.replace(base, plant=plant, sensors=sensors, fault=fault,
                               trajectory=random_trajectory(base.trajectory, rng))


def run_batch(joints, seeds, monitors, duration_s, starts, chunk=1000, timing=None):
    """
    Simulate ``joints`` and monitor each with every config of ``monitors`` (latching off).

    Simulation and monitoring go ``chunk`` samples at a time. With ``timing``
    (:class:`~sea_diagnostics.sim.timing.TimingParams`), each member's stamps jitter and its
    samples are lost as the simulator node's would be (one seeded stream per member).

    Returns
    -------
    first : ndarray, shape (configs, members, constraints)
        First fault stamp at or after ``starts`` [s]; NaN when none.
    early : ndarray, same shape
        Number of fault rises before ``starts`` (all of them for a healthy trial with
        ``starts`` = inf).
    peak : ndarray, same shape
        Largest filtered residual over the threshold it was compared with, before
        ``starts``, after warm-up.
    counted_s : float
        Time per member after the longest warm-up [s].

    """
    from sea_diagnostics.core.detector import Level

    unlatched = [dataclasses.replace(m, settings=dataclasses.replace(m.settings,
                                                                     latch_faults=False))
                 for m in monitors]
    sim = BatchSimulation(joints, seeds)
    mons = [[JointMonitor(cfg.joints[0], cfg.settings) for _ in joints] for cfg in unlatched]
    clocks = None
    if timing is not None:
        from sea_diagnostics.sim.timing import StampTiming
        clocks = [StampTiming(timing, 1000.0, s.spawn(1)[0]) for s in seeds]
    names = checks(monitors[0].joints[0].constraints)
    first = np.full((len(monitors), len(joints), len(names)), np.nan)
    early = np.zeros(first.shape, dtype=int)
    peak = np.zeros(first.shape)
    prev = np.zeros(first.shape, dtype=bool)
    n = int(round(duration_s * 1000.0))
    for done in range(0, n, chunk):
        pieces = sim.advance(min(chunk, n - done))
        if clocks is not None:
            pieces = [_retimed(p, clock, done) for p, clock in zip(pieces, clocks)]
        for c, row in enumerate(mons):
            for j, (jm, piece) in enumerate(zip(row, pieces)):
                out = jm.process(piece.t, piece.measured)
                before = piece.t < starts[j]
                for k, name in enumerate(names):
                    o = out.get(name) or _frozen_column(jm, name)
                    if o is None:  # a sensor this configuration does not check frozen
                        continue
                    f = o.fault
                    rises = f & ~np.concatenate([[prev[c, j, k]], f[:-1]])
                    early[c, j, k] += int(np.count_nonzero(rises & before))
                    after = np.flatnonzero(f & ~before)
                    if after.size and math.isnan(first[c, j, k]):
                        first[c, j, k] = piece.t[after[0]]
                    prev[c, j, k] = bool(f[-1])
                    sel = before & (o.level != Level.WARMUP) & np.isfinite(o.e)
                    if sel.any():
                        peak[c, j, k] = max(peak[c, j, k],
                                            float(np.max(o.e[sel] / o.limit[sel])))
    warmup = max(ch.warmup_s for ch in mons[0][0].channels.values())
    return first, early, peak, duration_s - warmup


def checks(constraints) -> tuple:
    """
    Return the columns of :func:`run_batch`: the constraints, then ``frozen_sensor/<sensor>``.

    The frozen check's columns are each sensor's frozen fault (:mod:`sea_diagnostics.core.
    frozen`), never raised for a configuration that does not check that sensor.
    """
    return tuple(constraints) + tuple(f"{FROZEN}/{s}" for s in SENSORS)


def reads_of(monitor) -> dict:
    """Return the sensors each column of :func:`checks` reads, for a monitor configuration."""
    jm = JointMonitor(monitor.joints[0], monitor.settings)
    out = {c: set(ch.inputs) for c, ch in jm.channels.items()}
    out.update({f"{FROZEN}/{s}": {s} for s in SENSORS})
    return out


def _frozen_column(jm, name):
    """Return the last chunk's frozen check of one sensor, like a ChannelOutput, or None."""
    sensor = name.split("/", 1)[1]
    if jm.frozen is None or sensor not in jm.frozen.signals:
        return None
    out = jm.frozen_output
    k = out.signals.index(sensor)
    return types.SimpleNamespace(fault=out.fault[k], level=out.level[k], e=out.repeats[k],
                                 limit=np.full(out.repeats[k].shape,
                                               jm.frozen.max_repeats[k]))


def without_frozen(monitor):
    """Return ``monitor`` (a MonitorConfig) with every frozen check off."""
    off = {f"frozen_max_repeats_{s}": 0 for s in SENSORS}
    off.update({f"frozen_motion_{s}": 0.0 for s in ("theta_m", "theta_l", "tau_sea")})
    return dataclasses.replace(monitor, joints=tuple(dataclasses.replace(j, **off)
                                                     for j in monitor.joints))


def _retimed(piece, clock, done):
    """Return ``piece`` with the stamps and losses ``clock`` gives its cycles."""
    n = piece.t.size
    offsets, kept = clock.cycles(np.arange(done, done + n), ["joint_states"])
    return dataclasses.replace(piece, t=offsets["joint_states"][kept] * 1e-9,
                               measured={k: v[kept] for k, v in piece.measured.items()},
                               true={k: v[kept] for k, v in piece.true.items()},
                               theta_d=piece.theta_d[kept])
