"""
Soak: the monitor for a long run at 7 joints and 1 kHz with everything a robot's life throws at it.

The monitor (7 joints, the paper's parameters, the default ``locked`` runtime-change policy)
runs in a process of its own, its log going to a file (an hour of WARN lines would fill a
pipe nobody reads and block it). A load generator (``bench/_load.py``) publishes the five
topics at 1 kHz with a +100 N·m torque bias on a random joint (seeded) for 0.3 s every 6 s;
it stops and a new one starts every ``--segment-s`` (a driver restart: its stamps jump ahead,
the joints restart and warm up). This process, another node, resets latched faults 1 s after
the fault flag rises (and every second while it stays up), and every few seconds sets a
parameter the policy accepts (``diagnostic_period_s``) or one it refuses (a threshold raised,
latching off). Run it on an otherwise idle machine.

Reported: the monitor's RSS at start (after the first minute), middle and end, its largest
and its growth (the slope over the run after the first minute), and, sampled inside it each
minute (``bench/_memwatch``), the growth of Python's allocated memory blocks and of malloc's
bytes in use (a leak of objects, of C memory; neither: the allocators' free space); the
faults injected and the ones detected, by the monitor's own record (its ERROR line when a
fault latches, with the sample's stamp) and as a controller saw them (a latched status of
that joint in ``/diagnostics``), each within the fault or up to 0.2 s after it; the largest
delay of ``/diagnostics`` at the controller; the parameter changes accepted and refused, the
resets; the monitor's CPU; and whether it printed a traceback or died.

To attribute a growth of memory, ``--change-every-s``, ``--reset-every-s`` and
``--segment-s`` make one of a robot's events more frequent (or, large, absent).

Run: .venv/bin/python bench/soak.py [--minutes 60] [--quick] [--out FILE]
"""
import argparse
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from monitor_throughput import PY, ROOT, monitor_yaml, rss_mb

FAULT_EVERY_S, FAULT_LEN_S, RESET_AFTER_S = 6.0, 0.3, 1.0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--minutes", type=float, default=60.0)
    ap.add_argument("--segment-s", type=float, default=300.0,
                    help="the load generator is restarted this often [s]")
    ap.add_argument("--change-every-s", type=float, default=7.0,
                    help="a parameter change is attempted this often [s]")
    ap.add_argument("--reset-every-s", type=float, default=0.0,
                    help="also call ~/reset_faults this often, fault or not [s] (0: only "
                    "after a fault)")
    ap.add_argument("--rss-every-s", type=float, default=30.0,
                    help="the monitor's RSS is sampled this often [s]")
    ap.add_argument("--quick", action="store_true", help="2 minutes, segments of 40 s")
    ap.add_argument("--out", help="also write the table to this markdown file")
    args = ap.parse_args()
    if args.quick:
        args.minutes, args.segment_s = 2.0, 40.0
    text = run(args)
    print(text)
    if args.out:
        Path(args.out).write_text(text + "\n", encoding="utf-8")
    return 0


