"""The sea-diagnostics command: the demo end to end, and a user's mistakes."""
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from sea_diagnostics.app.cli import main
from sea_diagnostics.core.validation import ParameterError
from sea_diagnostics.analysis.scenarios import load_scenarios

CONFIG = Path(__file__).resolve().parents[2] / "config"


def test_demo_prints_the_table_and_writes_figures(tmp_path, capsys):
    assert main(["demo", "--offline", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "| tau_sea_bias | tau_sea bias | 5.0 | torsional_spring | yes |" in out
    # Each scenario with a fault names its sensor, alone (else the demo exits 1).
    isolation = out.split("| scenario | fault | suspects |")[1]
    for name, sensor in (("tau_sea_bias", "tau_sea"), ("theta_m_stuck", "theta_m"),
                         ("theta_l_stuck", "theta_l"), ("v_m_bias", "v_m")):
        row = next(line for line in isolation.splitlines() if line.startswith(f"| {name} |"))
        assert f"| {sensor} |" in row and row.endswith("| yes |"), row
    names = {p.name for p in tmp_path.iterdir()}
    assert {"nominal.png", "tau_sea_bias.png", "tau_sea_stuck.png", "detections.md"} <= names
    assert (tmp_path / "nominal.png").stat().st_size > 10_000


def test_bad_config_is_a_clear_message_and_exit_2(tmp_path, capsys):
    for name in ("paper_monitor.yaml", "paper_simulator.yaml", "paper_scenarios.yaml"):
        shutil.copy(CONFIG / name, tmp_path / name)
    path = tmp_path / "paper_monitor.yaml"
    path.write_text(path.read_text().replace("k_eq: 4583.6623610", "k_eq: -3.0"))
    assert main(["demo", "--offline", "--config-dir", str(tmp_path), "--out",
                 str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert err.strip() == "error: sea_joint.k_eq must be > 0 N·m/rad, got -3.0"
    assert not (tmp_path / "r").exists()


def test_missing_config_dir_is_a_clear_message(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "sea_diagnostics.app.cli", "demo", "--config-dir",
                           str(tmp_path / "none")], capture_output=True, text=True)
    assert proc.returncode == 2
    assert "paper_monitor.yaml: cannot read parameter file" in proc.stderr
    assert "Traceback" not in proc.stderr


def test_help_explains_the_demo():
    proc = subprocess.run([sys.executable, "-m", "sea_diagnostics.app.cli", "demo", "--help"],
                          capture_output=True, text=True)
    assert proc.returncode == 0
    assert "paper_scenarios.yaml" in proc.stdout


@pytest.mark.parametrize("text, match", [
    ("scenarios: 3\n", r"expected duration_s and a list under scenarios"),
    ("duration_s: 0\nscenarios: []\n", r"duration_s must be > 0 s, got 0"),
    ("duration_s: 1\nscenarios: [{fault: {}}]\n", r"scenarios\[0\]\.name must be a string"),
    ("duration_s: 1\nscenarios: [{name: a, expect: [spring]}]\n",
     r"scenarios\[0\]\.expect must be one of torsional_spring"),
    ("duration_s: 1\nscenarios: [{name: a, fault: {sensor: x}}]\n",
     r"scenarios\[0\]\.fault\.sensor must be one of none"),
    ("duration_s: [1\n", r"cannot read scenario file"),
])
def test_bad_scenario_file(tmp_path, text, match):
    f = tmp_path / "s.yaml"
    f.write_text(text)
    with pytest.raises(ParameterError, match=match):
        load_scenarios(f)
