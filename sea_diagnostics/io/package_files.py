"""
Where the package's own files are.

That is the configuration, installed under ``<prefix>/share/sea_diagnostics/config``. The
files of *this copy* of the package come first, so that a source tree or an install never
picks up the configuration of another copy. Looked for, in this order:

1. the source tree's ``config/``, when the package sits in a checkout (beside its
   ``package.xml``): an editable install, running from a clone, a colcon
   ``--symlink-install``;
2. the installation prefix of this copy: ``<prefix>/share`` for a package under
   ``<prefix>/lib/pythonX.Y/site-packages`` (a plain ``pip install .``, a wheel, ``--user``,
   ``--prefix``, Debian's ``dist-packages``, a colcon or ROS install), also one, two or three
   levels up for ``pip install --target`` and the other install schemes;
3. the ament index (``AMENT_PREFIX_PATH``), for a layout none of these covers.
"""
from __future__ import annotations

from pathlib import Path

__all__ = ["PACKAGE", "PackageFileError", "config_dir", "config_file"]

PACKAGE = "sea_diagnostics"
_MARKER = "paper_monitor.yaml"  # a file every configuration folder of the package holds


class PackageFileError(FileNotFoundError):
    """The package's own files are not where an installation puts them."""


def _candidates():
    package = Path(__file__).resolve().parent.parent
    if (package.parent / "package.xml").is_file():
        yield package.parent / "config"
    # <prefix>/lib/pythonX.Y/site-packages/sea_diagnostics: the prefix is three levels up
    for ancestor in package.parents[:4]:
        yield ancestor / "share" / PACKAGE / "config"
    try:
        from ament_index_python.packages import get_package_share_directory
        yield Path(get_package_share_directory(PACKAGE)) / "config"
    except (ImportError, LookupError, OSError, ValueError):
        pass  # no ament index, or the package is not in it


def config_dir() -> Path:
    """
    Return the folder of the package's configuration files.

    Raises
    ------
    PackageFileError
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
    raise PackageFileError(f"the {PACKAGE} configuration is not installed: looked in "
                           f"{', '.join(tried)}")


def config_file(name: str) -> Path:
    """
    Return a file of the package's configuration.

    For example ``config_file("paper_monitor.yaml")``.
    """
    return config_dir() / name
