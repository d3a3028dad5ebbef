"""docs/parameters.md is generated from the parameter definitions and kept current."""
import re
from pathlib import Path

from sea_diagnostics.app.param_docs import main, render
from sea_diagnostics.core.params import monitor_parameters
from sea_diagnostics.sim.simulation import simulator_parameters

DOC = Path(__file__).resolve().parents[2] / "docs" / "parameters.md"


def test_the_reference_is_current():
    assert main(["--check", str(DOC)]) == 0, \
        "run: python -m sea_diagnostics.app.param_docs --write docs/parameters.md"


def test_check_fails_on_a_stale_file(tmp_path, capsys):
    stale = tmp_path / "parameters.md"
    stale.write_text(render().replace("| 1000.0 |", "| 500.0 |", 1), encoding="utf-8")
    assert main(["--check", str(stale)]) == 1
    assert "is not current" in capsys.readouterr().err
    assert main(["--write", str(stale)]) == 0
    assert main(["--check", str(stale)]) == 0


def test_every_parameter_of_both_nodes_has_a_row():
    text = render()
    rows = set(re.findall(r"^\| `([^`]+)` \|", text, flags=re.M))
    assert set(monitor_parameters(["<joint>"])) <= rows
    assert set(simulator_parameters(["<joint>"])) <= rows
    # units and bounds come through: K_eq > 0 N·m/rad, required
    assert ("| `<joint>.k_eq` | double | required by torsional_spring | N·m/rad | > 0 N·m/rad "
            "| no |") in text
