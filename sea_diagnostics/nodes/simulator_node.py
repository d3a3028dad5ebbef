"""
``sea_simulator``: the faultable SEA joints of the core, published as JointState topics.

Publishes ``joint_states``, ``motor_states``, ``sea_torque``, ``motor_current`` and
``motor_voltage`` at ``rate_hz`` with one stamp per cycle for all joints (``docs/design.md``).
A timer catches the simulation up with the node's clock, so the stamps advance in steps of
exactly ``1 / rate_hz`` however the timer jitters; ``timing.*`` (:mod:`..sim.timing`) adds
the jitter, lost cycles and clock drift of a real driver on purpose. Fault parameters
(``<joint>.fault.*``) can be changed at runtime; the others are read-only.
"""
from __future__ import annotations

import math
import sys

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from ..core.validation import ParameterError, require_joint_names
from ..io.param_files import SIMULATOR_NODE
from ..io.topics import TOPICS
from ..sim.simulation import JOINTS_PARAM, Simulation, SimulationConfig, simulator_parameters
from ..sim.timing import StampTiming, timing_seed
from .conversions import joint_state_messages, ns_to_stamp
from .parameters import declare, values
from .spinning import run

__all__ = ["SimulatorNode", "main"]

TIMER_PERIOD_S = 0.01
MAX_SAMPLES_PER_TICK = 100  # after a stall, catch up over several ticks instead of one burst
CATCH_UP = 3.0
"""After a stall, the simulation catches up at most this many times faster than the clock: a
burst of ten periods' samples a tick filled a subscriber's queue of 100 at once (the monitor's
qos_depth), which a real driver, publishing as it measures, never does."""


class SimulatorNode(Node):
    """
    The simulator node.

    Raises
    ------
    ParameterError
        When the parameters given at start-up are invalid.

    """

    NODE_NAME = SIMULATOR_NODE

    def __init__(self, **kwargs):
        super().__init__(self.NODE_NAME, **kwargs)
        declare(self, {"joints": JOINTS_PARAM})
        table = simulator_parameters(require_joint_names(self.get_parameter("joints").value))
        del table["joints"]
        declare(self, table)
        self._names = ["joints", *table]
        self.config = SimulationConfig.from_mapping(values(self, self._names))
        self.sim = Simulation(self.config)
        self._timing = StampTiming(self.config.timing, self.config.rate_hz,
                                   timing_seed(self.config.seed))
        self.add_on_set_parameters_callback(self._on_set)
        qos = QoSProfile(depth=MAX_SAMPLES_PER_TICK, reliability=ReliabilityPolicy.RELIABLE)
        self._pubs = {t: self.create_publisher(JointState, t, qos) for t in TOPICS}
        # Stamps in integer nanoseconds: float seconds since 1970 resolve only 0.2 µs.
        origin_s = self.get_parameter("stamp_origin_s").value
        self._origin_ns = round(origin_s * 1e9) if origin_s else \
            self.get_clock().now().nanoseconds
        self._start_ns = self.get_clock().now().nanoseconds
        self._wait_for = self.get_parameter("wait_for_subscribers").value
        self._produced = 0
        self._timer = self.create_timer(TIMER_PERIOD_S, self._tick)

    def _on_set(self, params) -> SetParametersResult:
        # rclpy has refused changes to read-only parameters (all but <joint>.fault.*) already.
        try:
            config = SimulationConfig.from_mapping(values(self, self._names, params))
        except ParameterError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        for new, old in zip(config.joints, self.config.joints):
            if new.fault != old.fault:
                self.sim.joints[new.name].set_fault(new.fault)
                self.get_logger().info(f"{new.name}: fault set to {new.fault}")
        self.config = config
        return SetParametersResult(successful=True)

    def _tick(self) -> None:
        if self._wait_for:
            # Hold time still until everyone listens, so no one misses the first samples.
            if any(p.get_subscription_count() < self._wait_for for p in self._pubs.values()):
                self._start_ns = self.get_clock().now().nanoseconds
                return
            self._wait_for = 0
        elapsed_s = (self.get_clock().now().nanoseconds - self._start_ns) * 1e-9
        due = int(elapsed_s * self.config.rate_hz) + 1 - self._produced
        most = min(MAX_SAMPLES_PER_TICK,
                   max(1, math.ceil(CATCH_UP * self.config.rate_hz * TIMER_PERIOD_S)))
        n = min(max(due, 0), most)
        if n == 0:
            return
        chunks = self.sim.advance(n)
        names = list(chunks)
        offsets, kept = self._timing.cycles(self._produced + np.arange(n), TOPICS)
        for k in np.flatnonzero(kept).tolist():
            readings = {s: [chunks[j].measured[s][k] for j in names]
                        for s in chunks[names[0]].measured}
            stamps = {t: ns_to_stamp(self._origin_ns + int(offsets[t][k])) for t in TOPICS}
            for topic, msg in joint_state_messages(names, stamps, readings).items():
                self._pubs[topic].publish(msg)
        self._produced += n


def main(args=None) -> int:
    """``ros2 run sea_diagnostics simulator``."""
    return run(SimulatorNode, args)


if __name__ == "__main__":
    sys.exit(main())
