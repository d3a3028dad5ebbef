"""
How long `sea-diagnostics analyze` takes, and how much memory, for hours of 7 joints at 1 kHz.

Targets: an hour in at most 30 s (issue 4) and at most 500 MB of peak resident memory, the
same for ten hours, time linear in length (issue 16).

Builds the recording once: 80 s of each of 7 simulated joints (config/paper_simulator.yaml,
seeds 1..7, simulated together), of which the periodic part from 20 s to 80 s (three periods of
the 20 s trajectory) is repeated to fill ``--minutes``, written block by block as MCAP the way
``ros2 bag`` does (5 topics, one message per topic per millisecond with all 7 joints: 18
million messages per hour). Then runs the whole command ``sea-diagnostics analyze`` on it
``--repeats`` times, each in a fresh process, and prints the median wall-clock time and the
peak resident memory, with ``--plots`` once, and the time to read the file and the time to
analyse it measured in this process. With ``--before DIR`` (a checkout of other code, such as
``git worktree add DIR <commit>``) the command of that code runs too, the two taking turns.
Run: .venv/bin/python bench/analyze_speed.py [--minutes 60] [--keep DIR] [--before DIR]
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

from sea_diagnostics.analysis.analyze import analyze_blocks  # noqa: E402
from sea_diagnostics.io.param_files import load_node_parameters  # noqa: E402
from sea_diagnostics.core.params import MonitorConfig  # noqa: E402
from sea_diagnostics.io.mcap_files import iter_mcap, write_mcap_blocks  # noqa: E402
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
    period = {name: {s: v[20_000:end] for s, v in chunk.measured.items()}
              for name, chunk in zip(JOINTS, chunks)}
    size = end - 20_000

    def blocks():  # the period again and again, in blocks of one period
        for a in range(0, n, size):
            m = min(size, n - a)
            t = 1000.0 + (a + np.arange(m)) / 1000.0
            yield Recording({name: JointRecord(t=t, signals={s: v[:m] for s, v in sig.items()})
                             for name, sig in period.items()})

    t0 = time.perf_counter()
    write_mcap_blocks(folder / "recording.mcap", blocks())
    write_s = time.perf_counter() - t0
    doc = yaml.safe_load((ROOT / "config" / "paper_monitor.yaml").read_text(encoding="utf-8"))
    params = doc["sea_monitor"]["ros__parameters"]
    joint = params.pop("sea_joint")
    params["joints"] = JOINTS
    for name in JOINTS:
        params[name] = copy.deepcopy(joint)  # rcl refuses YAML aliases
    (folder / "joints.yaml").write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
    return n, write_s


def prepared(folder: Path, minutes: float, reuse: bool) -> tuple:
    """
    Build the recording in ``folder``, or with ``reuse`` take the one there: (samples, MB).

    A recording taken again is counted, not checked against ``minutes``.
    """
    mcap, params = folder / "recording.mcap", folder / "joints.yaml"
    if reuse and mcap.exists() and params.exists():
        n = sum(b.joints[JOINTS[0]].t.size for b in iter_mcap(mcap))
        write_s = float("nan")
    else:
        n, write_s = build(folder, minutes)
    size_mb = mcap.stat().st_size / 1e6
    print(f"built {mcap}: 7 joints x {n} samples, {5 * n} messages, {size_mb:.0f} MB, "
          f"written in {write_s:.0f} s", file=sys.stderr, flush=True)
    return n, size_mb


def timed(args, ok=(0,), code=ROOT) -> tuple:
    """
    Run ``sea-diagnostics args`` in a fresh process: (wall-clock s, peak resident MB).

    The peak is ``/usr/bin/time``'s: of the command's largest process. (This process's own
    children would not do: a child forked from it starts with its resident pages, so
    ``RUSAGE_CHILDREN`` reported this bench's 5 GB, not the command's.) ``code``: the
    checkout whose package runs (the working directory comes first on the import path).
    """
    cmd = ["/usr/bin/time", "-f", "%M", sys.executable, "-m", "sea_diagnostics.app.cli",
           *args]
    t0 = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True, cwd=code)
    wall = time.perf_counter() - t0
    if done.returncode not in ok:
        raise RuntimeError(done.stderr[-2000:])
    return wall, int(done.stderr.strip().splitlines()[-1]) / 1024.0


def _timed(blocks, spent: list):
    """Hand ``blocks`` on, adding the time spent getting each to ``spent[0]`` [s]."""
    while True:
        t0 = time.perf_counter()
        block = next(blocks, None)
        spent[0] += time.perf_counter() - t0
        if block is None:
            return
        yield block


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--minutes", type=float, default=60.0, help="recorded time [min]")
    ap.add_argument("--repeats", type=int, default=3, help="runs of the whole command")
    ap.add_argument("--keep", help="folder to build in and keep (default: a temporary one)")
    ap.add_argument("--before", help="a checkout of other code to run side by side")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(args.keep or tmp)
        folder.mkdir(parents=True, exist_ok=True)
        mcap, params = folder / "recording.mcap", folder / "joints.yaml"
        n, size_mb = prepared(folder, args.minutes, reuse=bool(args.keep))
        command = ["analyze", str(mcap), "--params", str(params)]
        codes = {"this": ROOT} | ({"before": Path(args.before)} if args.before else {})
        walls = {k: [] for k in codes}
        peaks = {k: [] for k in codes}
        for _ in range(args.repeats):
            for k, code in codes.items():
                wall, peak = timed(command, ok=(0, 1), code=code)
                walls[k].append(wall)
                peaks[k].append(peak)
        plots_s, plots_mb = timed(command + ["--plots", str(folder / "plots")], ok=(0, 1))
        config = MonitorConfig.from_mapping(load_node_parameters(params, "sea_monitor"))
        reading = [0.0]
        t0 = time.perf_counter()
        analyze_blocks(_timed(iter_mcap(mcap), reading), config)
        read_s = reading[0]
        core_s = time.perf_counter() - t0 - read_s
    hours = n / 3.6e6
    print("| quantity | value |")
    print("|---|---|")
    print(f"| recording | {n / 60_000:g} min x 7 joints at 1 kHz, {5 * n / 1e6:.1f} M messages, "
          f"{size_mb:.0f} MB MCAP |")
    for k in codes:
        label = "" if k == "this" else f" ({args.before})"
        print(f"| `sea-diagnostics analyze`{label}, whole command, median of {args.repeats} | "
              f"{statistics.median(walls[k]):.1f} s (min {min(walls[k]):.1f}, "
              f"max {max(walls[k]):.1f}) |")
        print(f"| peak resident memory of the command{label} | {max(peaks[k]):,.0f} MB |")
    if args.before:
        ratios = [a / b for a, b in zip(walls["this"], walls["before"])]
        print(f"| time of this code / the code before, run by run | "
              f"{', '.join(f'{r:.2f}' for r in ratios)} |")
    print(f"| with `--plots`, once | {plots_s:.1f} s, {plots_mb:,.0f} MB |")
    print(f"| of which reading the MCAP | {read_s:.1f} s ({read_s / (5 * n) * 1e6:.2f} µs per "
          f"message) |")
    print(f"| of which the monitor's pipeline | {core_s:.1f} s ({core_s / hours:.1f} s per hour "
          f"of 7 joints) |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
