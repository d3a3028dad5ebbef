"""
A plain, non-editable install finds the packaged configuration under its own prefix.

``pip install .`` builds and installs a wheel; the installed copy must find its configuration
without ROS and without AMENT_PREFIX_PATH.
"""
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def prefix(tmp_path_factory):
    """Install the package from a copy of the tracked files into a fresh prefix."""
    src = tmp_path_factory.mktemp("src")
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True,
                           check=True).stdout.split()
    for f in files:
        (src / f).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / f, src / f)
    prefix = tmp_path_factory.mktemp("prefix")
    # --ignore-installed: without it pip would first uninstall this environment's (editable)
    # copy of the package.
    proc = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                           "--ignore-installed", "--no-build-isolation", "--no-index",
                           "--prefix", str(prefix), str(src)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return prefix


def _env(prefix: Path) -> dict:
    site = sysconfig.get_path("purelib", vars={"base": str(prefix), "platbase": str(prefix)})
    env = {k: v for k, v in os.environ.items() if k != "AMENT_PREFIX_PATH"}
    env["PYTHONPATH"] = site
    return env


def test_the_installed_copy_finds_its_configuration_under_its_prefix(prefix, tmp_path):
    code = ("import sea_diagnostics as sd\n"
            "print(sd.__file__)\n"
            "print(sd.config_dir())\n")
    proc = subprocess.run([sys.executable, "-c", code], env=_env(prefix), cwd=tmp_path,
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    module, config = proc.stdout.split()
    assert Path(module).is_relative_to(prefix), module  # not the source tree
    assert Path(config) == prefix / "share" / "sea_diagnostics" / "config"


def test_record_runs_from_the_installed_copy(prefix, tmp_path):
    out = tmp_path / "out.mcap"
    proc = subprocess.run([sys.executable, "-m", "sea_diagnostics", "record", str(out),
                           "--duration-s", "1"], env=_env(prefix), cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "wrote" in proc.stdout and out.is_file()


def test_each_copy_uses_its_own_configuration_whatever_the_ament_index_says(prefix, tmp_path):
    # The source tree (the editable install of this environment) with an ament index that
    # holds the other, installed copy: each copy finds its own files.
    env = dict(os.environ, AMENT_PREFIX_PATH=str(prefix))
    env.pop("PYTHONPATH", None)
    code = "import sea_diagnostics as sd\nprint(sd.config_dir())\n"
    proc = subprocess.run([sys.executable, "-c", code], env=env, cwd=tmp_path,
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert Path(proc.stdout.strip()) == ROOT / "config"


def test_a_target_install_finds_its_configuration(prefix, tmp_path):
    target = tmp_path / "target"
    src = next(p for p in prefix.parent.iterdir() if p.name.startswith("src"))
    proc = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--no-deps",
                           "--ignore-installed", "--no-build-isolation", "--no-index",
                           "--target", str(target), str(src)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    env = {k: v for k, v in os.environ.items() if k != "AMENT_PREFIX_PATH"}
    env["PYTHONPATH"] = str(target)
    code = "import sea_diagnostics as sd\nprint(sd.__file__)\nprint(sd.config_dir())\n"
    proc = subprocess.run([sys.executable, "-c", code], env=env, cwd=tmp_path,
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    module, config = proc.stdout.split()
    assert Path(module).is_relative_to(target)
    assert Path(config) == target / "share" / "sea_diagnostics" / "config"
