"""
Monitor throughput against a bare rclpy subscriber, measured side by side in one run.

For each load (N joints, cycles per second; five messages a cycle) a load generator process
publishes the input topics; the subject (the ``monitor`` node, or a bare subscriber with the
same subscriptions, QoS and executor loop) runs in a process of its own. Reported: the fraction
of messages delivered, the subject's CPU time per message (from /proc, over the run but its
first :data:`SETTLE_S`; the whole run's is logged), its resident memory,
and for the monitor the samples it had to bridge or restart over. The sustained rate is the
highest offered rate at which nothing was lost. ``--soak S`` runs the monitor for S seconds at
7 joints and 1 kHz with one topic missing every other second and samples its memory.

Run: .venv/bin/python bench/monitor_throughput.py [--quick] [--soak 600]
"""
import argparse
import copy
import json
import math
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
PY = sys.executable
CLK = os.sysconf("SC_CLK_TCK")
SETTLE_S = 2.0
"""Start of each run left out of the CPU figures [s]: the clock acquires the rate (about 1 s,
on the Python objects), the isolator's buffer fills (at most half the run)."""


def cpu_s(pid):
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / CLK


def rss_mb(pid):
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def monitor_yaml(joints, path, diagnostic_period_s=None, rate_hz=1000.0):
    doc = yaml.safe_load((ROOT / "config" / "paper_monitor.yaml").read_text())
    p = doc["sea_monitor"]["ros__parameters"]
    section = p.pop("sea_joint")
    p["joints"] = [f"j{k}" for k in range(joints)]
    for k in range(joints):
        p[f"j{k}"] = copy.deepcopy(section)  # rcl refuses YAML aliases
    p["stale_timeout_s"] = 5.0
    # configured for the offered rate, as a user would: the filters' rate, and half a period
    # to tell two samples apart (at 2 kHz, the 1 kHz tolerance would merge neighbours)
    p["sample_rate_hz"] = rate_hz
    p["sync_tolerance_s"] = 0.5 / rate_hz
    if diagnostic_period_s:
        p["diagnostic_period_s"] = diagnostic_period_s
    path.write_text(yaml.safe_dump(doc))


def last_inputs_count(diags):
    for arr in reversed(diags):
        for st in arr.status:
            if st.name.endswith(": inputs"):
                return {v.key: v.value for v in st.values}
    return {}


def losses(diags):
    """
    Sum the samples bridged, gap restarts and incomplete frames over joints.

    The counts of one constraint per joint are taken, as all see the same frames.
    """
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


def detection_stamps(arr, joint="j0"):
    """Return detection stamps [ns] of ``joint``'s latched constraints in a DiagnosticArray."""
    out = []
    for st in arr.status:
        if st.hardware_id != joint:
            continue
        kv = {v.key: v.value for v in st.values}
        if kv.get("latched") == "true" and kv.get("detection_stamp [s]", "nan") != "nan":
            out.append(round(float(kv["detection_stamp [s]"]) * 1e9))
    return out


def latencies(rises, diag_log, published):
    """
    Per fault-flag rise: (flag receive - stamp, flag receive - publication) [ms].

    ``rises``: receive times [ns] of sensor_fault turning true; ``diag_log``: (receive ns,
    DiagnosticArray); ``published``: stamp ns -> publication ns of the faulty samples.
    """
    stamps = np.array(sorted(published))
    out = []
    for k, rise in enumerate(rises):
        until = rises[k + 1] if k + 1 < len(rises) else math.inf
        dets = [d for t, arr in diag_log if rise <= t < until for d in detection_stamps(arr)]
        if not dets or not stamps.size:
            continue
        det = min(dets)
        near = stamps[np.argmin(np.abs(stamps - det))]
        if abs(near - det) > 2_000:  # 2 us: the stamp is printed with 6 decimals
            continue
        out.append(((rise - near) / 1e6, (rise - published[int(near)]) / 1e6))
    return out


