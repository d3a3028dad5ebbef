# The linter test that `ros2 pkg create --build-type ament_python` generates, pointed at the
# package's own folders so that it also runs from the repository root (next to .venv).
from pathlib import Path

from ament_pep257.main import main
import pytest

ROOT = Path(__file__).resolve().parent.parent
PATHS = [str(ROOT / p) for p in ("sea_diagnostics", "test", "bench", "setup.py")]


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257():
    rc = main(argv=PATHS)
    assert rc == 0, 'Found code style errors / warnings'
