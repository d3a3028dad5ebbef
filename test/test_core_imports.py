"""The core never loads rclpy (DESIGN section 4)."""
import subprocess
import sys

CORE = ["config", "constraints", "detector", "evaluation", "faults", "filters", "monitor",
        "params", "plant", "recording", "report", "scenarios", "sensors", "signals",
        "simulation", "supervisor", "sync", "cli"]


def test_importing_the_core_loads_no_rclpy():
    code = ("import sys\n"
            + "".join(f"import sea_diagnostics.{m}\n" for m in CORE)
            + "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rcl'))\n"
            + "print(bad)\nsys.exit(1 if bad else 0)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