def run_one(subject, joints, rate, seconds, env, drop_topic="", soak_sample_s=None,
            latency=False):
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.context import Context
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import Bool
    from std_srvs.srv import Trigger

    from sea_diagnostics.nodes.spinning import EventsExecutor

    with tempfile.TemporaryDirectory() as tmp:
        if subject == "monitor":
            cfg = Path(tmp) / "m.yaml"
            monitor_yaml(joints, cfg, diagnostic_period_s=0.1 if latency else None,
                         rate_hz=rate)
            cmd = [PY, "-m", "sea_diagnostics.nodes.monitor_node", "--ros-args",
                   "--params-file", str(cfg)]
        else:  # bare, or bare_raw
            raw = ["--raw"] if subject == "bare_raw" else []
            cmd = [PY, str(ROOT / "bench" / "_bare.py"), *raw]
        proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True)
        ctx = Context()
        rclpy.init(context=ctx, domain_id=int(env["ROS_DOMAIN_ID"]))
        node = rclpy.create_node("bench_rec", context=ctx)
        diags, diag_log, rises, flag = [], [], [], [False]
        pending_reset = []

        def on_diag(data):  # read after the run: decoding here took this process's CPU
            diag_log.append((time.time_ns(), data))

        def on_flag(msg):
            if msg.data and not flag[0]:
                rises.append(time.time_ns())
                pending_reset.append(time.monotonic() + 0.3)
            flag[0] = msg.data
        node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 50, raw=True)
        reset = None
        if latency:
            node.create_subscription(Bool, "sensor_fault", on_flag, QoSProfile(
                depth=1, reliability=ReliabilityPolicy.RELIABLE,
                durability=DurabilityPolicy.TRANSIENT_LOCAL))
            reset = node.create_client(Trigger, "/sea_monitor/reset_faults")
        ex = EventsExecutor(context=ctx)
        ex.add_node(node)
        try:
            time.sleep(2.0)  # imports and discovery
            rss = []
            extra = ["--fault-every-s", "0.5", "--burst-s", "0.001"] if latency else []
            load = subprocess.Popen([PY, str(ROOT / "bench" / "_load.py"), "--joints",
                                     str(joints), "--rate", str(rate), "--seconds",
                                     str(seconds), "--drop-topic", drop_topic, *extra],
                                    env=env, stdout=subprocess.PIPE, text=True)
            # read as it comes: the latency runs' JSON can outgrow the pipe, and the load
            # would wait on it for ever
            output = []
            reader = threading.Thread(target=lambda: output.append(load.stdout.read()))
            reader.start()
            c0 = cpu_s(proc.pid)
            t0 = time.monotonic()
            next_sample = t0
            cpu = []  # (monotonic time, the subject's CPU time [s]) while the load runs
            while load.poll() is None:
                cpu.append((time.monotonic(), cpu_s(proc.pid)))
                if proc.poll() is not None:
                    load.kill()
                    raise RuntimeError(f"{subject} exited: {proc.stderr.read()}")
                ex.spin_once(timeout_sec=0.01 if latency else 0.05)
                if pending_reset and time.monotonic() >= pending_reset[0]:
                    pending_reset.pop(0)
                    reset.call_async(Trigger.Request())
                if soak_sample_s and time.monotonic() >= next_sample:
                    rss.append((round(time.monotonic() - t0), rss_mb(proc.pid)))
                    next_sample += soak_sample_s
            reader.join()
            printed = output[0].strip().splitlines()
            first = printed[0].split() if printed else ["0", "nan", "nan"]
            sent, began, ended = int(first[0]), float(first[1]), float(first[2])
            published = {int(k): v for k, v in json.loads(printed[1]).items()} \
                if latency and len(printed) > 1 else {}
            end = time.monotonic() + 1.5
            while time.monotonic() < end:
                ex.spin_once(timeout_sec=0.05)
            c1 = cpu_s(proc.pid)
            mem = rss_mb(proc.pid)
            diag_log = [(t, deserialize_message(d, DiagnosticArray)) for t, d in diag_log]
            diags = [arr for _, arr in diag_log]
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
    delivered = got / offered if offered else 0.0
    steady_s, steady_cpu_s = steady_window(cpu, began + min(SETTLE_S, seconds / 2.0), ended)
    steady_msgs = delivered * 5 * rate * steady_s
    return {"subject": subject, "joints": joints, "rate_hz": rate, "offered": offered,
            "received": got, "delivered": delivered, "monitor_losses": lost,
            "cpu_us_per_msg": 1e6 * steady_cpu_s / steady_msgs if steady_msgs else math.nan,
            "cpu_fraction": steady_cpu_s / steady_s if steady_s else math.nan,
            "run_cpu_us_per_msg": 1e6 * (c1 - c0) / max(got, 1),
            "offered_per_s": offered / (ended - began), "taken_per_s": got / (ended - began),
            "rss_mb": mem, "rss_series": rss,
            "latency_ms": latencies(rises, diag_log, published) if latency else []}


def steady_window(samples, start, end) -> tuple:
    """
    Return the length [s] and the subject's CPU time [s] of the window [start, end].

    From the CPU ``samples`` (monotonic time, CPU time), the first at or after ``start`` and
    the last at or before ``end``: (0, 0) if none lie between.
    """
    inside = [(t, c) for t, c in samples if start <= t <= end]
    if len(inside) < 2:
        return 0.0, 0.0
    return inside[-1][0] - inside[0][0], inside[-1][1] - inside[0][1]


