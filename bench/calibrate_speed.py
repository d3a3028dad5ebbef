"""
How long `sea-diagnostics calibrate` takes for hours of 7 joints at 1 kHz, and how much memory.

Targets: an hour of 7 joints in under a minute (issue 10); at most 500 MB of peak resident
memory for an hour, the same parameters as the in-memory path within their confidence
intervals (issue 16).

Builds the recording of bench/analyze_speed.py (``--minutes`` of 7 simulated joints as MCAP;
``--keep DIR`` builds it there once and takes it again), and unless ``--no-quarters`` also
splits the same data into four recordings of a quarter each (read and written block by
block). Then runs the whole command ``sea-diagnostics calibrate ... --fix inductance`` on
each, with each of ``--jobs`` (default 1 and one process per core), each in a fresh process,
and prints the wall-clock time and the peak resident memory of the largest process
(``/usr/bin/time``). With one recording only the joints run in parallel; with four, the
reading too. With ``--before DIR`` (a checkout of other code, ``git worktree add DIR
<commit>``) that code's command runs too, the two taking turns, and the table gives the
largest relative difference between the two files' numbers.

Run: .venv/bin/python bench/calibrate_speed.py [--minutes 60] [--keep DIR] [--before DIR]
     [--jobs 1,2] [--no-quarters]
"""
import argparse
import os
import sys
import tempfile
from pathlib import Path

import yaml

from analyze_speed import JOINTS, ROOT, prepared, timed
from sea_diagnostics.io.mcap_files import iter_mcap, write_mcap_blocks
from sea_diagnostics.io.recording import Recording


def quarters(path: Path, n: int, folder: Path) -> list:
    """Write the recording at ``path`` (``n`` samples a joint) as four; return their paths."""
    out = []
    for k in range(4):
        lo, hi = k * n // 4, (k + 1) * n // 4

        def blocks():
            at = 0  # samples of the first joint before the block (all joints keep pace)
            for b in iter_mcap(path):
                size = b.joints[JOINTS[0]].t.size
                a, z = max(lo - at, 0), min(hi - at, size)
                if a < z:
                    yield Recording({j: r.load(a, z) for j, r in b.joints.items()})
                at += size
        out.append(folder / f"quarter{k}.mcap")
        write_mcap_blocks(out[-1], blocks())
    return out


def _numbers(path: Path) -> dict:
    """Return the flat numbers of a parameter file: key path -> float."""
    out = {}

    def walk(key, v):
        if isinstance(v, dict):
            for k, w in v.items():
                walk(f"{key}.{k}", w)
        elif isinstance(v, list):
            for k, w in enumerate(v):
                walk(f"{key}[{k}]", w)
        elif isinstance(v, (int, float)) and not isinstance(v, bool):
            out[key] = float(v)
    walk("", yaml.safe_load(path.read_text(encoding="utf-8")))
    return out


def difference(a: Path, b: Path) -> tuple:
    """Return the largest relative difference of two files' numbers, and where."""
    x, y = _numbers(a), _numbers(b)
    if set(x) != set(y):
        return float("inf"), ", ".join(sorted(set(x) ^ set(y)))
    worst = max(((abs(x[k] - y[k]) / max(abs(x[k]), abs(y[k]), 1e-300), k) for k in x),
                default=(0.0, ""))
    return worst


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--minutes", type=float, default=60.0, help="recorded time [min]")
    ap.add_argument("--keep", help="folder to build in and keep (default: a temporary one)")
    ap.add_argument("--before", help="a checkout of other code to run side by side")
    ap.add_argument("--jobs", default=f"1,{os.cpu_count() or 1}",
                    help="the --jobs to run, comma-separated")
    ap.add_argument("--no-quarters", action="store_true", help="the one recording only")
    args = ap.parse_args()
    jobs_list = [int(j) for j in args.jobs.split(",")]
    codes = {"this": ROOT} | ({"before": Path(args.before)} if args.before else {})
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(args.keep or tmp)
        folder.mkdir(parents=True, exist_ok=True)
        n, _ = prepared(folder, args.minutes, reuse=bool(args.keep))
        inputs = [("one recording", [folder / "recording.mcap"])]
        if not args.no_quarters:
            inputs.append(("four recordings of a quarter", quarters(inputs[0][1][0], n, folder)))
        params = folder / "joints.yaml"
        for label, paths in inputs:
            walls, texts = {}, {}
            for jobs in jobs_list:
                for code_name, code in codes.items():
                    # one name: the header names it
                    out = folder / f"{code_name}{jobs}" / "joints.yaml"
                    out.parent.mkdir(exist_ok=True)
                    wall, peak = timed(["calibrate", *map(str, paths), "--params", str(params),
                                        "--out", str(out), "--fix", "inductance", "--jobs",
                                        str(jobs)], code=code)
                    walls[code_name, jobs], texts[code_name, jobs] = wall, out
                    rows.append(f"| {label} | {code_name} | {jobs} | {wall:.1f} s | "
                                f"{peak:,.0f} MB |")
            if len(jobs_list) > 1:
                first, last = jobs_list[0], jobs_list[-1]
                same = texts["this", first].read_text() == texts["this", last].read_text()
                rows.append(f"| {label}: speed-up with {last} processes | this | | "
                            f"{walls['this', first] / walls['this', last]:.2f}x | same file: "
                            f"{'yes' if same else 'NO'} |")
            if args.before:
                worst, where = difference(texts["before", jobs_list[0]],
                                          texts["this", jobs_list[0]])
                rows.append(f"| {label}: this / before, time | | {jobs_list[0]} | "
                            f"{walls['this', jobs_list[0]] / walls['before', jobs_list[0]]:.2f}"
                            f" | largest relative difference of the files' numbers: "
                            f"{worst:.1e} ({where}) |")
    print(f"{args.minutes:g} min x 7 joints at 1 kHz ({5 * n / 1e6:.1f} M messages), "
          f"`calibrate --fix inductance`, whole command in a fresh process; "
          f"{os.cpu_count()} cores.")
    print("")
    print("| input | code | processes (--jobs) | wall-clock | peak memory of the largest "
          "process |")
    print("|---|---|---|---|---|")
    print("\n".join(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
