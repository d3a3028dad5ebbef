"""
How long `sea-diagnostics analyze` takes for an hour of 1 kHz data of 7 joints (issue 4: <= 30 s).

Builds the recording once: 80 s of each of 7 simulated joints (config/paper_simulator.yaml,
seeds 1..7, simulated together), of which the periodic part from 20 s to 80 s (three periods of
the 20 s trajectory) is repeated to fill ``--minutes``, written as MCAP the way ``ros2 bag`` does
(5 topics, one message per topic per millisecond with all 7 joints: 18 million messages per
hour). Then runs the whole command ``sea-diagnostics analyze`` on it ``--repeats`` times, each
in a fresh process, and prints the median wall-clock time, with the time to read the file
and the time to analyse it measured in this process.
Run: .venv/bin/python bench/analyze_speed.py [--minutes 60] [--keep DIR]
"""
import argparse
import copy
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from sea_diagnostics.analysis.analyze import analyze  # noqa: E402
from sea_diagnostics.io.param_files import load_node_parameters  # noqa: E402
from sea_diagnostics.core.params import MonitorConfig  # noqa: E402
from sea_diagnostics.io.mcap_files import read_mcap, write_mcap  # noqa: E402
from sea_diagnostics.io.recording import JointRecord, Recording  # noqa: E402
from sea_diagnostics.sim.simulation import BatchSimulation, SimulationConfig  # noqa: E402

JOINTS = [f"joint{k}" for k in range(1, 8)]


def build(folder: Path, minutes: float) -> tuple:
    """Write ``recording.mcap`` and ``joints.yaml`` for 7 joints into ``folder``."""
    sim = SimulationConfig.from_mapping(
        load_node_parameters(ROOT / "config" / "paper_simulator.yaml", "sea_simulator"))
    n = int(round(minutes * 60_000))
    # seed k + 1 for joint k, derived as Simulation derives its joints' streams
    seqs = [np.random.SeedSequence(k + 1).spawn(1)[0] for k in range(len(JOINTS))]
    # (a recording shorter than the three periods needs only its own length simulated)
    end = 20_000 + min(60_000, n)
    chunks = BatchSimulation([sim.joints[0]] * len(JOINTS), seqs).advance(end)
    joints = {}
    for name, chunk in zip(JOINTS, chunks):
        period = {s: v[20_000:end] for s, v in chunk.measured.items()}
        joints[name] = {s: np.resize(v, n) for s, v in period.items()}
    t = 1000.0 + np.arange(n) / 1000.0
    rec = Recording({name: JointRecord(t=t, signals=sig) for name, sig in joints.items()})
    t0 = time.perf_counter()
    write_mcap(folder / "recording.mcap", rec)
    write_s = time.perf_counter() - t0
    doc = yaml.safe_load((ROOT / "config" / "paper_monitor.yaml").read_text(encoding="utf-8"))
    params = doc["sea_monitor"]["ros__parameters"]
    joint = params.pop("sea_joint")
    params["joints"] = JOINTS
    for name in JOINTS:
        params[name] = copy.deepcopy(joint)  # rcl refuses YAML aliases
    (folder / "joints.yaml").write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    return n, write_s


def timed(args, ok=(0,)) -> tuple:
    """
    Run ``sea-diagnostics args`` in a fresh process: (wall-clock s, peak resident MB).

    The peak is ``/usr/bin/time``'s: of the command's largest process. (This process's own
    children would not do: a child forked from it starts with its resident pages, so
    ``RUSAGE_CHILDREN`` reported this bench's 5 GB, not the command's.)
    """
    cmd = ["/usr/bin/time", "-f", "%M", sys.executable, "-m", "sea_diagnostics.app.cli",
           *args]
    t0 = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - t0
    if done.returncode not in ok:
        raise RuntimeError(done.stderr[-2000:])
    return wall, int(done.stderr.strip().splitlines()[-1]) / 1024.0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--minutes", type=float, default=60.0, help="recorded time [min]")
    ap.add_argument("--repeats", type=int, default=3, help="runs of the whole command")
    ap.add_argument("--keep", help="folder to build in and keep (default: a temporary one)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(args.keep or tmp)
        folder.mkdir(parents=True, exist_ok=True)
        mcap, params = folder / "recording.mcap", folder / "joints.yaml"
        n, write_s = build(folder, args.minutes)
        size_mb = mcap.stat().st_size / 1e6
        print(f"built {mcap}: 7 joints x {n} samples, {5 * n} messages, {size_mb:.0f} MB, "
              f"written in {write_s:.0f} s", file=sys.stderr, flush=True)
        walls, peaks = [], []
        for _ in range(args.repeats):
            wall, peak = timed(["analyze", str(mcap), "--params", str(params)], ok=(0, 1))
            walls.append(wall)
            peaks.append(peak)
        peak_mb = max(peaks)
        t0 = time.perf_counter()
        rec = read_mcap(mcap)
        read_s = time.perf_counter() - t0
        config = MonitorConfig.from_mapping(load_node_parameters(params, "sea_monitor"))
        t0 = time.perf_counter()
        analyze(rec, config)
        core_s = time.perf_counter() - t0
    hours = args.minutes / 60.0
    print("| quantity | value |")
    print("|---|---|")
    print(f"| recording | {args.minutes:g} min x 7 joints at 1 kHz, {5 * n / 1e6:.1f} M messages, "
          f"{size_mb:.0f} MB MCAP |")
    print(f"| `sea-diagnostics analyze`, whole command, median of {args.repeats} | "
          f"{statistics.median(walls):.1f} s (min {min(walls):.1f}, max {max(walls):.1f}) |")
    print(f"| peak resident memory of the command | {peak_mb:,.0f} MB |")
    print(f"| of which reading the MCAP | {read_s:.1f} s ({read_s / (5 * n) * 1e6:.2f} µs per "
          f"message) |")
    print(f"| of which the monitor's pipeline | {core_s:.1f} s ({core_s / hours:.1f} s per hour "
          f"of 7 joints) |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
