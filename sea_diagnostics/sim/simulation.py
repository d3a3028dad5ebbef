"""
The faultable SEA joints of the simulator: plant, sensors and faults, built from a mapping.

The mapping is shaped like the simulator's ``ros__parameters`` (``docs/parameters.md``):
``joints``, ``rate_hz``, ``seed``, ``internal_rate_hz``, and per joint ``plant.*``,
``trajectory.*``, ``noise.<signal>``, ``quantum.<signal>``, ``drift.<signal>``,
``hysteresis.<signal>`` and ``fault.{sensor, kind, start_s, magnitude}``.
Everything is seeded: the same mapping gives the same readings, in chunks of any size.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace

import numpy as np

from ..core.spec import Param, build, keys_of, parameter, params_of
from ..core.validation import (ParameterError, flatten, refuse_unknown, require_joint_names,
                               split_prefix)
from .faults import FaultInjector, FaultSpec
from .plant import PlantParams, SeaPlant, SeaPlantBatch, Trajectory, substeps
from .sensors import SENSOR_GROUPS, SensorBank, sensor_parameters
from .timing import TimingParams

__all__ = ["BatchSimulation", "Instruments", "JointSimConfig", "JointSimulation", "SimChunk",
           "Simulation", "SimulationConfig", "simulator_parameters"]

_JOINT_GROUPS = ("plant", "trajectory", *SENSOR_GROUPS, "fault")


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
        """
        Validate the joint's section of the simulator parameters.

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
        sensor_keys = {k: v for k, v in flat.items() if k.split(".", 1)[0] in SENSOR_GROUPS}
        return cls(
            name=name,
            plant=PlantParams.from_mapping(split_prefix(flat, "plant"), f"{name}.plant."),
            trajectory=Trajectory.from_mapping(split_prefix(flat, "trajectory"),
                                               f"{name}.trajectory."),
            sensors=SensorBank.specs_from_mapping(sensor_keys, f"{name}."),
            fault=FaultSpec.from_mapping(split_prefix(flat, "fault"), f"{name}.fault."),
        )


JOINTS_PARAM = Param("joints", "name_list", ("sea_joint",), "names of the simulated joints",
                     read_only=True, attribute="joints")
"""The ``joints`` parameter of the simulator."""


@dataclass(frozen=True)
class SimulationConfig:
    """
    Node-wide simulator settings and the joints in order.

    ``stamp_origin_s``, ``wait_for_subscribers`` and ``timing`` (:mod:`.timing`) are used by
    the ROS node only.
    """

    joints: tuple
    rate_hz: float = parameter(1000.0, unit="Hz", low=0.0, read_only=True,
                               description="publishing and position-control rate")
    internal_rate_hz: float = parameter(5000.0, unit="Hz", low=0.0, read_only=True,
                                        description="integration rate, an integer multiple "
                                                    "of rate_hz")
    seed: int = parameter(0, kind="int", low=0, read_only=True,
                          description="seed of every random stream (per joint, sensor and "
                                      "fault)")
    stamp_origin_s: float = parameter(0.0, unit="s", low=0.0, low_inclusive=True,
                                      read_only=True,
                                      description="(node) stamp of the first sample; 0: the "
                                                  "node's clock at start")
    wait_for_subscribers: int = parameter(0, kind="int", low=0, read_only=True,
                                          description="(node) hold the simulation until every "
                                                      "topic has this many subscribers")
    timing: TimingParams = field(default_factory=TimingParams)

    @classmethod
    def from_mapping(cls, mapping: Mapping) -> "SimulationConfig":
        """
        Build from a ``ros__parameters`` mapping with a ``joints`` list.

        Raises
        ------
        ParameterError
            For any bad value, the first one found.

        """
        flat = flatten(mapping)
        names = require_joint_names(flat.get("joints"))
        refuse_unknown(flat, {"joints", *keys_of(cls), *keys_of(TimingParams)}, names,
                       "simulator")
        values = build(cls, flat)
        values["timing"] = TimingParams(**build(TimingParams, flat))
        # one a multiple of the other; the values as given, for the message
        substeps(*(flat.get(k, values[k]) for k in ("rate_hz", "internal_rate_hz")))
        return cls(joints=tuple(JointSimConfig.from_mapping(n, split_prefix(flat, n))
                                for n in names), **values)


def simulator_parameters(joints) -> dict:
    """
    Every parameter of a simulator of ``joints``.

    Full name -> :class:`~sea_diagnostics.core.spec.Param`.

    ``joints`` may be ``["<joint>"]`` for the reference table. Only ``<joint>.fault.*`` may
    change at run time.
    """
    table = {"joints": JOINTS_PARAM}
    table.update((p.key, p) for p in params_of(SimulationConfig))
    table.update((p.key, p) for p in params_of(TimingParams))
    groups = (("plant", params_of(PlantParams)), ("trajectory", params_of(Trajectory)),
              ("", tuple(sensor_parameters().values())), ("fault", params_of(FaultSpec)))
    for j in joints:
        for group, params in groups:
            for p in params:
                key = f"{group}.{p.key}" if group else p.key
                table[f"{j}.{key}"] = p if group == "fault" else _read_only(p)
    return table


def _read_only(p: Param) -> Param:
    return replace(p, read_only=True)


class Instruments:
    """The sensors and the fault of one simulated joint: true signals in, readings out."""

    def __init__(self, config: JointSimConfig, seed_sequence: np.random.SeedSequence,
                 rate_hz: float):
        sensor_seq, fault_seq = seed_sequence.spawn(2)
        self.sensors = SensorBank(config.sensors, sensor_seq, rate_hz)
        self.faults = FaultInjector([config.fault], fault_seq)

    def measure(self, true: dict) -> "SimChunk":
        """
        Return the chunk with the readings of ``true``.

        ``true`` is as :meth:`SeaPlant.advance` returns it (``t``, ``theta_d`` and the true
        signals).
        """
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
        self.instruments = Instruments(config, seed_sequence, rate_hz)

    def set_fault(self, fault: FaultSpec) -> None:
        """Replace the joint's fault (takes effect from the next sample)."""
        self.instruments.faults.set_faults([fault])

    def advance(self, n: int) -> "SimChunk":
        """Simulate the next ``n`` samples."""
        return self.instruments.measure(self.plant.advance(n))


class BatchSimulation:
    """
    Many independent joints simulated together, for Monte Carlo runs.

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
        self.instruments = [Instruments(c, s, rate_hz)
                            for c, s in zip(self.configs, seed_sequences)]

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
