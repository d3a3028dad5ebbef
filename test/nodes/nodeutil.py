"""Fixtures for node tests: the nodes in one executor, a listener, a publisher of crafted input."""
import math
from pathlib import Path

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from std_srvs.srv import Trigger

from rosutil import spin_until
from sea_diagnostics.io.topics import TOPICS
from sea_diagnostics.nodes.conversions import joint_state_messages, ns_to_stamp

CONFIG = Path(__file__).resolve().parents[2] / "config"
MONITOR_YAML = str(CONFIG / "paper_monitor.yaml")
SIMULATOR_YAML = str(CONFIG / "paper_simulator.yaml")


class Listener:
    """Records /diagnostics, sensor_fault and ~/suspects; calls ~/reset_faults."""

    def __init__(self, ctx, executor, monitor_name="sea_monitor"):
        self.node = rclpy.create_node("test_listener", context=ctx)
        self.diags, self.flags = [], []
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self.diags.append, 50)
        self.node.create_subscription(
            Bool, "sensor_fault", self.flags.append,
            QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.suspects = []
        self.node.create_subscription(
            JointState, f"/{monitor_name}/suspects", self.suspects.append,
            QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.reset_client = self.node.create_client(Trigger, f"/{monitor_name}/reset_faults")
        self.executor = executor
        executor.add_node(self.node)

    def status(self, name):
        """Return the latest DiagnosticStatus called ``name``, or None."""
        for arr in reversed(self.diags):
            for st in arr.status:
                if st.name == name:
                    return st
        return None

    def wait_status(self, name, predicate, timeout_s=10.0):
        """Spin until the latest status ``name`` satisfies ``predicate``; return it."""
        def ok():
            st = self.status(name)
            return st is not None and predicate(st)
        spin_until(self.executor, ok, timeout_s)
        return self.status(name)

    def reset(self, timeout_s=5.0):
        assert self.reset_client.wait_for_service(timeout_sec=timeout_s)
        future = self.reset_client.call_async(Trigger.Request())
        spin_until(self.executor, future.done, timeout_s)
        return future.result()


def kv(status):
    """Return the KeyValues of a status as a dict."""
    return {v.key: v.value for v in status.values}


class Feeder:
    """Publishes crafted JointState messages on the five input topics."""

    def __init__(self, ctx, executor):
        self.node = rclpy.create_node("test_feeder", context=ctx)
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        self.pubs = {t: self.node.create_publisher(JointState, t, qos) for t in TOPICS}
        executor.add_node(self.node)

    def publish(self, stamp_ns, names, values, topics=TOPICS):
        """Publish ``values`` (signal -> one float per name) at ``stamp_ns`` on ``topics``."""
        for topic, msg in joint_state_messages(names, ns_to_stamp(stamp_ns), values).items():
            if topic in topics:
                self.pubs[topic].publish(msg)

    def publish_raw(self, topic, msg):
        self.pubs[topic].publish(msg)


def resting_values(joint, theta_l=1.2, tau=10.0):
    """Return readings of a joint at rest, all three constraints met exactly (r1 = r2 = r3 = 0)."""
    i_m = tau / (joint.k_t * joint.gear_ratio)
    return {"theta_l": theta_l, "theta_m": joint.gear_ratio * (theta_l + tau / joint.k_eq),
            "dtheta_m": 0.0, "tau_sea": tau, "i_m": i_m, "v_m": joint.resistance * i_m}


def status_name(joint, constraint, node="sea_monitor"):
    return f"{node}: {joint}/{constraint}"


def is_nan(text):
    return math.isnan(float(text))
