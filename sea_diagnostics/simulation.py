"""The faultable SEA joints of the simulator: plant, sensors and faults, built from a mapping.

The mapping is shaped like the simulator's ``ros__parameters`` (DESIGN section 5): ``joints``,
``rate_hz``, ``seed``, ``internal_rate_hz``, and per joint ``plant.*``, ``trajectory.*``,
``noise.<signal>``, ``quantum.<signal>`` and ``fault.{sensor, kind, start_s, magnitude}``.
Everything is seeded: the same mapping gives the same readings, in chunks of any size.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from .faults import FaultInjector, FaultSpec
from .params import (ParameterError, flatten, refuse_unknown, require_float, require_int,
                     require_joint_names, split_prefix)
from .faults import FAULT_KINDS, FAULT_SENSORS
from .plant import _PLANT_SPEC, PlantParams, SeaPlant, SeaPlantBatch, Trajectory, substeps
from .sensors import SensorBank
from .signals import SIGNALS, UNITS

_JOINT_GROUPS = ("plant", "trajectory", "noise", "quantum", "fault")


@dataclass(frozen=True)
class JointSimConfig:
    """Everything that defines one simulated joint."""

    name: str
    plant: PlantParams = field(default_factory=PlantParams)
    trajectory: Trajectory = field(default_factory=Trajectory)
    sensors: Mapping = field(default_factory=dict)
    fault: FaultSpec = field(default_factory=FaultSpec)

    @classmethod
    def from_mapping(cls, name: str, mapping: Mapping) -> "JointSimConfig":
        """Validate the joint's section of the simulator parameters.

        Raises
        ------
        ParameterError
            For an unknown group or key, or an out-of-range value.
        """
        flat = flatten(mapping)
        for key in flat:
            if key.split(".", 1)[0] not in _JOINT_GROUPS:
                raise ParameterError(f"{name}.{key} is not a simulator joint parameter; allowed "
                                     f"groups: {', '.join(_JOINT_GROUPS)}")
        sensor_keys = {k: v for k, v in flat.items() if k.split(".", 1)[0] in ("noise", "quantum")}
        return cls(
            name=name,
            plant=PlantParams.from_mapping(split_prefix(flat, "plant"), f"{name}.plant."),
            trajectory=Trajectory.from_mapping(split_prefix(flat, "trajectory"),
                                               f"{name}.trajectory."),
            sensors=SensorBank.specs_from_mapping(sensor_keys, f"{name}."),
            fault=FaultSpec.from_mapping(split_prefix(flat, "fault"), f"{name}.fault."),
        )


@dataclass(frozen=True)
class SimulationConfig:
    """Node-wide simulator settings and the joints in order."""

    joints: tuple
    rate_hz: float = 1000.0
    internal_rate_hz: float = 5000.0
    seed: int = 0

    @classmethod
    def from_mapping(cls, mapping: Mapping) -> "SimulationConfig":
        """Build from a ``ros__parameters`` mapping with a ``joints`` list.

        Raises
        ------
        ParameterError
            For any bad value, the first one found.
        """
        flat = flatten(mapping)
        names = require_joint_names(flat.get("joints"))
        refuse_unknown(flat, {"joints", "rate_hz", "internal_rate_hz", "seed",
                              "stamp_origin_s", "wait_for_subscribers"}, names, "simulator")
        require_int("wait_for_subscribers", flat.get("wait_for_subscribers", 0), low=0)
        require_float("stamp_origin_s", flat.get("stamp_origin_s", 0.0), "s", low=0.0,
                      low_inclusive=True)
        rate = flat.get("rate_hz", cls.rate_hz)
        internal = flat.get("internal_rate_hz", cls.internal_rate_hz)
        substeps(rate, internal)  # validates both rates
        return cls(
            joints=tuple(JointSimConfig.from_mapping(n, split_prefix(flat, n)) for n in names),
            rate_hz=float(rate), internal_rate_hz=float(internal),
            seed=require_int("seed", flat.get("seed", cls.seed), low=0),
        )


def parameter_table(joints) -> dict:
    """Every simulator parameter for ``joints``: flat name -> (default, description).

    The defaults are those of :class:`PlantParams`, :class:`Trajectory` and :class:`FaultSpec`
    and ideal sensors; the node declares exactly these.
    """
    table = {
        "joints": (list(joints), "names of the simulated joints"),
        "rate_hz": (SimulationConfig.rate_hz, "publishing and control rate [Hz]"),
        "internal_rate_hz": (SimulationConfig.internal_rate_hz,
                             "integration rate [Hz], a multiple of rate_hz"),
        "seed": (SimulationConfig.seed, "seed of every random stream, >= 0"),
        "stamp_origin_s": (0.0, "stamp of the first sample [s]; 0: the node's clock at start"),
        "wait_for_subscribers": (0, "start only when every topic has this many subscribers"),
    }
    plant, traj, fault = PlantParams(), Trajectory(), FaultSpec()
    for j in joints:
        for key, (unit, *_rest) in _PLANT_SPEC.items():
            table[f"{j}.plant.{key}"] = (getattr(plant, key), f"plant {key} [{unit or '-'}]")
        for key, unit in (("start", "rad"), ("center", "rad"), ("ramp_s", "s")):
            table[f"{j}.trajectory.{key}"] = (getattr(traj, key), f"trajectory {key} [{unit}]")
        for key, unit in (("amplitudes", "rad"), ("frequencies_hz", "Hz"), ("phases", "rad")):
            table[f"{j}.trajectory.{key}"] = (list(getattr(traj, key)),
                                              f"trajectory sinusoid {key} [{unit}]")
        for sig in SIGNALS:
            table[f"{j}.noise.{sig}"] = (0.0, f"white noise std of {sig} [{UNITS[sig]}]")
            table[f"{j}.quantum.{sig}"] = (0.0, f"quantisation step of {sig} [{UNITS[sig]}]")
        table[f"{j}.fault.sensor"] = (fault.sensor, f"faulty sensor: {', '.join(FAULT_SENSORS)}")
        table[f"{j}.fault.kind"] = (fault.kind, f"fault kind: {', '.join(FAULT_KINDS)}")
        table[f"{j}.fault.start_s"] = (fault.start_s, "fault start, seconds after start [s]")
        table[f"{j}.fault.magnitude"] = (
            fault.magnitude, "fault size: sensor unit (bias), unit/s (drift), factor (gain), "
                             "standard deviation (noise)")
    return table


class Instruments:
    """The sensors and the fault of one simulated joint: true signals in, readings out."""

    def __init__(self, config: JointSimConfig, seed_sequence: np.random.SeedSequence):
        sensor_seq, fault_seq = seed_sequence.spawn(2)
        self.sensors = SensorBank(config.sensors, sensor_seq)
        self.faults = FaultInjector([config.fault], fault_seq)

    def measure(self, true: dict) -> "SimChunk":
        """``true`` as :meth:`SeaPlant.advance` returns it (``t``, ``theta_d`` and the true
        signals); returns the chunk with the readings."""
        true = dict(true)
        t = true.pop("t")
        theta_d = true.pop("theta_d")
        measured = self.faults.apply(t, self.sensors.read(true))
        return SimChunk(t=t, true=true, measured=measured, theta_d=theta_d)


class JointSimulation:
    """One simulated joint: the closed-loop plant, its sensors and its fault."""

    def __init__(self, config: JointSimConfig, rate_hz: float, internal_rate_hz: float,
                 seed_sequence: np.random.SeedSequence):
        self.config = config
        self.plant = SeaPlant(config.plant, config.trajectory, rate_hz, internal_rate_hz)
        self.instruments = Instruments(config, seed_sequence)

    def set_fault(self, fault: FaultSpec) -> None:
        """Replace the joint's fault (takes effect from the next sample)."""
        self.instruments.faults.set_faults([fault])

    def advance(self, n: int) -> "SimChunk":
        """Simulate the next ``n`` samples."""
        return self.instruments.measure(self.plant.advance(n))


