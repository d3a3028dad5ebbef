"""
Start-up cost of the compiled step (core/kernel.py): numba's import, its compilation, its cache.

Each case runs in a fresh process that builds the monitor of config/paper_monitor.yaml, readies
its streaming step as the node does at start (``kernel.prepare``), then steps one sample:

- **cold cache**: numba compiles the step (the first start after an install or an upgrade; the
  cache goes to ``NUMBA_CACHE_DIR``, here an empty folder);
- **warm cache**: numba loads what the cold start compiled (every later start);
- **no numba** (``SEA_DIAGNOSTICS_JIT=0``): the Python objects, nothing compiled.

Reported: wall-clock and CPU time of the whole process, of which ``prepare``, and its resident
memory at the end, median of ``--repeats`` processes per case.

Run: .venv/bin/python bench/jit_startup.py [--repeats 3]
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

CHILD = r"""
import json, resource, sys, time
t0, c0 = time.perf_counter(), time.process_time()
sys.path.insert(0, {bench!r})
from _common import paper_configs
from sea_diagnostics.core import kernel
from sea_diagnostics.core.monitor import JointMonitor
_, monitor = paper_configs()
jm = JointMonitor(monitor.joints[0], monitor.settings)
t1, c1 = time.perf_counter(), time.process_time()
compiled = kernel.prepare(jm)
t2, c2 = time.perf_counter(), time.process_time()
jm.step(1.0, {{"theta_l": 0.0, "theta_m": 0.0, "tau_sea": 0.0, "i_m": 0.0, "v_m": 0.0}})
t3, c3 = time.perf_counter(), time.process_time()
print(json.dumps({{"compiled": compiled, "wall_s": t3 - t0, "cpu_s": c3 - c0,
                   "prepare_wall_s": t2 - t1, "prepare_cpu_s": c2 - c1,
                   "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}}))
"""


def run_case(env) -> dict:
    """Run the child once in ``env``; return its figures, the interpreter's start included."""
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", CHILD.format(bench=str(ROOT / "bench"))],
                          env=env, capture_output=True, text=True, timeout=600, check=False)
    if done.returncode != 0:
        raise RuntimeError(done.stderr[-2000:])
    out = json.loads(done.stdout.strip().splitlines()[-1])
    out["process_wall_s"] = time.perf_counter() - t0
    return out


def run(repeats: int) -> str:
    base = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT),
                                                        os.environ.get("PYTHONPATH", "")]))
    rows = {"cold cache (numba compiles)": [], "warm cache (numba loads)": [],
            "no numba (SEA_DIAGNOSTICS_JIT=0)": []}
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as cache:
            env = dict(base, NUMBA_CACHE_DIR=cache)
            rows["cold cache (numba compiles)"].append(run_case(env))
            rows["warm cache (numba loads)"].append(run_case(env))
        rows["no numba (SEA_DIAGNOSTICS_JIT=0)"].append(run_case(dict(base,
                                                                      SEA_DIAGNOSTICS_JIT="0")))
    lines = ["| start | compiled | whole process: wall [s] | of which `prepare`: wall / CPU "
             "[s] | peak RSS [MB] |", "|---|---|---|---|---|"]
    for label, runs in rows.items():
        def med(key):
            return statistics.median(r[key] for r in runs)
        lines.append(f"| {label} | {'yes' if runs[0]['compiled'] else 'no'} | "
                     f"{med('process_wall_s'):.2f} | {med('prepare_wall_s'):.2f} / "
                     f"{med('prepare_cpu_s'):.2f} | {med('rss_mb'):.0f} |")
    return "\n".join(lines) + (f"\n\nOne joint of config/paper_monitor.yaml; median of "
                               f"{repeats} processes per case. `prepare` compiles (or loads) "
                               f"both the one-joint step and the bank's.")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3, help="processes per case")
    args = ap.parse_args()
    if args.repeats < 1:
        ap.error(f"--repeats must be >= 1, got {args.repeats}")
    print(run(args.repeats))
    return 0


if __name__ == "__main__":
    sys.exit(main())
