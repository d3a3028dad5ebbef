"""
Every benchmark in one command: a markdown report, the machine and the software noted.

Runs each script of bench/ in a process of its own, one after the other (they would disturb
each other's timings), and writes their tables to ``--out`` (default
``results/benchmarks.md``). A full run also replaces the measured results in
``docs/benchmarks.md``, between the markers ``<!-- bench:begin -->`` and
``<!-- bench:end -->``. ``--quick`` runs every script in its short form, for the tests: the
harness, not the numbers; with ``--jobs N`` it runs N scripts at a time (only in the short
form, whose numbers mean nothing anyway). Each script's log (its standard error) goes next
to the report, as ``<script>.log``.

Run: .venv/bin/python bench/run_all.py [--quick [--jobs N]] [--out FILE]   (or: make bench)
"""
import argparse
import os
import platform
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from importlib import metadata
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BEGIN, END = "<!-- bench:begin -->", "<!-- bench:end -->"

SECTIONS = (
    # title, script, full arguments, quick arguments, how to read it
    ("Numeric core", "core_cost.py", [],
     ["--quick", "--joints", "1,7", "--seconds", "4", "--repeats", "1"],
     "Streaming is the node's path (one sample of each joint at a time), compiled "
     "(core/kernel.py) or by the Python objects alone; batch is `analyze`'s. All three are the "
     "same algorithm, tested equal."),
    ("The node's own cost against joints", "callback_cost.py", [],
     ["--joints", "1,7", "--seconds", "1", "--repeats", "1"],
     "The monitor node's message callback called directly (decoding, joining, the monitors, "
     "the diagnostics' bookkeeping, `~/residuals`), without rclpy's executor or DDS, which a "
     "bare subscriber pays too: per message, per frame and per joint-sample."),
    ("Cost against joints: core, callback, node", "scale.py", [],
     ["--joints", "1", "--repeats", "1", "--seconds", "2.5"],
     "Per frame (five messages at 1 kHz) against the number of joints: the numeric core's "
     "`MonitorBank.step_frame`, the node's callback called directly, and the node's CPU "
     "through DDS beside a bare rclpy subscriber's, the two taking turns; `--figure` draws "
     "them."),
    ("Compiled step's start-up", "jit_startup.py", [], ["--repeats", "1"],
     "What numba costs a node's start: compiling the streaming step on the first start after "
     "an install (cold cache), loading it on every later one (warm cache), against the Python "
     "objects alone."),
    ("Simulated joint", "plant_speed.py", ["--repeats", "5"], ["--seconds", "2", "--repeats", "1"],
     "Simulated time over wall-clock time for one joint with sensors and a fault; the target "
     "is at least 20x."),
    ("Monitor throughput and latency", "monitor_throughput.py", [], ["--quick"],
     "Sustained: the highest offered load (five messages per cycle, all joints in each) at "
     "which nothing was lost, the monitor and a bare rclpy subscriber with the same "
     "subscriptions, QoS and executor loop measured side by side in one run; `>=` means the "
     "highest load offered, not saturated. CPU per message and share of a core leave out "
     "each run's first 2 s (the clock acquiring the rate, on the Python objects). The second "
     "table offers more than either subject takes, from a generator publishing pre-encoded "
     "messages, and measures what each gets through. Latency: a +100 N·m torque bias on one "
     "joint every 0.5 s, from the stamp (or the publication) of the sample on which the "
     "monitor detected it to the arrival of `sensor_fault` = true in another process."),
    ("Fault flag latency while the isolators work", "isolation_latency.py",
     ["--repeats", "3"], ["--joints", "1", "--seconds", "5"],
     "The monitor node's callback given 14 joints' messages paced at 1 kHz in real time, a "
     "+100 N·m torque bias on a joint every 0.5 s and a reset 0.3 s after each (so the "
     "isolators start over their buffers and judge all the time, on their own thread): from "
     "the arrival of the cycle that raised `sensor_fault` to the end of its callback, and how "
     "far the callback ran behind the arrivals. No DDS: the node's own part."),
    ("Isolation when a reader loses messages", "lossy_isolation.py", [],
     ["--seeds", "100:101", "--longest-ms", "60"],
     "The paper's joint with a fault from 3 s through one `JointSupervisor`, message by "
     "message; three times after the onset the reader stalls and loses a stretch of every "
     "topic, each starting up to two samples apart, so the frames about it are incomplete. "
     "Per fault and stall length, over 20 seeds: the faulty sensor the only suspect, "
     "ambiguous with it, or left out."),
    ("Detection statistics", "detection.py", [], ["--quick"],
     "A row is one sensor, fault kind and size over seeded trials with random trajectories, "
     "loads and noise: how many trials a constraint reading that sensor detected, and how long "
     "after the fault's start. False alarms count every rise of a fault in healthy runs."),
    ("Offline analysis", "analyze_speed.py", ["--minutes", "15"],
     ["--minutes", "0.2", "--repeats", "1"],
     "The whole `sea-diagnostics analyze` command on an MCAP recording of 7 joints at 1 kHz, "
     "15 min of it; docs/benchmarks.md gives the measured full hour (under four times this, "
     "as the start-up is paid once)."),
    ("Calibration payoff", "calibration_payoff.py", [], ["--quick"],
     "What `calibrate` on 60 s of healthy data changes on the paper's plant."),
    ("Spring characteristic", "spring.py", [], ["--quick"],
     "The paper's plant and a curved spring, each calibrated on 120 s of one run with the "
     "characteristic `calibrate` chooses and with the linear K_eq, evaluated on other random "
     "joints: false alarms, the least threshold with none, the torque-bias detection limit."),
    ("Irregular logs", "irregular.py", [], ["--quick"],
     "One run of the paper's plant logged at 1 kHz and by an irregular logger (545 Hz on "
     "average, intervals 0.7-16 ms, 200 ms pauses): the parameters each calibrates, and, on "
     "other random joints, false alarms and torque-bias detection with each log."),
    ("Calibration speed", "calibrate_speed.py", [], ["--minutes", "0.5"],
     "The whole `sea-diagnostics calibrate` command on an hour of 7 joints at 1 kHz, in one "
     "process and in one per core, from one recording and from four; the targets are under a "
     "minute and at most 500 MB."),
    ("Realistic profile", "realistic.py", [], ["--quick"],
     "config/realistic_simulator.yaml with random trajectories, loads, payloads, warm "
     "starts and the node's stamp timing: calibrated on some joints, evaluated on 100 h of "
     "others and on bias and stuck faults; nothing tuned on the evaluation streams."),
    ("Abusive input", "abuse.py", [], ["--quick"],
     "The monitor's callback on messages with many names and on the fuzz test's malformed "
     "messages, and its memory under floods of unknown joints and of frames that never "
     "complete."),
)


