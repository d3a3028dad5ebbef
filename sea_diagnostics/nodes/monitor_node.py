"""
``sea_monitor``: the sensor diagnostics of SEA joints, by the contract of ``docs/design.md``.

Subscribes (best effort, depth ``qos_depth``) to ``joint_states``, ``motor_states``,
``sea_torque``, ``motor_current`` and ``motor_voltage``; publishes ``/diagnostics`` every
``diagnostic_period_s``, ``sensor_fault`` (reliable, transient local) on every change and every
period, and ``~/residuals`` (every ``residual_decimation``-th sample); serves
``~/reset_faults``. All logic lives in :mod:`sea_diagnostics.online.supervisor` and below;
this node only translates.
"""
from __future__ import annotations

import sys
from dataclasses import fields

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from ..core.params import JOINTS_PARAM, MonitorConfig, monitor_parameters
from ..core.validation import ParameterError, require_joint_names
from ..io.param_files import MONITOR_NODE
from ..io.topics import TOPICS
from ..online.supervisor import Health, JointSupervisor
from .conversions import ns_to_stamp, split_joint_state, stamp_to_s
from .parameters import declare, values
from .spinning import run

__all__ = ["LEVELS", "MonitorNode", "main"]

LEVELS = {Health.OK: DiagnosticStatus.OK, Health.WARN: DiagnosticStatus.WARN,
          Health.ERROR: DiagnosticStatus.ERROR, Health.STALE: DiagnosticStatus.STALE}

# Settings whose change needs no new pipeline: they are read where they are used.
_LIVE_SETTINGS = {"stale_timeout_s", "stale_is_fault", "diagnostic_period_s",
                  "residual_decimation"}


