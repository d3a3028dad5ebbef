"""
The monitor's cost per frame against the number of joints: in the core, in the node, via DDS.

For each number of joints (``--joints``, default 1, 7, 14, 28), at 1 kHz:

* core: one ``MonitorBank.step_frame`` per frame, the paper's joints simulated moving
  (bench/core_cost.py);
* callback: the monitor node's message callback called directly, five messages a frame, joints
  at rest (bench/callback_cost.py): the node's own work, without rclpy or DDS;
* node: the monitor node in a process of its own, fed by bench/_load.py through DDS, its CPU
  per frame and share of a core, beside a bare rclpy subscriber's (bench/monitor_throughput.py),
  the two taking turns ``--repeats`` times.

Medians of ``--repeats`` runs. ``--figure PATH`` draws the four costs per frame against joints.

Run: .venv/bin/python bench/scale.py [--joints 1,7,14,28] [--repeats 3] [--figure scale.png]
"""
import argparse
import statistics
import sys

from callback_cost import one_run
from core_cost import frame_cost
from monitor_throughput import bench_env, run_one


def measure(joints, repeats: int, seconds: float, log=print) -> dict:
    """Return joints -> {what: [per-frame costs of each run]} (and the node's shares)."""
    env = bench_env()
    out = {}
    for n in joints:
        row = out[n] = {"core": [], "callback": [], "node": [], "bare": [], "node_share": [],
                        "bare_share": [], "delivered": []}
        for _ in range(repeats):
            row["core"].append(frame_cost(n, seconds))
            row["callback"].append(5 * one_run(n, seconds, 2.0))
            for subject in ("bare", "monitor"):
                r = run_one(subject, n, 1000.0, seconds, env)
                key = "node" if subject == "monitor" else "bare"
                row[key].append(5 * r["cpu_us_per_msg"])
                row[key + "_share"].append(r["cpu_fraction"])
                if subject == "monitor":
                    row["delivered"].append(r["delivered"])
        medians = ", ".join(f"{k} {statistics.median(v):.3g}" for k, v in row.items())
        log(f"{n} joints: {medians}", file=sys.stderr)
    return out


def table(out: dict, repeats: int, seconds: float) -> str:
    med = statistics.median
    rows = ["| joints | core: µs per frame | per joint-sample | node's callback: µs per frame | "
            "node via DDS: µs of CPU per frame, share of a core, delivered (worst) | "
            "bare subscriber via DDS: µs per frame, share of a core | node / bare |",
            "|---|---|---|---|---|---|---|"]
    for n, r in out.items():
        rows.append(f"| {n} | {med(r['core']):.1f} | {med(r['core']) / n:.2f} | "
                    f"{med(r['callback']):.0f} | {med(r['node']):.0f}, "
                    f"{100 * med(r['node_share']):.0f} %, {100 * min(r['delivered']):.2f} % | "
                    f"{med(r['bare']):.0f}, {100 * med(r['bare_share']):.0f} % | "
                    f"{med(r['node']) / med(r['bare']):.2f} |")
    return "\n".join(rows) + (f"\n\n1 kHz, five messages a frame; {seconds:g} s per run, "
                              f"medians of {repeats} runs (the node and the bare subscriber "
                              f"taking turns).")


def figure(out: dict, path: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    med = statistics.median
    joints = list(out)
    fig, ax = plt.subplots(figsize=(5.5, 4.6))
    for key, label, marker in (("core", "core: MonitorBank.step_frame", "o"),
                               ("callback", "node's callback (no DDS)", "s"),
                               ("node", "node via DDS (CPU)", "^"),
                               ("bare", "bare rclpy subscriber via DDS", "v")):
        ax.plot(joints, [med(out[n][key]) for n in joints], marker=marker, label=label)
    first = med(out[joints[0]]["core"]) / joints[0]
    ax.plot(joints, [first * n for n in joints], "k:", label="core, linear from the first")
    ax.set_xlabel("joints")
    ax.set_ylabel("µs per frame (5 messages)")
    ax.set_xticks(joints)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--joints", default="1,7,14,28", help="numbers of joints, comma separated")
    ap.add_argument("--repeats", type=int, default=3, help="runs of each")
    ap.add_argument("--seconds", type=float, default=6.0, help="time per run [s]")
    ap.add_argument("--figure", help="write the figure here (PNG)")
    args = ap.parse_args()
    try:
        joints = tuple(int(x) for x in args.joints.split(","))
    except ValueError:
        ap.error(f"--joints must be integers separated by commas, got {args.joints!r}")
    if args.repeats < 1 or args.seconds <= 2.0 or min(joints) < 1:
        ap.error(f"--repeats must be >= 1, --seconds > 2 (the untimed start), every --joints "
                 f">= 1, got {args.repeats}, {args.seconds:g}, {args.joints}")
    out = measure(joints, args.repeats, args.seconds)
    print(table(out, args.repeats, args.seconds))
    if args.figure:
        figure(out, args.figure)
    return 0


if __name__ == "__main__":
    sys.exit(main())