class BatchSimulation:
    """Many independent joints simulated together, for Monte Carlo runs.

    Member ``j`` gives the readings of ``JointSimulation(configs[j], rate_hz, internal_rate_hz,
    seed_sequences[j])`` given an equal, unspawned sequence (tested), but all plants advance in
    one vectorised loop: about 30x faster per joint for hundreds of members.

    Parameters
    ----------
    configs : sequence of JointSimConfig
    seed_sequences : sequence of numpy.random.SeedSequence
        One per member.
    rate_hz, internal_rate_hz : float
    """

    def __init__(self, configs, seed_sequences, rate_hz: float = 1000.0,
                 internal_rate_hz: float = 5000.0):
        self.configs = tuple(configs)
        if len(seed_sequences) != len(self.configs):
            raise ValueError(f"{len(self.configs)} members need as many seed sequences, got "
                             f"{len(seed_sequences)}")
        self.plant = SeaPlantBatch([(c.plant, c.trajectory) for c in self.configs], rate_hz,
                                   internal_rate_hz)
        self.instruments = [Instruments(c, s) for c, s in zip(self.configs, seed_sequences)]

    def advance(self, n: int) -> list:
        """Simulate the next ``n`` samples of every member: a :class:`SimChunk` each."""
        true = self.plant.advance(n)
        t = true.pop("t")
        return [inst.measure({"t": t, **{k: v[:, j] for k, v in true.items()}})
                for j, inst in enumerate(self.instruments)]


@dataclass
class SimChunk:
    """Samples of one joint: stamps ``t`` [s], true and measured signals, desired angle."""

    t: np.ndarray
    true: dict
    measured: dict
    theta_d: np.ndarray

    @classmethod
    def concatenate(cls, parts: list["SimChunk"]) -> "SimChunk":
        """Join consecutive chunks."""
        cat = np.concatenate
        return cls(t=cat([p.t for p in parts]),
                   true={k: cat([p.true[k] for p in parts]) for k in parts[0].true},
                   measured={k: cat([p.measured[k] for p in parts]) for k in parts[0].measured},
                   theta_d=cat([p.theta_d for p in parts]))


class Simulation:
    """All joints of a simulator, advanced together with one stamp per cycle."""

    def __init__(self, config: SimulationConfig):
        self.config = config
        seqs = np.random.SeedSequence(config.seed).spawn(len(config.joints))
        self.joints = {j.name: JointSimulation(j, config.rate_hz, config.internal_rate_hz, s)
                       for j, s in zip(config.joints, seqs)}

    def advance(self, n: int) -> dict:
        """Simulate the next ``n`` samples of every joint: name -> :class:`SimChunk`."""
        return {name: sim.advance(n) for name, sim in self.joints.items()}

    def run(self, duration_s: float) -> dict:
        """Simulate ``duration_s`` seconds from the current time: name -> :class:`SimChunk`."""
        n = int(round(duration_s * self.config.rate_hz))
        return self.advance(n)
