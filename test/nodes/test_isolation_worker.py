"""
The monitor's isolation thread: the fault flag does not wait for the isolators' work.

A real MonitorNode in this process, its subscription callback given the paper's joint with a
torque bias (serialised messages, as DDS delivers them). The isolation thread is held (its
lock taken here) while the fault comes in: the callback must return, the flag go out, and the
isolators' work wait; once the thread may go on, it names the torque sensor, as the core does.
"""
import dataclasses
import threading

import numpy as np
import rclpy
from rclpy.context import Context
from std_srvs.srv import Trigger

from nodeutil import MONITOR_YAML
from sea_diagnostics.io.cdr import encode_joint_states
from sea_diagnostics.io.topics import SIGNAL_TOPICS
from sea_diagnostics.nodes.isolation_worker import IsolationWorker
from sea_diagnostics.nodes.monitor_node import MonitorNode
from sea_diagnostics.sim.faults import FaultSpec
from sea_diagnostics.sim.simulation import Simulation


def serialised(simulator_config, seconds):
    """``(topic, bytes)`` of the paper's joint, a 15 N·m torque bias from 3 s, in order."""
    sj = dataclasses.replace(simulator_config.joints[0],
                             fault=FaultSpec("tau_sea", "bias", 3.0, 15.0))
    data = Simulation(dataclasses.replace(simulator_config, joints=(sj,))).advance(
        int(seconds * 1000))[sj.name]
    stamps = 1000 * 10**9 + np.arange(data.t.size, dtype=np.int64) * 10**6
    fields = {}
    for s, (topic, field) in SIGNAL_TOPICS.items():
        if s in data.measured:
            fields.setdefault(topic, {})[field] = data.measured[s][:, None]
    enc = {t: encode_joint_states(stamps, [sj.name], f) for t, f in fields.items()}
    return [[(t, enc[t][k].tobytes()) for t in enc] for k in range(data.t.size)]


def test_the_fault_flag_goes_out_while_the_isolation_thread_is_held(simulator_config):
    frames = serialised(simulator_config, 3.3)
    ctx = Context()
    rclpy.init(args=["test", "--ros-args", "--params-file", MONITOR_YAML], context=ctx)
    try:
        node = MonitorNode(context=ctx)
        worker, sup = node._worker, node.supervisors["sea_joint"]
        for frame in frames[:2990]:
            for topic, data in frame:
                node._on_message(topic, data)
        worker.wait_idle()
        assert not sup.fault
        with worker.lock:  # the thread cannot take the isolators' work meanwhile
            for frame in frames[2990:]:
                for topic, data in frame:
                    node._on_message(topic, data)
            # The faults latched and the flag went out; the isolation waits, in order.
            assert sup.fault and node._fault_flag is True
            assert worker.pending > 0 and sup.monitor.suspects == ()
            assert node.supervisors["sea_joint"].isolation_status().message != \
                "faulty sensor: tau_sea"
            # Nor does a reset wait for the thread (refused here: the bias is still on).
            answer = []
            reset = threading.Thread(target=lambda: answer.append(
                node._on_reset(Trigger.Request(), Trigger.Response())))
            reset.start()
            reset.join(timeout=10.0)
            assert answer and not answer[0].success and "still above threshold" in \
                answer[0].message
        worker.wait_idle()
        assert sup.monitor.suspects == ("tau_sea",)
        assert node._iso_status["sea_joint"].message == "faulty sensor: tau_sea"
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)


def test_a_failed_batch_is_reported_and_the_thread_goes_on():
    reports, done, settled_on = [], [], set()

    class Broken:
        def isolate(self, item):
            if item == 7:
                raise ValueError(f"bad item {item}")
            done.append(("took", item))

        def recover(self, item):
            done.append(("recovered", item))

        def settle(self, item):
            done.append(item)
            settled_on.add(threading.current_thread())

    worker = IsolationWorker(lambda stamp, joints: done.append(("after", joints)),
                             reports.append)
    try:
        worker.put([(Broken(), [7, 8])], 12.5, ["j0"])
        worker.put([], 13.0, ["j1"])
        worker.wait_idle()
        assert reports == ["isolation failed on a sample stamped 12.500000 s: ValueError: "
                           "bad item 7"]
        # the failed one's isolator started afresh, the rest of the batch taken, and the next
        # batch done; all settled (a bank would wait for ever), on this thread, by the wait
        assert done == [("recovered", 7), ("took", 8), ("after", ["j0"]), ("after", ["j1"]),
                        7, 8] and worker.batches == 2
    finally:
        worker.stop()
    assert not worker._thread.is_alive()
    # After a stop (a message still delivered at a shutdown) the work is done at once.
    worker.put([(Broken(), [9])], 14.0, None)
    worker.wait_idle()
    assert done[-3:] == [("took", 9), ("after", None), 9] and worker.batches == 3
    # A bank's bookkeeping is only ever touched by its owner's thread.
    assert settled_on == {threading.current_thread()}
