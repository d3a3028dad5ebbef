"""
How long `sea-diagnostics calibrate` takes for an hour of 7 joints at 1 kHz, and how it scales.

Builds the recording of bench/analyze_speed.py (``--minutes`` of 7 simulated joints as MCAP),
and also splits the same data into four recordings of a quarter each. Then runs the whole
command ``sea-diagnostics calibrate ... --fix inductance`` on each, with ``--jobs 1`` (one
process) and with one process per core, each in a fresh process, and prints the wall-clock
time and the peak resident memory of the largest process. With one recording only the joints
run in parallel (the file is read in-process); with four, the reading too. Target (issue 10):
an hour of 7 joints in under a minute.

Run: .venv/bin/python bench/calibrate_speed.py [--minutes 60]
"""
import argparse
import os
import sys
import tempfile
from pathlib import Path

from analyze_speed import build, timed
from sea_diagnostics.io.mcap_files import read_mcap, write_mcap
from sea_diagnostics.io.recording import JointRecord, Recording


def quarters(path: Path, folder: Path) -> list:
    """Write the recording at ``path`` as four consecutive recordings; return their paths."""
    rec = read_mcap(path)
    n = next(iter(rec.joints.values())).t.size
    out = []
    for k in range(4):
        sl = slice(k * n // 4, (k + 1) * n // 4)
        part = Recording({name: JointRecord(j.t[sl], {s: v[sl] for s, v in j.signals.items()})
                          for name, j in rec.joints.items()})
        out.append(folder / f"quarter{k}.mcap")
        write_mcap(out[-1], part)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--minutes", type=float, default=60.0, help="recorded time [min]")
    args = ap.parse_args()
    cores = os.cpu_count() or 1
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        n, _ = build(folder, args.minutes)
        one = [folder / "recording.mcap"]
        four = quarters(one[0], folder)
        params = folder / "joints.yaml"
        for label, paths in (("one recording", one), ("four recordings of a quarter", four)):
            walls, texts = {}, {}
            for jobs in (1, cores):
                out = folder / f"jobs{jobs}" / "joints.yaml"  # one name: the header names it
                out.parent.mkdir(exist_ok=True)
                wall, peak = timed(["calibrate", *map(str, paths), "--params", str(params),
                                    "--out", str(out), "--fix", "inductance", "--jobs",
                                    str(jobs)])
                walls[jobs], texts[jobs] = wall, out.read_text(encoding="utf-8")
                rows.append(f"| {label} | {jobs} | {wall:.1f} s | {peak:,.0f} MB |")
            same = texts[1] == texts[cores]
            rows.append(f"| {label}: speed-up with {cores} processes | | "
                        f"{walls[1] / walls[cores]:.2f}x | same file: "
                        f"{'yes' if same else 'NO'} |")
    print(f"{args.minutes:g} min x 7 joints at 1 kHz ({5 * n / 1e6:.1f} M messages), "
          f"`calibrate --fix inductance`, whole command in a fresh process; {cores} cores.")
    print("")
    print("| input | processes (--jobs) | wall-clock | peak memory of the largest process |")
    print("|---|---|---|---|")
    print("\n".join(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