def machine() -> str:
    """Markdown lines: CPU, cores, memory, OS, Python and the key packages."""
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
        mem_kb = next(int(line.split()[1]) for line in
                      Path("/proc/meminfo").read_text().splitlines()
                      if line.startswith("MemTotal"))
        mem = f"{mem_kb / 2 ** 20:.1f} GiB"
    except (OSError, StopIteration):
        mem = "unknown"
    versions = []
    for pkg in ("ros-jazzy-rclpy", "ros-jazzy-rmw-fastrtps-cpp", "numpy", "scipy", "mcap",
                "mcap-ros2-support", "zstandard"):
        try:
            versions.append(f"{pkg} {metadata.version(pkg)}")
        except metadata.PackageNotFoundError:
            pass
    rmw = os.environ.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp (default)")
    return "\n".join([
        f"- machine: {cpu}, {os.cpu_count()} cores, {mem}; {platform.platform()}",
        f"- Python {platform.python_version()}; {', '.join(versions)}; RMW {rmw}",
    ])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="every bench in its short form")
    ap.add_argument("--out", default=str(ROOT / "results" / "benchmarks.md"))
    ap.add_argument("--jobs", type=int, default=1,
                    help="with --quick: scripts run at a time (default 1)")
    args = ap.parse_args()
    if args.jobs < 1 or (args.jobs > 1 and not args.quick):
        ap.error(f"--jobs must be 1, or more with --quick (timings would disturb each other), "
                 f"got {args.jobs}")
    t0 = time.perf_counter()
    out_dir = Path(args.out).parent
    out_dir.mkdir(parents=True, exist_ok=True)
    parts = [f"Measured by `bench/run_all.py{' --quick' if args.quick else ''}`.", "",
             machine()]

    def bench(section):
        title, script, full, quick, _ = section
        print(f"== {title} ({script}) ...", file=sys.stderr, flush=True)
        start = time.perf_counter()
        done = subprocess.run([sys.executable, str(ROOT / "bench" / script),
                               *(quick if args.quick else full)],
                              capture_output=True, text=True, cwd=ROOT)
        (out_dir / f"{Path(script).stem}.log").write_text(done.stderr, encoding="utf-8")
        return done, time.perf_counter() - start

    with ThreadPoolExecutor(max_workers=args.jobs) as pool:
        # (in order: with one job each script runs alone, as the timings need)
        for (title, script, _, _, reading), (done, took_s) in zip(
                SECTIONS, pool.map(bench, SECTIONS)):
            if done.returncode != 0:
                print(done.stdout + done.stderr, file=sys.stderr)
                print(f"error: bench/{script} failed with exit {done.returncode}",
                      file=sys.stderr)
                return 1
            parts += ["", f"### {title}", "", reading, "", done.stdout.strip(), "",
                      f"({script}: {took_s:.0f} s)"]
    parts += ["", f"All benchmarks: {time.perf_counter() - t0:.0f} s."]
    report = "\n".join(parts) + "\n"
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(report, encoding="utf-8")
    print(f"wrote {out}", file=sys.stderr)
    if not args.quick:
        doc = ROOT / "docs" / "benchmarks.md"
        text = doc.read_text(encoding="utf-8")
        if BEGIN in text and END in text:
            head, rest = text.split(BEGIN, 1)
            _, tail = rest.split(END, 1)
            doc.write_text(f"{head}{BEGIN}\n{report}{END}{tail}", encoding="utf-8")
            print(f"updated {doc}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
