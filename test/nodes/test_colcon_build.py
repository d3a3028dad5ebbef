"""`colcon build` in a temporary workspace installs what `ros2 run` looks for."""
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
COLCON = Path(sys.executable).parent / "colcon"


@pytest.fixture(scope="module")
def install(tmp_path_factory):
    if not COLCON.exists():
        pytest.fail(f"colcon is not installed next to {sys.executable}; run `make test`")
    ws = tmp_path_factory.mktemp("ws")
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True,
                           check=True).stdout.split()
    for f in files:
        dest = ws / "src" / "sea_diagnostics" / f
        dest.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / f, dest)
    proc = subprocess.run([str(COLCON), "build", "--base-paths", "src"], cwd=ws,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return ws / "install" / "sea_diagnostics"


def installed_env(prefix: Path) -> dict:
    site = next((prefix / "lib").glob("python3*/site-packages"))
    env = dict(os.environ, AMENT_PREFIX_PATH=str(prefix),
               PYTHONPATH=os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")]))
    return env


def test_executables_and_config_are_where_ros2_run_looks(install):
    for exe in ("monitor", "simulator", "sea-diagnostics"):
        assert (install / "lib" / "sea_diagnostics" / exe).is_file(), exe
    for cfg in ("paper_monitor.yaml", "paper_simulator.yaml", "paper_scenarios.yaml"):
        assert (install / "share" / "sea_diagnostics" / "config" / cfg).is_file(), cfg
    assert (install / "share" / "sea_diagnostics" / "package.xml").is_file()


def test_ament_index_resolves_the_installed_package(install):
    code = ("from ament_index_python.packages import get_package_prefix, "
            "get_package_share_directory\n"
            "print(get_package_prefix('sea_diagnostics'))\n"
            "print(get_package_share_directory('sea_diagnostics'))\n"
            "from sea_diagnostics.io.package_files import config_dir\n"
            "print(config_dir())\n")
    proc = subprocess.run([sys.executable, "-c", code], env=installed_env(install),
                          capture_output=True, text=True, cwd="/")
    assert proc.returncode == 0, proc.stderr
    prefix, share, config = proc.stdout.split()
    assert Path(prefix) == install
    assert Path(share) == install / "share" / "sea_diagnostics"
    assert Path(config) == install / "share" / "sea_diagnostics" / "config"


def test_installed_executable_runs_and_refuses_a_bad_file(install, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text((ROOT / "config" / "paper_simulator.yaml").read_text()
                   .replace("rate_hz: 1000.0", "rate_hz: -1.0"))
    exe = install / "lib" / "sea_diagnostics" / "simulator"
    proc = subprocess.run([sys.executable, str(exe), "--ros-args", "--params-file", str(bad)],
                          env=installed_env(install), capture_output=True, text=True,
                          timeout=60, cwd="/")
    assert proc.returncode == 2, proc.stderr
    assert "rate_hz must be > 0 Hz, got -1.0" in proc.stderr


def test_installed_package_finds_its_configuration_without_the_ament_index(install):
    env = installed_env(install)
    del env["AMENT_PREFIX_PATH"]
    code = "from sea_diagnostics.io.package_files import config_dir\nprint(config_dir())\n"
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          cwd="/")
    assert proc.returncode == 0, proc.stderr
    assert Path(proc.stdout.strip()) == install / "share" / "sea_diagnostics" / "config"