SATURATE_HZ = 8000.0
"""Cycles per second offered to measure the subjects' own rates (40,000 msg/s)."""

LEVELS = {1: (1000.0, 2000.0, 3000.0), 7: (1000.0, 1500.0, 2000.0, 3000.0),
          14: (500.0, 1000.0, 1500.0, 2000.0, 3000.0)}


def sustained(results, subject, joints, seconds):
    """
    Return the highest offered msg/s at which ``subject`` lost nothing.

    Also return whether a higher level lost something (else the figure is a lower bound).
    """
    rows = [r for r in results if r["subject"] == subject and r["joints"] == joints
            and not r["latency_ms"] and r["rate_hz"] != SATURATE_HZ]
    if not rows:
        return None, False
    levels = {}
    for r in rows:  # a level counts only if every run of it lost nothing
        ok = r["delivered"] >= 0.9999 and r["monitor_losses"] == 0
        levels[r["rate_hz"]] = levels.get(r["rate_hz"], True) and ok
    ok = [statistics.median(r["offered"] / seconds for r in rows if r["rate_hz"] == rate)
          for rate, good in levels.items() if good]
    best = max(ok) if ok else 0.0
    saturated = any(r["offered"] / seconds > best for r in rows)
    return best, saturated


def _log(text):
    print(text, file=sys.stderr, flush=True)


def measure(env, seconds, quick=False, trials=30, log=_log, joints_only=None):
    """
    Run every load level of :data:`LEVELS` for the bare subscriber and the monitor.

    The monitor's levels stop at its first loss. Then come the latency runs at 1 kHz. With
    ``joints_only``, only that many joints at 1 kHz, three times each, and no latency runs.
    """
    results = []
    levels = {7: (1000.0,)} if quick else LEVELS
    if joints_only:
        levels = {joints_only: (1000.0,)}
    for joints, rates in levels.items():
        lost = {"bare": False, "monitor": False}
        for rate in rates:
            # the 1 kHz level, whose costs the table reports, runs three times, the subjects
            # taking turns (with the raw bare subscriber), so that a slow spell of the
            # machine falls on all
            at1 = rate == 1000.0 and not quick
            subjects = ("bare", "bare_raw", "monitor") if at1 else ("bare", "monitor")
            for _ in range(3 if at1 else 1):
                for subject in subjects:
                    if lost.get(subject):
                        continue
                    r = run_one(subject, joints, rate, seconds, env)
                    results.append(r)
                    if subject in lost:
                        lost[subject] |= r["delivered"] < 0.9999 or r["monitor_losses"] > 0
                    log(f"{subject:8s} {joints:2d} joints {rate:6.0f} Hz: offered "
                        f"{r['offered']:6d} received {r['received']:6d} "
                        f"({100 * r['delivered']:.2f} %), losses "
                        f"{r['monitor_losses']}, CPU {r['cpu_us_per_msg']:.1f} us/msg "
                        f"({100 * r['cpu_fraction']:.0f} % of a core; whole run "
                        f"{r['run_cpu_us_per_msg']:.1f} us/msg), RSS {r['rss_mb']:.0f} MB")
    # saturated: offered more than either takes, so that what each gets through is measured
    for _ in range(1 if quick else 3):
        for subject in ("bare", "monitor"):
            r = run_one(subject, joints_only or 7, SATURATE_HZ, seconds, env)
            results.append(r)
            log(f"{subject:8s} {r['joints']:2d} joints offered {r['offered_per_s']:,.0f} msg/s: "
                f"took {r['taken_per_s']:,.0f} msg/s, CPU {100 * r['cpu_fraction']:.0f} % "
                f"of a core")
    for joints in (() if joints_only else (1,) if quick else (1, 7, 14)):
        n = 2 if quick else trials
        r = run_one("monitor", joints, 1000.0, 4.5 + 0.5 * n, env, latency=True)
        results.append(r)
        lat = np.array(r["latency_ms"])
        log(f"latency {joints:2d} joints: {len(lat)} faults, stamp->flag median "
            f"{np.median(lat[:, 0]) if lat.size else math.nan:.2f} ms")
    return results


def _rate(v, saturated):
    if v is None:
        return "-"
    return f"{v:,.0f}" if saturated else f">= {v:,.0f}"


