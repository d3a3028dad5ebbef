"""
``sea_monitor``: the sensor diagnostics of SEA joints, by the contract of ``docs/design.md``.

Subscribes (best effort, depth ``qos_depth``) to ``joint_states``, ``motor_states``,
``sea_torque``, ``motor_current`` and ``motor_voltage``; publishes ``/diagnostics`` every
``diagnostic_period_s``, ``sensor_fault`` (reliable, transient local) on every change and every
period, ``~/suspects`` (the isolation, reliable, transient local, on change) and
``~/residuals`` (every ``residual_decimation``-th sample); serves
``~/reset_faults``. A parameter change is judged by the runtime-change policy
(:mod:`sea_diagnostics.online.policy`; ``runtime_change_policy``, read-only, ``locked`` by
default, whose parameters are declared read-only), and every accepted change and reset is
logged at WARN and counted in the ``<node>: audit`` status. All logic lives in
:mod:`sea_diagnostics.online` and below; this node only translates.
"""
from __future__ import annotations

import math
import struct
import sys
import time
from dataclasses import fields

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from ..core.kernel import prepare
from ..core.params import JOINTS_PARAM, MonitorConfig, MonitorSettings, monitor_parameters
from ..core.validation import ParameterError, require_joint_names
from ..io.cdr import JointStateReader, OversizedMessage
from ..io.diagnostics_cdr import DiagnosticArrayEncoder
from ..io.param_files import MONITOR_NODE
from ..io.topics import TOPICS
from ..online.policy import (LOOSENING, NEUTRAL_KEYS, POLICY_PARAM, Change, describe,
                             direction, review)
from ..online.group import group_supervisors
from ..online.supervisor import Health, JointSupervisor
from .conversions import ReadingSplitter, ns_to_stamp
from .isolation_worker import IsolationWorker
from .parameters import declare, values
from .spinning import run

__all__ = ["LEVELS", "MAX_NAMES", "MonitorNode", "main"]

OK, WARN, ERROR, STALE = (DiagnosticStatus.OK[0], DiagnosticStatus.WARN[0],
                          DiagnosticStatus.ERROR[0], DiagnosticStatus.STALE[0])
LEVELS = {Health.OK: OK, Health.WARN: WARN, Health.ERROR: ERROR, Health.STALE: STALE}
"""Each health's ``DiagnosticStatus`` level, as an int."""

