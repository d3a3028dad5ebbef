# The linter test that `ros2 pkg create --build-type ament_python` generates, pointed at the
# package's own folders so that it also runs from the repository root (next to .venv).
from pathlib import Path

from ament_flake8.main import main_with_errors
import pytest

ROOT = Path(__file__).resolve().parent.parent
PATHS = [str(ROOT / p) for p in ("sea_diagnostics", "test", "bench", "setup.py")]


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8():
    rc, errors = main_with_errors(argv=PATHS)
    assert rc == 0, \
        'Found %d code style errors / warnings:\n' % len(errors) + \
        '\n'.join(errors)