def table(results, seconds) -> str:
    """Return the markdown table of :func:`measure`'s results."""
    lines = ["| joints at 1 kHz | bare: sustained msg/s | monitor: sustained msg/s | ratio | "
             "monitor at 1 kHz (median of 3 runs): delivered, CPU per message, share of a "
             "core, RSS | "
             "bare at 1 kHz: CPU per message, share of a core | monitor / bare | "
             "bare, raw bytes, at 1 kHz: CPU per message | "
             "latency stamp -> flag: median / p99 [ms] | "
             "publication -> flag: median / p99 [ms] |", "|" + "---|" * 10]
    for joints in sorted({r["joints"] for r in results}):
        bare, bare_sat = sustained(results, "bare", joints, seconds)
        mon, mon_sat = sustained(results, "monitor", joints, seconds)
        at1 = {}
        for subject in ("bare", "bare_raw", "monitor"):
            runs = [r for r in results if r["subject"] == subject and r["joints"] == joints
                    and r["rate_hz"] == 1000.0 and not r["latency_ms"]]
            if runs:  # medians over the runs of the level; the worst delivery
                at1[subject] = {k: statistics.median(r[k] for r in runs)
                                for k in ("cpu_us_per_msg", "cpu_fraction", "rss_mb")}
                at1[subject]["delivered"] = min(r["delivered"] for r in runs)
        lat = [r["latency_ms"] for r in results if r["joints"] == joints and r["latency_ms"]]
        lat = np.array(lat[0]) if lat else np.empty((0, 2))
        if bare and mon is not None and mon_sat:  # unknown while the monitor keeps up
            ratio = f"{'<= ' if not bare_sat else ''}{mon / bare:.2f}"
        else:
            ratio = "-"
        m, b, raw = at1.get("monitor"), at1.get("bare"), at1.get("bare_raw")
        cells = [str(joints), _rate(bare, bare_sat), _rate(mon, mon_sat), ratio,
                 f"{100 * m['delivered']:.1f} %, {m['cpu_us_per_msg']:.0f} µs, "
                 f"{100 * m['cpu_fraction']:.0f} %, {m['rss_mb']:.0f} MB" if m else "-",
                 f"{b['cpu_us_per_msg']:.0f} µs, {100 * b['cpu_fraction']:.0f} %" if b else "-",
                 f"{m['cpu_us_per_msg'] / b['cpu_us_per_msg']:.2f}" if m and b else "-",
                 f"{raw['cpu_us_per_msg']:.0f} µs" if raw else "-"]
        for col in (0, 1):
            cells.append(f"{np.median(lat[:, col]):.2f} / {np.percentile(lat[:, col], 99):.2f}"
                         + (f" ({len(lat)} faults)" if col == 0 else "") if len(lat) else "-")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def saturation_table(results) -> str:
    """Return the markdown table of the saturated runs: what each subject took per second."""
    runs = {s: [r for r in results if r["subject"] == s and r["rate_hz"] == SATURATE_HZ]
            for s in ("bare", "monitor")}
    if not runs["bare"] or not runs["monitor"]:
        return ""
    med = {s: {k: statistics.median(r[k] for r in rs)
               for k in ("offered_per_s", "taken_per_s", "cpu_fraction")}
           for s, rs in runs.items()}
    b, m = med["bare"], med["monitor"]
    return "\n".join([
        "| joints | offered msg/s | bare: taken msg/s, CPU | monitor: taken msg/s, CPU | "
        "ratio monitor / bare |", "|---|---|---|---|---|",
        f"| {runs['bare'][0]['joints']} | {b['offered_per_s']:,.0f} | "
        f"{b['taken_per_s']:,.0f}, {100 * b['cpu_fraction']:.0f} % | "
        f"{m['taken_per_s']:,.0f}, {100 * m['cpu_fraction']:.0f} % | "
        f"{m['taken_per_s'] / b['taken_per_s']:.2f} |", "",
        f"Saturated: {SATURATE_HZ:,.0f} cycles per second offered (one process publishing "
        f"pre-encoded messages), median of {len(runs['bare'])} runs each."])


def bench_env():
    """Environment of the bench processes: loopback only, a DDS domain of this run's own."""
    return dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                ROS_DOMAIN_ID=str(160 + os.getpid() % 50),
                PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))


def main():
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one short load level")
    ap.add_argument("--seconds", type=float, default=4.0, help="time per load level [s]")
    ap.add_argument("--soak", type=float, default=0.0, help="memory soak duration [s]")
    ap.add_argument("--json", help="write the results here")
    ap.add_argument("--joints", type=int, help="only this many joints at 1 kHz (bare and "
                    "monitor, 3 runs of --seconds each) and no latency runs")
    args = ap.parse_args()
    env = bench_env()
    if args.soak:
        results = [run_one("monitor", 7, 1000.0, args.soak, env, drop_topic="motor_current",
                           soak_sample_s=30.0)]
        print(json.dumps(results[0]))
    else:
        seconds = 2.0 if args.quick else args.seconds
        results = measure(env, seconds, args.quick, joints_only=args.joints)
        print(table(results, seconds))
        sat = saturation_table(results)
        if sat:
            print("\n" + sat)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