def run(args) -> str:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.context import Context
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Bool
    from std_srvs.srv import Trigger

    from sea_diagnostics.nodes.spinning import EventsExecutor

    env = dict(os.environ, ROS_DOMAIN_ID=str(60 + os.getpid() % 40))
    total_s = args.minutes * 60.0
    with tempfile.TemporaryDirectory() as tmp:
        cfg = Path(tmp) / "m.yaml"
        monitor_yaml(7, cfg)
        # (its log to a file: an hour of WARN lines would fill a pipe and block the monitor)
        log = open(Path(tmp) / "monitor.log", "w+", encoding="utf-8")
        # The monitor samples its own memory each minute (bench/_memwatch: what grows).
        watch = Path(tmp) / "memwatch.jsonl"
        proc = subprocess.Popen([PY, "-m", "sea_diagnostics.nodes.monitor_node", "--ros-args",
                                 "--params-file", str(cfg)],
                                env=dict(env, MEMWATCH=str(watch), PYTHONPATH=os.pathsep.join(
                                    p for p in (str(ROOT / "bench" / "_memwatch"), str(ROOT),
                                                env.get("PYTHONPATH")) if p)),
                                stdout=log, stderr=subprocess.STDOUT, text=True)
        ctx = Context()
        rclpy.init(context=ctx, domain_id=int(env["ROS_DOMAIN_ID"]))
        node = rclpy.create_node("soak_controller", context=ctx)
        detections = set()  # (joint, detection stamp ns)
        flag, reset_at, lag = [False], [], [0.0]

        def on_diag(arr):
            sent_s = arr.header.stamp.sec + arr.header.stamp.nanosec * 1e-9
            lag[0] = max(lag[0], time.time() - sent_s)
            for st in arr.status:
                kv = {v.key: v.value for v in st.values}
                if kv.get("latched") == "true" and kv.get("detection_stamp [s]", "nan") != "nan":
                    detections.add((st.hardware_id,
                                    round(float(kv["detection_stamp [s]"]) * 1e9)))

        def on_flag(msg):
            if msg.data and not flag[0]:
                reset_at.append(time.monotonic() + RESET_AFTER_S)
            flag[0] = msg.data
        node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 100)
        node.create_subscription(Bool, "sensor_fault", on_flag, QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL))
        reset = node.create_client(Trigger, "/sea_monitor/reset_faults")
        params = AsyncParameterClient(node, "sea_monitor")
        ex = EventsExecutor(context=ctx)
        ex.add_node(node)
        changes = {"accepted": 0, "refused": 0}
        resets = {"accepted": 0, "refused": 0}
        attempts = [Parameter("diagnostic_period_s", value=0.25),
                    Parameter("j3.threshold.torsional_spring", value=1e9),
                    Parameter("diagnostic_period_s", value=0.5),
                    Parameter("latch_faults", value=False)]
        episodes, rss = [], []
        try:
            time.sleep(2.0)  # imports and discovery
            t0 = time.monotonic()
            next_rss, next_change, k_change, seed = t0 + 60.0, t0 + 5.0, 0, 0
            next_reset = t0 + args.reset_every_s if args.reset_every_s > 0 else float("inf")
            futures = []
            while time.monotonic() - t0 < total_s:
                left = total_s - (time.monotonic() - t0)
                out_file = open(Path(tmp) / f"load{seed}.txt", "w+", encoding="utf-8")
                load = subprocess.Popen(
                    [PY, str(ROOT / "bench" / "_load.py"), "--joints", "7", "--rate", "1000",
                     "--seconds", str(min(args.segment_s, left)), "--fault-every-s",
                     str(FAULT_EVERY_S), "--fault-len-s", str(FAULT_LEN_S), "--fault-seed",
                     str(seed)], env=env, stdout=out_file, text=True)
                seed += 1
                while load.poll() is None:  # (its output goes to a file: a pipe would fill)
                    if proc.poll() is not None:
                        load.kill()
                        log.seek(0)
                        raise RuntimeError(f"the monitor exited: {log.read()[-2000:]}")
                    ex.spin_once(timeout_sec=0.05)
                    now = time.monotonic()
                    if reset_at and now >= reset_at[0]:
                        # (again every second while the flag stays up: a reset is refused
                        # while a residual is still over its threshold)
                        reset_at[:] = [now + RESET_AFTER_S] if flag[0] else []
                        futures.append(("reset", reset.call_async(Trigger.Request())))
                    if now >= next_reset:
                        next_reset = now + args.reset_every_s
                        futures.append(("reset", reset.call_async(Trigger.Request())))
                    if now >= next_change:
                        p = attempts[k_change % len(attempts)]
                        futures.append(("change", params.set_parameters([p])))
                        k_change, next_change = k_change + 1, now + args.change_every_s
                    if now >= next_rss:
                        rss.append((now - t0, rss_mb(proc.pid)))
                        next_rss += args.rss_every_s
                    for what, f in [x for x in futures if x[1].done()]:
                        futures.remove((what, f))
                        if what == "reset":
                            resets["accepted" if f.result().success else "refused"] += 1
                        else:
                            ok = f.result().results[0].successful
                            changes["accepted" if ok else "refused"] += 1
                out_file.seek(0)
                lines = out_file.read().strip().splitlines()
                out_file.close()
                episodes += json.loads(lines[2]) if len(lines) > 2 else []
            end = time.monotonic() + 3.0
            while time.monotonic() < end:
                ex.spin_once(timeout_sec=0.05)
            rss.append((time.monotonic() - t0, rss_mb(proc.pid)))
            alive = proc.poll() is None
            cpu_share = _cpu_s(proc.pid) / (time.monotonic() - t0)
        finally:
            proc.send_signal(signal.SIGINT)
            proc.wait(timeout=30)
            log.seek(0)
            err = log.read()
            log.close()
            inside = [json.loads(x) for x in watch.read_text(encoding="utf-8").splitlines()] \
                if watch.exists() else []
            ex.shutdown()
            node.destroy_node()
            rclpy.try_shutdown(context=ctx)
    # Detected: by the monitor's own record (its ERROR line when a fault latches), and as
    # a controller saw it (a latched status in /diagnostics); within the fault or 0.2 s after.
    latched = {(m[1], round(float(m[2]) * 1e9))
               for m in re.finditer(r"\]: (j\d+)/\w+: fault latched at ([\d.]+) s", err)}
    missed = [e for e in episodes if not _detected(e, latched)]
    unseen = [e for e in episodes if not _detected(e, detections)]
    if os.environ.get("SOAK_DEBUG"):
        Path(os.environ["SOAK_DEBUG"]).write_text(json.dumps(
            {"episodes": episodes, "latched": sorted(latched), "seen": sorted(detections),
             "rss": rss, "memwatch": inside, "log": err[-200000:]}))
    middle = min(rss, key=lambda r: abs(r[0] - total_s / 2.0))
    return "\n".join([
        f"Soak: {args.minutes:g} min at 7 joints and 1 kHz, the load generator restarted every "
        f"{args.segment_s:g} s.", "",
        "| quantity | value |", "|---|---|",
        f"| monitor RSS at start (1 min) / middle / end / largest [MB] | {rss[0][1]:.1f} / "
        f"{middle[1]:.1f} / {rss[-1][1]:.1f} / {max(r[1] for r in rss):.1f} |",
        f"| monitor RSS growth after the first minute (least-squares slope) [MB/h] | "
        f"{_slope_per_h(rss):+.2f} |",
        "| inside the monitor, growth after the first minute: Python memory blocks per hour; "
        f"malloc's bytes in use [MB/h] | {_growth(inside, 'python_blocks'):+,.0f}; "
        f"{_growth(inside, 'malloc_in_use_mb'):+.2f} |",
        f"| faults injected / detected (the monitor's log) / missed | {len(episodes)} / "
        f"{len(episodes) - len(missed)} / {len(missed)} |",
        f"| faults a controller saw latched in /diagnostics / did not | "
        f"{len(episodes) - len(unseen)} / {len(unseen)} |",
        f"| largest delay of /diagnostics at the controller [s] | {lag[0]:.2f} |",
        f"| parameter changes accepted / refused | {changes['accepted']} / "
        f"{changes['refused']} |",
        f"| resets accepted / refused | {resets['accepted']} / {resets['refused']} |",
        f"| monitor CPU, share of one core over the run | {100.0 * cpu_share:.0f} % |",
        f"| monitor alive at the end; tracebacks in its output | "
        f"{'yes' if alive else 'no'}; {err.count('Traceback')} |"])


def _slope_per_h(rss) -> float:
    """Return the least-squares slope of ``rss`` ((time [s], RSS [MB]) pairs) [MB/h]."""
    import numpy as np
    if len(rss) < 2:
        return 0.0
    t, m = np.asarray(rss, dtype=float).T
    return 3600.0 * float(np.polyfit(t, m, 1)[0]) if np.ptp(t) > 0 else 0.0


def _growth(samples, key) -> float:
    """Return the slope per hour of ``key`` in the monitor's memwatch ``samples`` (NaN: none)."""
    pairs = [(x["t_s"], x[key]) for x in samples]
    return _slope_per_h(pairs) if len(pairs) > 1 else float("nan")


def _cpu_s(pid: int) -> float:
    """Return the CPU time a process used so far [s] (user and system, from /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _detected(episode, detections) -> bool:
    """Whether a ``(joint, stamp ns)`` of ``detections`` is within ``episode`` or 0.2 s after."""
    start_ns, joint = episode
    return any(j == f"j{joint}" and start_ns <= d <= start_ns + (FAULT_LEN_S + 0.2) * 1e9
               for j, d in detections)


if __name__ == "__main__":
    sys.exit(main())
