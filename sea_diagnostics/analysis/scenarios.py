"""
The paper's scenarios, run offline through the core: simulate a faultable joint, monitor it.

A scenario is a fault applied to one joint of a simulator configuration for a duration; the
result holds the readings, every constraint's residuals and decisions, per constraint the
first detection time and the peak filtered residual over its threshold, and the isolation.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import yaml

from ..core.isolation import IsolationOutput, summarise
from ..core.monitor import ChannelOutput, JointMonitor
from ..core.params import CONSTRAINTS, MonitorConfig
from ..core.validation import ParameterError, require_choice, require_float
from ..sim.faults import FaultSpec
from ..sim.simulation import SimChunk, Simulation, SimulationConfig

__all__ = ["ConstraintSummary", "Scenario", "ScenarioResult", "load_scenarios",
           "run_scenario"]


@dataclass(frozen=True)
class Scenario:
    """A named fault, and the constraints that must raise it (empty: none may)."""

    name: str
    fault: FaultSpec
    expect: tuple = ()
    reason: str = ""


def load_scenarios(path) -> tuple[float, tuple]:
    """
    Read a scenario file: ``duration_s`` and a list of scenarios.

    Returns
    -------
    duration_s : float
    scenarios : tuple of Scenario

    Raises
    ------
    ParameterError
        For an unreadable file or a bad entry.

    """
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as exc:
        raise ParameterError(f"{path}: cannot read scenario file: {exc}") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("scenarios"), list):
        raise ParameterError(f"{path}: expected duration_s and a list under scenarios")
    duration = require_float("duration_s", doc.get("duration_s"), "s", low=0.0)
    scenarios = []
    for k, entry in enumerate(doc["scenarios"]):
        prefix = f"{path.name}: scenarios[{k}]."
        if not isinstance(entry, dict) or not isinstance(entry.get("name"), str):
            raise ParameterError(f"{prefix}name must be a string")
        expect = tuple(require_choice(f"{prefix}expect", c, CONSTRAINTS)
                       for c in entry.get("expect", []))
        scenarios.append(Scenario(name=entry["name"],
                                  fault=FaultSpec.from_mapping(entry.get("fault", {}),
                                                               prefix + "fault."),
                                  expect=expect, reason=str(entry.get("reason", ""))))
    return duration, tuple(scenarios)


@dataclass
class ConstraintSummary:
    """
    What one constraint did in a scenario.

    Attributes
    ----------
    threshold : float
    detection_s : float
        Stamp of the first sample with a fault raised [s]; NaN when none.
    peak : float
        Largest filtered residual after warm-up, in the residual's unit.
    peak_before_fault : float
        Same, over the samples before the fault's start (all samples without a fault).

    """

    threshold: float
    detection_s: float
    peak: float
    peak_before_fault: float

    @property
    def detected(self) -> bool:
        """Whether the constraint raised a fault."""
        return not math.isnan(self.detection_s)


@dataclass
class ScenarioResult:
    """
    Readings, monitor outputs and per-constraint summaries of one scenario run.

    ``counts`` holds, per constraint, the input counters (``count.*``) the monitor node
    reported when the scenario ran through the nodes: ``count.bridged_samples`` says how many
    samples were lost between the processes and interpolated. Empty for a run in the core.
    """

    scenario: Scenario
    joint: str
    samples: SimChunk
    outputs: Mapping[str, ChannelOutput]
    summary: Mapping[str, ConstraintSummary] = field(default_factory=dict)
    residual_t: np.ndarray | None = None  # stamps of ``outputs`` when not ``samples.t`` [s]
    counts: Mapping[str, Mapping[str, int]] = field(default_factory=dict)
    suspects: tuple = ()  # the isolation at the end: the signals whose fault explains it
    isolated_s: float = math.nan  # since when the suspects were those [s]

    @property
    def output_t(self) -> np.ndarray:
        """Stamps of the entries of ``outputs`` [s]."""
        return self.samples.t if self.residual_t is None else self.residual_t


def run_scenario(scenario: Scenario, simulator: SimulationConfig, monitor: MonitorConfig,
                 duration_s: float, joint: str | None = None,
                 chunk_size: int | None = None) -> ScenarioResult:
    """
    Simulate ``duration_s`` seconds with the scenario's fault on ``joint`` and monitor it.

    Parameters
    ----------
    scenario : Scenario
        Its fault is put on ``joint``; the result keeps the scenario.
    simulator : SimulationConfig
        The plant; its fault on ``joint`` is replaced by the scenario's.
    monitor : MonitorConfig
        Must contain ``joint``.
    duration_s : float
        Simulated time [s].
    joint : str, optional
        Joint to fault; default the simulator's first joint.
    chunk_size : int, optional
        Samples per simulate-and-monitor step; default all at once. Any size gives the same
        result.

    """
    joint = joint or simulator.joints[0].name
    sim_joints = tuple(replace(j, fault=scenario.fault) if j.name == joint else j
                       for j in simulator.joints)
    sim = Simulation(replace(simulator, joints=sim_joints))
    params = {j.name: j for j in monitor.joints}
    if joint not in params:
        raise ParameterError(f"joint {joint!r} is not in the monitor's joints "
                             f"{sorted(params)}")
    jm = JointMonitor(params[joint], monitor.settings)
    n_total = int(round(duration_s * simulator.rate_hz))
    step = chunk_size or n_total
    chunks, outs, isolation = [], [], []
    done = 0
    while done < n_total:
        n = min(step, n_total - done)
        chunk = sim.advance(n)[joint]
        chunks.append(chunk)
        outs.append(jm.process(chunk.t, chunk.measured))
        isolation.append(jm.isolation)
        done += n
    samples = SimChunk.concatenate(chunks)
    outputs = {c: ChannelOutput.concatenate([o[c] for o in outs]) for c in jm.channels}
    summary = {}
    before = samples.t < scenario.fault.start_s if scenario.fault.active else \
        np.ones(samples.t.size, dtype=bool)
    for c, out in outputs.items():
        ch = jm.channels[c]
        warm = samples.t >= samples.t[0] + ch.warmup_s
        detected = np.flatnonzero(out.fault)
        summary[c] = ConstraintSummary(
            threshold=ch.limit,
            detection_s=float(samples.t[detected[0]]) if detected.size else math.nan,
            peak=_nanmax(out.e[warm]),
            peak_before_fault=_nanmax(out.e[warm & before]),
        )
    suspects, isolated_s = summarise(samples.t, IsolationOutput.concatenate(isolation),
                                     jm.isolator.signals)
    return ScenarioResult(scenario=scenario, joint=joint, samples=samples, outputs=outputs,
                          summary=summary, suspects=suspects, isolated_s=isolated_s)


def _nanmax(x: np.ndarray) -> float:
    return float(np.nanmax(x)) if x.size and not np.all(np.isnan(x)) else math.nan
