"""Monitor throughput against a bare rclpy subscriber, measured side by side in one run.

For each load (N joints, cycles per second; five messages a cycle) a load generator process
publishes the input topics; the subject (the ``monitor`` node, or a bare subscriber with the
same subscriptions, QoS and executor loop) runs in a process of its own. Reported: the fraction
of messages delivered, the subject's CPU time per message (from /proc), its resident memory,
and for the monitor the samples it had to bridge or restart over. The sustained rate is the
highest offered rate at which nothing was lost. ``--soak S`` runs the monitor for S seconds at
7 joints and 1 kHz with one topic missing every other second and samples its memory.

Run: .venv/bin/python bench/monitor_throughput.py [--quick] [--soak 600]
"""
import argparse
import copy
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
PY = sys.executable
CLK = os.sysconf("SC_CLK_TCK")


def cpu_s(pid):
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK


def rss_mb(pid):
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def monitor_yaml(joints, path):
    doc = yaml.safe_load((ROOT / "config" / "paper_monitor.yaml").read_text())
    p = doc["sea_monitor"]["ros__parameters"]
    section = p.pop("sea_joint")
    p["joints"] = [f"j{k}" for k in range(joints)]
    for k in range(joints):
        p[f"j{k}"] = copy.deepcopy(section)  # rcl refuses YAML aliases
    p["stale_timeout_s"] = 5.0
    path.write_text(yaml.safe_dump(doc))


def last_inputs_count(diags):
    for arr in reversed(diags):
        for st in arr.status:
            if st.name.endswith(": inputs"):
                return {v.key: v.value for v in st.values}
    return {}


def losses(diags):
    """Samples bridged, gap restarts and incomplete frames, summed over joints (one
    constraint each, as all see the same frames)."""
    total = 0
    seen = set()
    for arr in reversed(diags):
        for st in arr.status:
            joint = st.hardware_id
            if st.name.endswith("/torsional_spring") and joint not in seen:
                seen.add(joint)
                kv = {v.key: v.value for v in st.values}
                total += sum(int(kv.get(k, 0)) for k in (
                    "count.bridged_samples", "count.gap_restarts", "count.incomplete_frames"))
        if seen:
            return total
    return total


def run_one(subject, joints, rate, seconds, env, drop_topic="", soak_sample_s=None):
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.context import Context
    from sea_diagnostics.nodes.spinning import EventsExecutor

    with tempfile.TemporaryDirectory() as tmp:
        if subject == "monitor":
            cfg = Path(tmp) / "m.yaml"
            monitor_yaml(joints, cfg)
            cmd = [PY, "-m", "sea_diagnostics.nodes.monitor_node", "--ros-args",
                   "--params-file", str(cfg)]
        else:
            cmd = [PY, str(ROOT / "bench" / "_bare.py")]
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True)
        ctx = Context()
        rclpy.init(context=ctx, domain_id=int(env["ROS_DOMAIN_ID"]))
        node = rclpy.create_node("bench_rec", context=ctx)
        diags = []
        node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 20)
        ex = EventsExecutor(context=ctx)
        ex.add_node(node)
        try:
            time.sleep(2.0)  # imports and discovery
            rss = []
            load = subprocess.Popen([PY, str(ROOT / "bench" / "_load.py"), "--joints",
                                     str(joints), "--rate", str(rate), "--seconds",
                                     str(seconds), "--drop-topic", drop_topic],
                                    env=env, stdout=subprocess.PIPE, text=True)
            c0 = cpu_s(proc.pid)
            t0 = time.monotonic()
            next_sample = t0
            while load.poll() is None:
                if proc.poll() is not None:
                    load.kill()
                    raise RuntimeError(f"{subject} exited: {proc.stderr.read()}")
                ex.spin_once(timeout_sec=0.05)
                if soak_sample_s and time.monotonic() >= next_sample:
                    rss.append((round(time.monotonic() - t0), rss_mb(proc.pid)))
                    next_sample += soak_sample_s
            sent = int(load.stdout.read().strip() or 0)
            end = time.monotonic() + 1.5
            while time.monotonic() < end:
                ex.spin_once(timeout_sec=0.05)
            c1 = cpu_s(proc.pid)
            mem = rss_mb(proc.pid)
        finally:
            proc.send_signal(signal.SIGINT)
            out, _ = proc.communicate(timeout=20)
            ex.shutdown()
            node.destroy_node()
            rclpy.try_shutdown(context=ctx)
    offered = sent * 5
    if subject == "monitor":
        got = int(last_inputs_count(diags).get("count.messages", 0))
        lost = losses(diags)
    else:
        got = int(out.strip().splitlines()[-1]) if out.strip() else 0
        lost = 0
    return {"subject": subject, "joints": joints, "rate_hz": rate, "offered": offered,
            "received": got, "delivered": got / offered if offered else 0.0,
            "monitor_losses": lost, "cpu_us_per_msg": 1e6 * (c1 - c0) / max(got, 1),
            "cpu_fraction": (c1 - c0) / seconds, "rss_mb": mem, "rss_series": rss}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one short load level")
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--soak", type=float, default=0.0, help="memory soak duration [s]")
    ap.add_argument("--json", help="write the results here")
    args = ap.parse_args()
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               ROS_DOMAIN_ID=str(160 + os.getpid() % 50),
               PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    results = []
    if args.soak:
        r = run_one("monitor", 7, 1000.0, args.soak, env, drop_topic="motor_current",
                    soak_sample_s=30.0)
        results.append(r)
        print(json.dumps(r))
    else:
        levels = [(7, 1000.0)] if args.quick else [(7, 1000.0), (7, 1500.0), (7, 2000.0),
                                                   (7, 3000.0)]
        seconds = 3.0 if args.quick else args.seconds
        for joints, rate in levels:
            for subject in ("bare", "monitor"):
                r = run_one(subject, joints, rate, seconds, env)
                results.append(r)
                print(f"{subject:8s} {joints} joints {rate:6.0f} Hz: offered {r['offered']:6d} "
                      f"received {r['received']:6d} ({100 * r['delivered']:.2f} %), "
                      f"monitor losses {r['monitor_losses']}, "
                      f"CPU {r['cpu_us_per_msg']:.1f} us/msg ({100 * r['cpu_fraction']:.0f} %"
                      f" of a core), RSS {r['rss_mb']:.0f} MB", flush=True)
        for subject in ("bare", "monitor"):
            ok = [r["offered"] / seconds for r in results if r["subject"] == subject
                  and r["delivered"] >= 0.9999 and r["monitor_losses"] == 0]
            print(f"{subject}: highest sustained rate with nothing lost: "
                  f"{max(ok) if ok else 0:.0f} msg/s", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