class MonitorNode(Node):
    """
    The monitor node.

    Raises
    ------
    ParameterError
        When the parameters given at start-up are invalid.

    """

    NODE_NAME = MONITOR_NODE

    def __init__(self, **kwargs):
        super().__init__(self.NODE_NAME, **kwargs)
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        declare(self, {"joints": JOINTS_PARAM})
        joints = require_joint_names(self.get_parameter("joints").value)
        table = monitor_parameters(joints)
        del table["joints"]
        declare(self, table)
        self._names = ["joints", *table]
        self.config = MonitorConfig.from_mapping(values(self, self._names))
        self.supervisors = {j.name: JointSupervisor(j, self.config.settings)
                            for j in self.config.joints}
        self._wanted = self._signals_by_joint()
        self.unknown_joints = 0
        self.messages = 0
        self._last_unknown = ""
        self._decimation_count = {}
        self._fault_flag = None
        self._stale = False
        self.add_on_set_parameters_callback(self._on_set)

        s = self.config.settings
        depth = s.qos_depth
        qos_in = QoSProfile(depth=depth, reliability=ReliabilityPolicy.BEST_EFFORT)
        self._subs = [self.create_subscription(JointState, t,
                                               lambda m, t=t: self._on_message(t, m), qos_in)
                      for t in TOPICS]
        self._diag_pub = self.create_publisher(
            DiagnosticArray, "/diagnostics",
            QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        self._fault_pub = self.create_publisher(
            Bool, "sensor_fault",
            QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self._residual_pub = self.create_publisher(JointState, "~/residuals", depth)
        self._reset_srv = self.create_service(Trigger, "~/reset_faults", self._on_reset)
        self._diag_timer = self.create_timer(s.diagnostic_period_s, self._on_period,
                                             clock=self._steady)
        self._watchdog = self.create_timer(min(s.stale_timeout_s / 5.0, 0.1),
                                           self._publish_fault_if_changed, clock=self._steady)
        self._publish_fault_if_changed()

    # -- helpers ---------------------------------------------------------------------------

    def _now_s(self) -> float:
        # Steady time for receive times and staleness: with use_sim_time a stopped /clock
        # must not freeze the watchdog.
        return self._steady.now().nanoseconds * 1e-9

    def _signals_by_joint(self) -> dict:
        return {n: set(sup.monitor.inputs) for n, sup in self.supervisors.items()}

    def _publish_fault_if_changed(self, always: bool = False) -> None:
        now = self._now_s()
        self._stale = self.config.settings.stale_is_fault and any(
            sup.any_stale(now) for sup in self.supervisors.values())
        flag = self._stale or any(sup.fault for sup in self.supervisors.values())
        if always or flag != self._fault_flag:
            self._fault_flag = flag
            self._fault_pub.publish(Bool(data=flag))

    # -- callbacks -------------------------------------------------------------------------

    def _on_message(self, topic: str, msg: JointState) -> None:
        self.messages += 1
        now = self._now_s()
        stamp = stamp_to_s(msg.header.stamp)
        readings, missing, unknown = split_joint_state(msg, topic, self._wanted)
        if unknown:
            self.unknown_joints += 1
            self._last_unknown = f"{topic}: unknown joints {', '.join(unknown)}"
        for joint, why in missing.items():
            self.supervisors[joint].note_missing(topic, why)
        for joint, r in readings.items():
            evaluated = self.supervisors[joint].add(stamp, r, now, topic)
            if evaluated:
                self._publish_residuals(joint, evaluated)
        # Latched faults change here; staleness is the watchdog's (cheaper per message).
        if readings and (self._stale or any(s.fault for s in self.supervisors.values())) \
                != self._fault_flag:
            self._publish_fault_if_changed()

    def _publish_residuals(self, joint: str, evaluated: list) -> None:
        n = self.config.settings.residual_decimation
        count = self._decimation_count.get(joint, 0)
        for stamp_s, out in evaluated:
            count += 1
            if count < n or not out:
                continue
            count = 0
            msg = JointState()
            msg.header.stamp = ns_to_stamp(round(stamp_s * 1e9))
            msg.name = [f"{joint}/{c}" for c in out]
            msg.position = [v[0] for v in out.values()]  # residual r
            msg.velocity = [v[1] for v in out.values()]  # filtered residual e
            msg.effort = [v[4] for v in out.values()]  # the threshold e is compared with
            self._residual_pub.publish(msg)
        self._decimation_count[joint] = count

    def _on_period(self) -> None:
        now = self._now_s()
        arr = DiagnosticArray()
        arr.header.stamp = self.get_clock().now().to_msg()
        node = self.get_name()
        for sup in self.supervisors.values():
            for st in sup.statuses(now):
                arr.status.append(DiagnosticStatus(
                    level=LEVELS[st.level], name=f"{node}: {st.joint}/{st.constraint}",
                    hardware_id=st.joint, message=st.message,
                    values=[KeyValue(key=k, value=v) for k, v in st.values]))
        inputs = DiagnosticStatus(
            level=DiagnosticStatus.WARN if self._last_unknown else DiagnosticStatus.OK,
            name=f"{node}: inputs", hardware_id=node,
            message=self._last_unknown or "ok",
            values=[KeyValue(key="count.messages", value=str(self.messages)),
                    KeyValue(key="count.unknown_joints", value=str(self.unknown_joints))])
        self._last_unknown = ""
        arr.status.append(inputs)
        self._diag_pub.publish(arr)
        self._publish_fault_if_changed(always=True)

    def _on_reset(self, request, response):
        answers = [sup.clear_faults() for sup in self.supervisors.values()]
        response.success = all(ok for ok, _ in answers)
        response.message = "; ".join(why for ok, why in answers if not ok) or "faults cleared"
        self._publish_fault_if_changed()
        return response

    def _on_set(self, params) -> SetParametersResult:
        # rclpy has refused changes to read-only parameters (joints, qos_depth) already.
        try:
            config = MonitorConfig.from_mapping(values(self, self._names, params))
        except ParameterError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        for joint in config.joints:
            for c, ch in self.supervisors[joint.name].monitor.channels.items():
                if ch.state.latched and c not in joint.constraints:
                    return SetParametersResult(successful=False, reason=(
                        f"{joint.name}.constraints: {c} has a latched fault; reset it before "
                        f"disabling the constraint"))
        self._apply(config)
        return SetParametersResult(successful=True)

    def _apply(self, config: MonitorConfig) -> None:
        """Re-initialise only what the change touches, keeping latched faults."""
        old = self.config
        changed = {f.name for f in fields(old.settings)
                   if getattr(old.settings, f.name) != getattr(config.settings, f.name)}
        rebuild_all = bool(changed - _LIVE_SETTINGS)
        for new_joint, old_joint in zip(config.joints, old.joints):
            if rebuild_all or new_joint != old_joint:
                sup = JointSupervisor(new_joint, config.settings)
                sup.inherit(self.supervisors[new_joint.name])
                self.supervisors[new_joint.name] = sup
                self.get_logger().info(f"{new_joint.name}: re-initialised, warming up")
            else:
                self.supervisors[new_joint.name].settings = config.settings
        self.config = config
        self._wanted = self._signals_by_joint()
        if "diagnostic_period_s" in changed:
            self._diag_timer.cancel()
            self._diag_timer = self.create_timer(config.settings.diagnostic_period_s,
                                                 self._on_period, clock=self._steady)


def main(args=None) -> int:
    """``ros2 run sea_diagnostics monitor``."""
    return run(MonitorNode, args)


if __name__ == "__main__":
    sys.exit(main())