MAX_NAMES = 1024
"""A message naming more joints than this is ignored and counted, at a cost that does not
grow with its size (a driver bug or an attack, not a robot)."""
ISO_STATUS_S = 0.1
"""While a joint's isolator judges, the isolation thread works its status out again at most this
often [s] (of sample stamps), for diagnostics that come while it works."""
GIL_SWITCH_S = 0.0005
"""The interpreter's switch interval in the monitor's process [s] (the default is 5 ms): how
long a message waits at most for the isolation thread to give the interpreter up."""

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
        declare(self, {POLICY_PARAM: table.pop(POLICY_PARAM)})
        self.policy = MonitorSettings.from_mapping(
            {POLICY_PARAM: self.get_parameter(POLICY_PARAM).value}).runtime_change_policy
        locked = {n for n in table if n not in NEUTRAL_KEYS} if self.policy == "locked" \
            else set()
        declare(self, table, locked)
        self._names = ["joints", POLICY_PARAM, *table]
        self._joint_names = tuple(joints)
        self.config = MonitorConfig.from_mapping(values(self, self._names))
        self.supervisors = {j.name: JointSupervisor(j, self.config.settings)
                            for j in self.config.joints}
        self._splitter = ReadingSplitter(self._signals_by_joint())
        # The isolators work on a thread of their own (nodes/isolation_worker.py).
        self._iso_status = {}  # joint -> its isolation status, as the worker last left it
        self._iso_status_s = {}  # joint -> the stamp it was worked out at [s]
        self._worker = IsolationWorker(self._after_isolation, self.get_logger().error)
        self._groups = self._grouped()
        # Compiled before the first message, which would otherwise wait for it (core/kernel).
        self.compiled = all([prepare(sup.monitor) for sup in self.supervisors.values()])
        self.get_logger().info("streaming step: " + ("compiled (numba)" if self.compiled
                                                     else "Python objects"))
        self.unknown_joints = 0
        self.oversized_messages = self.undecodable_messages = 0
        self.messages = 0
        self._last_unknown = ""
        self._residual_batch = {}  # stamp -> (names, r, e, limit) for one ~/residuals message
        self._fault_flag = None
        self._stale = False
        # the audit trail: counts, the last change, and a loosening not yet acknowledged
        self.changes_accepted = self.changes_refused = self.resets = 0
        self.resets_by_joint = dict.fromkeys(self.supervisors, 0)
        self._last_change = ""
        self._loosened = ""
        self.add_pre_set_parameters_callback(self._audit_read_only)
        self.add_on_set_parameters_callback(self._on_set)

        s = self.config.settings
        depth = s.qos_depth
        qos_in = QoSProfile(depth=depth, reliability=ReliabilityPolicy.BEST_EFFORT)
        # Raw: the messages are decoded here (io/cdr.py); rclpy's JointState objects cost a bare
        # subscriber about two fifths of its CPU, and a message naming too many joints is
        # refused from its count, before its names are decoded.
        self._readers = {t: JointStateReader(MAX_NAMES) for t in TOPICS}
        self._subs = [self.create_subscription(JointState, t,
                                               lambda m, t=t: self._on_message(t, m), qos_in,
                                               raw=True)
                      for t in TOPICS]
        self._diag_encoder = DiagnosticArrayEncoder()
        self._diag_pub = self.create_publisher(
            DiagnosticArray, "/diagnostics",
            QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        self._fault_pub = self.create_publisher(
            Bool, "sensor_fault",
            QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self._residual_pub = self.create_publisher(JointState, "~/residuals", depth)
        self._suspects_pub = self.create_publisher(
            JointState, "~/suspects",
            QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self._isolation = {}  # joint -> (fault, suspects) as ~/suspects last said
        self._joint_fault = {}  # joint -> fault raised, when the flag was last worked out
        self._reset_srv = self.create_service(Trigger, "~/reset_faults", self._on_reset)
        self._diag_timer = self.create_timer(s.diagnostic_period_s, self._on_period,
                                             clock=self._steady)
        self._watchdog = self.create_timer(min(s.stale_timeout_s / 5.0, 0.1),
                                           self._publish_fault_if_changed, clock=self._steady)
        self._publish_fault_if_changed()
        self._after_isolation(0.0, None)

    def destroy_node(self) -> None:
        """Stop the isolation thread (after the work queued), then the node."""
        self._worker.stop()
        super().destroy_node()

    # -- helpers ---------------------------------------------------------------------------

    def _now_s(self) -> float:
        # Steady time for receive times and staleness: with use_sim_time a stopped /clock
        # must not freeze the watchdog.
        # time.monotonic reads the clock rclpy's STEADY_TIME reads (CLOCK_MONOTONIC), without
        # building a Time: a twentieth of the message callback's cost.
        return time.monotonic()

    def _grouped(self) -> list:
        """Group the supervisors; their banks wait for the isolation thread when they must."""
        groups = group_supervisors(self.supervisors.values())
        for group in groups:
            group.bank.await_handed_over = self._worker.wait_idle
        return groups

    def _after_isolation(self, stamp_s: float, joints) -> None:
        """
        After the isolators took a message's samples: ``~/suspects``, some statuses.

        The isolation statuses of the joints whose suspects or fault changed, for diagnostics
        that come while the isolators work (between batches they are read afresh).
        """
        changed = set(self._publish_suspects_if_changed(stamp_s, joints))
        for name in self.supervisors if joints is None else joints:
            # Changed, or its evidence moving while it judges: at most every ISO_STATUS_S.
            if name in changed or (self.supervisors[name].monitor.isolator.active and
                                   stamp_s - self._iso_status_s.get(name, -math.inf)
                                   >= ISO_STATUS_S):
                self._iso_status[name] = self.supervisors[name].isolation_status()
                self._iso_status_s[name] = stamp_s

    def _signals_by_joint(self) -> dict:
        return {n: set(sup.monitor.inputs) for n, sup in self.supervisors.items()}

    def _publish_fault_if_changed(self, always: bool = False) -> None:
        now = self._now_s()
        self._stale = self.config.settings.stale_is_fault and any(
            sup.any_stale(now) for sup in self.supervisors.values())
        # Refreshed here, so that a change made outside a message (a reset) is seen by the
        # next message's check.
        self._joint_fault = {j: sup.fault for j, sup in self.supervisors.items()}
        flag = self._stale or any(self._joint_fault.values())
        if always or flag != self._fault_flag:
            self._fault_flag = flag
            self._fault_pub.publish(Bool(data=flag))

    def _publish_suspects_if_changed(self, stamp_s: float, joints=None) -> list:
        """
        Publish ``~/suspects`` when some joint's suspects or fault state changed.

        Only ``joints`` (default: all) can have changed: a message looks at the joints it
        carried. One ``JointState`` for every joint: ``name`` ``<joint>/<signal>`` for each
        signal its constraints read, ``position`` 1.0 for a suspect and 0.0 otherwise,
        ``effort`` the hypothesis' largest mismatch over its allowance (above 1 contradicts
        it), stamped with the sample that changed it. Returns the joints that changed.
        """
        changed = []
        for name in self.supervisors if joints is None else joints:
            sup = self.supervisors[name]
            fz = sup.monitor.frozen  # (its frozen sensors change the suspects too)
            state = (sup.fault, sup.monitor.isolator.mask, fz.frozen if fz is not None else ())
            if self._isolation.get(name) != state:
                self._isolation[name] = state
                changed.append(name)
        if not changed:
            return changed
        msg = JointState()
        msg.header.stamp = ns_to_stamp(max(0, round(stamp_s * 1e9)))
        for name, sup in self.supervisors.items():
            iso = sup.monitor.isolator
            suspects = sup.monitor.suspects
            for sig in iso.signals:
                msg.name.append(f"{name}/{sig}")
                msg.position.append(1.0 if sig in suspects else 0.0)
                msg.effort.append(iso.evidence[sig].worst)
        self._suspects_pub.publish(msg)
        return changed

    # -- callbacks -------------------------------------------------------------------------

    def _on_message(self, topic: str, data: bytes) -> None:
        """Take one serialised ``JointState`` of ``topic``."""
        self.messages += 1
        try:
            stamp, names, arrays = self._readers[topic].read(data)
        except OversizedMessage as e:
            self.oversized_messages += 1
            self._last_unknown = f"{topic}: {e}: ignored"
            return
        except (ValueError, struct.error, UnicodeDecodeError) as e:
            # DDS delivers what a publisher serialised; a foreign one may send invalid UTF-8.
            self.undecodable_messages += 1
            self._last_unknown = f"{topic}: a message that is not a JointState ({e}): ignored"
            return
        now = self._now_s()
        self._worker.settle_done()  # (the banks are told here what the thread has taken)
        attention = self._take(topic, stamp, names, arrays, now)
        for sup in attention:
            while sup.latches:
                c, at_s = sup.latches.pop(0)
                self.get_logger().error(f"{sup.name}/{c}: fault latched at {at_s:.6f} s: "
                                        f"{sup.latch_reason(c)}")
        if self._residual_batch:
            self._flush_residuals()

    def _take(self, topic: str, stamp: float, names, arrays, now: float) -> list:
        """Step the groups by one message; publish the fault flag; hand the isolation over."""
        splitter = self._splitter
        absent, unknown = splitter.issues(topic, names)
        if unknown:
            self.unknown_joints += 1
            more = f" ... ({len(unknown)} names)" if len(unknown) > 5 else ""
            self._last_unknown = f"{topic}: unknown joints {', '.join(unknown[:5])}{more}"
        readings = None  # joint -> {signal: value}, split only if a group needs it so
        attention = []  # supervisors whose faults or isolation can have changed
        batch = self._residual_batch
        for group in self._groups:  # one stamp join for the joints that come alike
            # All members in the message and joined (the usual case): their readings by
            # signal, without a mapping per joint. The isolation's part of the samples waits
            # until the fault flag is out (below).
            columns = None if absent or not group.all_joined else \
                splitter.columns(topic, names, arrays, group.names)
            if columns is not None:
                taken = group.add_columns(stamp, columns, now, topic, defer=True)
            else:
                if readings is None:
                    readings, missing, _ = splitter.split(topic, names, arrays)
                    for joint, why in missing.items():
                        self.supervisors[joint].note_missing(topic, why)
                taken = group.add(stamp, readings, now, topic, defer=True)
            for stamp_s, *rows in taken.residuals:  # one ~/residuals message per stamp
                for mine, theirs in zip(batch.setdefault(stamp_s, ([], [], [], [])), rows):
                    mine += theirs
            attention += taken.attention
        # Latched faults change here; staleness is the watchdog's (cheaper per message).
        if attention and any(self._joint_fault.get(sup.name) != sup.fault
                             for sup in attention):
            self._publish_fault_if_changed()
        work = [group.hand_over() for group in self._groups if group.bank.deferred]
        if work or attention:
            self._worker.put(work, stamp, [sup.name for sup in attention])
        return attention

    def _flush_residuals(self) -> None:
        """Publish what a message's samples gave: one message per stamp, all joints in it."""
        for stamp_s in sorted(self._residual_batch):
            names, r, e, limit = self._residual_batch[stamp_s]
            msg = JointState()
            msg.header.stamp = ns_to_stamp(round(stamp_s * 1e9))
            msg.name, msg.position, msg.velocity, msg.effort = names, r, e, limit
            self._residual_pub.publish(msg)
        self._residual_batch.clear()

    def _on_period(self) -> None:
        now = self._now_s()
        node = self.get_name()
        # The isolation's statuses afresh while the isolation thread is between batches,
        # else as it left them (no wait here for its work).
        fresh = self._worker.lock.acquire(blocking=False)
        try:
            statuses = [st for name, sup in self.supervisors.items()
                        for st in sup.statuses(now, None if fresh
                                               else self._iso_status.get(name))]
        finally:
            if fresh:
                self._worker.lock.release()
        # (level, name, message, hardware_id, values) per status, written as CDR bytes
        # (io/diagnostics_cdr.py): as message objects the array took milliseconds.
        out = [(LEVELS[st.level], f"{node}: {st.joint}/{st.constraint}", st.message,
                st.joint, st.values) for st in statuses]
        inputs = [("count.messages", str(self.messages)),
                  ("count.unknown_joints", str(self.unknown_joints)),
                  ("count.oversized_messages", str(self.oversized_messages)),
                  ("count.undecodable_messages", str(self.undecodable_messages))]
        out.append((WARN if self._last_unknown else OK, f"{node}: inputs", self._last_unknown
                    or "ok", node, inputs))
        self._last_unknown = ""
        out.append(self._audit_status(node))
        self._diag_pub.publish(self._diag_encoder.encode(self.get_clock().now().nanoseconds,
                                                         out))
        self._publish_fault_if_changed(always=True)

    def _audit_status(self, node: str) -> tuple:
        """
        Return the monitor's own status: the policy, what was changed and reset, how often.

        As ``(level, name, message, hardware_id, values)``.
        """
        if self._loosened:
            level, message = WARN, (
                f"detection loosened at run time ({self._loosened}); ~/reset_faults "
                f"acknowledges it")
        else:
            level, message = OK, f"{POLICY_PARAM} {self.policy}"
        pairs = [(POLICY_PARAM, self.policy),
                 ("count.changes_accepted", str(self.changes_accepted)),
                 ("count.changes_refused", str(self.changes_refused)),
                 ("last_change", self._last_change or "none"),
                 ("count.resets", str(self.resets))]
        pairs += [(f"count.resets.{j}", str(n)) for j, n in self.resets_by_joint.items()]
        return level, f"{node}: audit", message, node, pairs

    def _on_reset(self, request, response):
        latched = {n: sup.latched() for n, sup in self.supervisors.items()}
        # The detectors here; an isolator forgets its evidence on the isolation thread, in
        # order with the samples handed to it (a reset does not wait for that work).
        answers = [sup.clear_faults(isolation=False) for sup in self.supervisors.values()]
        work = []
        for group in self._groups:
            items = [group.bank.hand_over_clear(k) for k, sup in enumerate(group.members)
                     if not sup.monitor.fault]
            if items:
                work.append((group.bank, items))
        response.success = all(ok for ok, _ in answers)
        response.message = "; ".join(why for ok, why in answers if not ok) or "faults cleared"
        cleared = {n: sorted(cs - self.supervisors[n].latched()) for n, cs in latched.items()}
        cleared = {n: cs for n, cs in cleared.items() if cs}
        for n in cleared:
            self.resets_by_joint[n] += 1
        if response.success:
            self.resets += 1
            what = "; ".join(f"{n}: {', '.join(cs)}" for n, cs in cleared.items()) or "none"
            ack = f"; acknowledged: {self._loosened}" if self._loosened else ""
            self._loosened = ""
            self.get_logger().warning(f"~/reset_faults accepted; latched faults cleared: "
                                      f"{what}{ack}")
        else:
            self.get_logger().warning(f"~/reset_faults refused: {response.message}")
        self._publish_fault_if_changed()
        self._worker.put(work, self.get_clock().now().nanoseconds * 1e-9, None)
        return response

    def _audit_read_only(self, params):
        """Log and count the attempts on read-only parameters, which rclpy refuses next."""
        for p in params:
            if self.has_parameter(p.name) and self.describe_parameter(p.name).read_only:
                old = self.get_parameter(p.name).value
                self.changes_refused += 1
                self.get_logger().warning(
                    f"parameter change refused: {p.name} is read-only ({POLICY_PARAM} "
                    f"{self.policy}): {old!r} -> {p.value!r}")
        return params

    def _on_set(self, params) -> SetParametersResult:
        # rclpy has refused changes to read-only parameters already (joints, qos_depth, and
        # every parameter that decides a fault under the locked policy).
        changes = [Change(p.name, self.get_parameter(p.name).value, p.value,
                          direction(p.name, self.get_parameter(p.name).value, p.value,
                                    self._joint_names))
                   for p in params if self.has_parameter(p.name)]
        ok, reason = review(self.policy, changes)
        if not ok:
            return self._refuse(reason)
        try:
            config = MonitorConfig.from_mapping(values(self, self._names, params))
        except ParameterError as exc:
            return self._refuse(str(exc))
        for joint in config.joints:
            for c, ch in self.supervisors[joint.name].monitor.channels.items():
                if ch.state.latched and c not in joint.constraints:
                    return self._refuse(f"{joint.name}.constraints: {c} has a latched fault; "
                                        f"reset it before disabling the constraint")
            frozen = self.supervisors[joint.name].monitor.frozen
            for s in frozen.frozen if frozen is not None else ():
                if joint.frozen_max_repeats[s] == 0:
                    return self._refuse(f"{joint.name}.frozen.max_repeats.{s}: {s} has a "
                                        f"latched frozen fault; reset it before switching the "
                                        f"check off")
        self._worker.wait_idle()
        self._apply(config)
        self._after_isolation(self.get_clock().now().nanoseconds * 1e-9, None)
        # (a re-initialised joint's status afresh, whether or not its suspects changed)
        self._iso_status = {n: sup.isolation_status() for n, sup in self.supervisors.items()}
        for c in changes:
            if c.old == c.new:
                continue
            self.changes_accepted += 1
            self._last_change = describe(c)
            self.get_logger().warning(f"parameter changed at run time: {describe(c)}")
            if c.direction in LOOSENING:
                self._loosened = describe(c)
        return SetParametersResult(successful=True)

    def _refuse(self, reason: str) -> SetParametersResult:
        self.changes_refused += 1
        self.get_logger().warning(f"parameter change refused: {reason}")
        return SetParametersResult(successful=False, reason=reason)

    def _apply(self, config: MonitorConfig) -> None:
        """Re-initialise only what the change touches, keeping latched faults."""
        old = self.config
        changed = {f.name for f in fields(old.settings)
                   if getattr(old.settings, f.name) != getattr(config.settings, f.name)}
        rebuild_all = bool(changed - _LIVE_SETTINGS)
        for group in self._groups:
            group.detach()  # each supervisor its own joiner, for inherit() and regrouping
        for new_joint, old_joint in zip(config.joints, old.joints):
            if rebuild_all or new_joint != old_joint:
                sup = JointSupervisor(new_joint, config.settings)
                prepare(sup.monitor)
                sup.inherit(self.supervisors[new_joint.name])
                self.supervisors[new_joint.name] = sup
                self.get_logger().info(f"{new_joint.name}: re-initialised, warming up")
            else:
                self.supervisors[new_joint.name].settings = config.settings
        self.config = config
        self._splitter = ReadingSplitter(self._signals_by_joint())
        self._groups = self._grouped()
        if "diagnostic_period_s" in changed:
            # Destroyed, not only cancelled: a cancelled timer stays with the node and its
            # clock, one more per change, for ever.
            self.destroy_timer(self._diag_timer)
            self._diag_timer = self.create_timer(config.settings.diagnostic_period_s,
                                                 self._on_period, clock=self._steady)


def main(args=None) -> int:
    """``ros2 run sea_diagnostics monitor``."""
    # The isolation thread gives the GIL up within this long when a message comes (the
    # interpreter's default is 5 ms) [s].
    sys.setswitchinterval(GIL_SWITCH_S)
    return run(MonitorNode, args)


if __name__ == "__main__":
    sys.exit(main())
