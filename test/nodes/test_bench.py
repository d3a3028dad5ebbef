"""The benchmark harness runs end to end in its short form (the numbers are not checked)."""
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_run_all_quick_writes_every_section(tmp_path):
    out = tmp_path / "bench.md"
    # (two at a time: the short forms' numbers are not checked, only that each one ran)
    done = subprocess.run([sys.executable, str(ROOT / "bench" / "run_all.py"), "--quick",
                           "--jobs", "2", "--out", str(out)], capture_output=True, text=True,
                          timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]
    text = out.read_text(encoding="utf-8")
    assert "- machine: " in text and "ros-jazzy-rclpy" in text
    for heading, row in (
            ("### Numeric core", "| 7 | "),
            ("### The node's own cost against joints", "| 7 | "),
            ("### Cost against joints: core, callback, node", "| 1 | "),
            ("### Compiled step's start-up", "| warm cache (numba loads) | "),
            ("### Simulated joint", "| real-time factor"),
            ("### Monitor throughput and latency", "| 7 | "),
            ("### Fault flag latency while the isolators work", "| 5 | "),
            ("### Isolation when a reader loses messages", "| tau_sea bias 15 | 60 ms |"),
            ("### Detection statistics", "| tau_sea | bias | 5 N·m |"),
            ("### Offline analysis", "| `sea-diagnostics analyze`, whole command"),
            ("### Calibration payoff", "| torsional stiffness K_eq"),
            ("### Spring characteristic", "| curved | characteristic | "),
            ("### Irregular logs", "| k_eq | "),
            ("### Calibration speed", "| one recording | this | 1 | "),
            ("### Realistic profile", "| full model, scaled (recommended) | "),
            ("### Abusive input", "| 100,000 | ")):
        assert heading in text and row in text, (heading, row)
    assert "faults) |" in text  # a latency was measured
