"""
The main job: the paper's scenarios through the real nodes, in two processes.

For each scenario the ``monitor`` and the ``simulator`` run as separate processes, as
``ros2 run`` starts them, with the paper's parameter files and the scenario's fault given as
``-p`` overrides. This process records what the monitor publishes (``/diagnostics``,
``sensor_fault``, ``~/residuals``, ``~/suspects``) and the faulty sensor's topic, then stops
both.
"""
from __future__ import annotations

import dataclasses
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.context import Context
from rclpy.experimental import EventsExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool

from ..analysis.scenarios import ConstraintSummary, ScenarioResult
from ..core.monitor import ChannelOutput
from ..core.params import CONSTRAINTS, RESIDUAL_UNITS
from ..io.topics import SIGNAL_TOPICS, TOPICS
from ..sim.simulation import SimChunk
from .conversions import stamp_to_s

__all__ = ["free_domains", "run_all", "run_scenario_nodes"]

STAMP_ORIGIN_S = 1000.0  # the simulator's first stamp, so fault times are known exactly
DEMO_QOS_DEPTH = 1000
"""The monitor's ``qos_depth`` here (1 s at 1 kHz; the default is 100): its processes share
the machine with the simulator and this recorder, and on a shared machine they stall now
and then for over 100 ms, after which the monitor lost messages the recorder (depth 500)
had all of. The scenarios show detection and isolation; the loss handling has runs of its
own (``test/nodes/test_timing_nodes.py``, ``test/online/test_lossy_isolation.py``)."""


def _executable(name: str, module: str) -> list:
    """Return the console script next to this Python (what ``ros2 run`` runs), else ``-m``."""
    script = Path(sys.executable).parent / name
    if script.exists():
        return [str(script)]
    found = shutil.which(name)
    return [found] if found else [sys.executable, "-m", module]


def free_domains(n: int) -> list:
    """``n`` DDS domain ids for the scenarios, away from the default domain 0 (at most 60)."""
    base = 101 + os.getpid() % 60
    return [base + k for k in range(n)]


def run_all(scenarios, config_dir: Path, duration_s: float, parallel: int = 2) -> list:
    """Run the scenarios, ``parallel`` at a time, each pair of nodes in its own DDS domain."""
    from concurrent.futures import ThreadPoolExecutor

    # Every participant of this run discovers over loopback only, this process included.
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    # One domain per scenario: two scenarios sharing one would hear each other's nodes.
    domains = free_domains(len(scenarios))
    with ThreadPoolExecutor(max_workers=parallel) as pool:
        futures = [pool.submit(run_scenario_nodes, s, config_dir, duration_s, domains[k])
                   for k, s in enumerate(scenarios)]
        return [f.result() for f in futures]


def _ignore(msg) -> None:
    pass


class _Recorder:
    def __init__(self, ctx, joint: str, sensor: str):
        self.node = rclpy.create_node(f"sea_demo_recorder_{ctx.get_domain_id()}", context=ctx)
        self.joint, self.sensor = joint, sensor
        self.diags, self.flags, self.res, self.readings = [], [], [], []
        self.last_input_stamp = -math.inf
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self.diags.append, 50)
        self.node.create_subscription(
            Bool, "sensor_fault", self.flags.append,
            QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.node.create_subscription(JointState, "/sea_monitor/residuals", self.res.append,
                                      QoSProfile(depth=500))
        self.suspects = []
        self.node.create_subscription(
            JointState, "/sea_monitor/suspects", self.suspects.append,
            QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL))
        # All five topics, so that the simulator's wait_for_subscribers (2: this recorder and
        # the monitor) holds the start until the monitor listens on each; only the faulty
        # sensor's readings are kept.
        topic, self.field = SIGNAL_TOPICS[sensor]
        for t in TOPICS:
            self.node.create_subscription(
                JointState, t, self._on_input if t == topic else _ignore,
                QoSProfile(depth=500, reliability=ReliabilityPolicy.BEST_EFFORT))

    def _on_input(self, msg: JointState) -> None:
        t = stamp_to_s(msg.header.stamp)
        self.last_input_stamp = max(self.last_input_stamp, t)
        if self.joint in msg.name:
            k = list(msg.name).index(self.joint)
            arr = getattr(msg, self.field)
            if k < len(arr):
                self.readings.append((t, arr[k]))

    def statuses(self) -> dict:
        """Latest status of each constraint of the joint: constraint -> {key: value}."""
        out = {}
        for arr in self.diags:
            for st in arr.status:
                prefix = f"sea_monitor: {self.joint}/"
                if st.name.startswith(prefix):
                    out[st.name[len(prefix):]] = {v.key: v.value for v in st.values}
        return out


