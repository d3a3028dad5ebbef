"""
Where the package's own files are.

That is the configuration, installed under ``<prefix>/share/sea_diagnostics/config``.

Looked for, in this order:

1. the ament index (a colcon install or a ROS package, with ``AMENT_PREFIX_PATH`` set);
2. the installation prefix of this copy of the package: a plain ``pip install .``, a wheel, a
   ``--user`` or ``--prefix`` install, or a colcon install without a sourced setup file all put
   the package under ``<prefix>/lib/pythonX.Y/site-packages`` and the configuration under
   ``<prefix>/share``;
3. the source tree's ``config/`` (an editable install, or running from a clone).
"""
from __future__ import annotations

from pathlib import Path

__all__ = ["PACKAGE", "config_dir", "config_file"]

PACKAGE = "sea_diagnostics"
_MARKER = "paper_monitor.yaml"  # a file every configuration folder of the package holds


def _candidates():
    try:
        from ament_index_python.packages import get_package_share_directory
        yield Path(get_package_share_directory(PACKAGE)) / "config"
    except (ImportError, LookupError, OSError, ValueError):
        pass  # no ament index, or the package is not in it
    package = Path(__file__).resolve().parent.parent
    # <prefix>/lib/pythonX.Y/site-packages/sea_diagnostics (or lib/python3/dist-packages)
    if len(package.parents) > 3:
        yield package.parents[3] / "share" / PACKAGE / "config"
    yield package.parent / "config"


def config_dir() -> Path:
    """
    Return the folder of the package's configuration files.

    Raises
    ------
    FileNotFoundError
        When no installation or source tree holds it, naming the places looked at.

    Examples
    --------
    >>> (config_dir() / "paper_monitor.yaml").is_file()
    True

    """
    tried = []
    for path in _candidates():
        if (path / _MARKER).is_file():
            return path
        tried.append(str(path))
    raise FileNotFoundError(f"the {PACKAGE} configuration is not installed: looked in "
                            f"{', '.join(tried)}")


def config_file(name: str) -> Path:
    """
    Return a file of the package's configuration.

    For example ``config_file("paper_monitor.yaml")``.
    """
    return config_dir() / name