def run_scenario_nodes(scenario, config_dir: Path, duration_s: float, domain_id: int,
                       joint: str = "sea_joint") -> ScenarioResult:
    """Run one scenario through the two node processes and summarise what the monitor said."""
    f = scenario.fault
    overrides = ["-p", f"stamp_origin_s:={STAMP_ORIGIN_S}", "-p", "wait_for_subscribers:=2",
                 "-p", f"{joint}.fault.sensor:={f.sensor}", "-p", f"{joint}.fault.kind:={f.kind}",
                 "-p", f"{joint}.fault.start_s:={float(f.start_s)}",
                 "-p", f"{joint}.fault.magnitude:={float(f.magnitude)}"]
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id),
               ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    ctx = Context()
    rclpy.init(args=["sea_demo"], context=ctx, domain_id=domain_id)
    executor = EventsExecutor(context=ctx)
    rec = _Recorder(ctx, joint, f.sensor if f.active else "tau_sea")
    executor.add_node(rec.node)
    procs = []
    try:
        procs.append(subprocess.Popen(
            _executable("monitor", "sea_diagnostics.nodes.monitor_node")
            + ["--ros-args", "--params-file", str(config_dir / "paper_monitor.yaml"),
               "-p", f"qos_depth:={DEMO_QOS_DEPTH}"],
            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True))
        _spin_until(executor, lambda: rec.diags or procs[0].poll() is not None, 30.0)
        if procs[0].poll() is not None:
            raise RuntimeError(f"monitor exited: {procs[0].stderr.read().strip()}")
        if not rec.diags:
            raise RuntimeError(f"{scenario.name}: no /diagnostics from the monitor within 30 s "
                               f"(domain {domain_id})")
        procs.append(subprocess.Popen(
            _executable("simulator", "sea_diagnostics.nodes.simulator_node")
            + ["--ros-args", "--params-file", str(config_dir / "paper_simulator.yaml")]
            + overrides, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True))
        end = STAMP_ORIGIN_S + duration_s
        _spin_until(executor, lambda: rec.last_input_stamp >= end or procs[1].poll() is not None,
                    duration_s + 30.0)
        if procs[1].poll() is not None:
            raise RuntimeError(f"simulator exited: {procs[1].stderr.read().strip()}")
        procs[1].send_signal(signal.SIGINT)
        n = len(rec.diags)
        _spin_until(executor, lambda: len(rec.diags) >= n + 2, 5.0)  # the last diagnostics
    finally:
        for p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
        executor.shutdown()
        rec.node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    return _summarise(scenario, rec, joint)


def _summarise(scenario, rec: _Recorder, joint: str) -> ScenarioResult:
    statuses = rec.statuses()
    res_t = np.array([stamp_to_s(m.header.stamp) for m in rec.res]) - STAMP_ORIGIN_S
    outputs, summary, counts = {}, {}, {}
    t0 = scenario.fault.start_s if scenario.fault.active else math.inf
    for c in (c for c in CONSTRAINTS if c in statuses):
        name = f"{joint}/{c}"
        e = np.array([m.velocity[list(m.name).index(name)] if name in m.name else math.nan
                      for m in rec.res])
        limit = np.array([m.effort[list(m.name).index(name)] if name in m.name else math.nan
                          for m in rec.res])
        zeros = np.zeros(e.size, dtype=bool)
        nan = np.full(e.size, math.nan)
        outputs[c] = ChannelOutput(r=nan, e=e, level=zeros.astype(np.int8), fault=zeros,
                                   invalid=zeros, limit=limit, tracked=nan)
        kv = statuses.get(c, {})
        unit = RESIDUAL_UNITS[c]
        warm = res_t >= float(kv.get("warmup [s]", "0"))
        before = warm & (res_t < t0)
        summary[c] = ConstraintSummary(
            threshold=float(kv.get(f"threshold [{unit}]", "nan")),
            detection_s=float(kv.get("detection_stamp [s]", "nan")) - STAMP_ORIGIN_S,
            peak=float(kv.get(f"peak_since_reset [{unit}]", "nan")),
            peak_before_fault=float(np.nanmax(e[before])) if before.any() else math.nan)
        counts[c] = {k: int(v) for k, v in kv.items() if k.startswith("count.")}
    readings = np.array(sorted(rec.readings)) if rec.readings else np.zeros((0, 2))
    order = np.argsort(res_t)
    res_t = res_t[order]
    outputs = {c: ChannelOutput(**{f.name: getattr(o, f.name)[order]
                                   for f in dataclasses.fields(ChannelOutput)})
               for c, o in outputs.items()}
    sensor = rec.sensor
    samples = SimChunk(t=readings[:, 0] - STAMP_ORIGIN_S, true={},
                       measured={sensor: readings[:, 1]}, theta_d=np.zeros(0))
    text = statuses.get("isolation", {}).get("suspects", "")
    suspects = tuple(text.split(",")) if text else ()
    return ScenarioResult(scenario=scenario, joint=joint, samples=samples, outputs=outputs,
                          summary=summary, residual_t=res_t, counts=counts, suspects=suspects,
                          isolated_s=_isolated_since(rec.suspects, joint, suspects))


def _isolated_since(messages, joint: str, suspects: tuple) -> float:
    """Return the stamp of the ``~/suspects`` message from which these were the suspects [s]."""
    since = math.nan
    for m in messages:
        named = tuple(n.split("/", 1)[1] for n, v in zip(m.name, m.position)
                      if n.startswith(f"{joint}/") and v > 0.5)
        if named != suspects:
            since = math.nan
        elif math.isnan(since):
            since = stamp_to_s(m.header.stamp) - STAMP_ORIGIN_S
    return since if suspects else math.nan


def _spin_until(executor, condition, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition() and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
