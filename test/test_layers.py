"""The folder tree is the architecture: the layer rules of docs/design.md hold for every module."""
import shutil
import subprocess
import sys

import layers
import noros
import sea_diagnostics


def test_every_module_keeps_the_layer_rules_and_no_import_circles():
    assert layers.check() == []


def test_the_rules_cover_every_subpackage_and_form_no_circle():
    rules = layers.read_rules()
    subpackages = {p.name for p in (layers.ROOT / layers.PACKAGE).iterdir()
                   if (p / "__init__.py").is_file()}
    assert set(rules) == subpackages | {layers.ROOT_LAYER}
    assert layers.rules_are_acyclic(rules)
    assert all("rclpy" in never for layer, (_, _, never) in rules.items() if layer != "nodes")


def test_the_check_fails_on_a_forbidden_import_and_on_a_circle(tmp_path):
    pkg = tmp_path / layers.PACKAGE
    shutil.copytree(layers.ROOT / layers.PACKAGE, pkg,
                    ignore=shutil.ignore_patterns("__pycache__"))
    with open(pkg / "core" / "filters.py", "a", encoding="utf-8") as f:
        f.write("\nimport rclpy\n")
    with open(pkg / "core" / "detector.py", "a", encoding="utf-8") as f:
        f.write("\nfrom ..io import formats\n")
    with open(pkg / "online" / "sync.py", "a", encoding="utf-8") as f:
        f.write("\nfrom . import supervisor\n")
    with open(pkg / "sim" / "faults.py", "a", encoding="utf-8") as f:
        f.write("\nimport importlib\n\n\ndef _late():\n    return importlib.import_module("
                "'matplotlib.pyplot')\n")
    found = layers.check(pkg)
    assert any("core/filters.py" in p and "imports rclpy, which it never may" in p
               for p in found), found
    assert any("core/detector.py" in p and "core imports sea_diagnostics.io.formats" in p
               for p in found), found
    # the circle is reported from whichever of its modules the walk reaches first
    sup, sync = "sea_diagnostics.online.supervisor", "sea_diagnostics.online.sync"
    assert (f"import circle: {sup} -> {sync} -> {sup}" in found
            or f"import circle: {sync} -> {sup} -> {sync}" in found), found
    assert any("sim/faults.py" in p and "sim imports matplotlib" in p for p in found), found
    assert len(found) == 4, found


def test_the_public_api_loads_from_the_layers_below_the_shell():
    allowed = {"core", "online", "sim", "io", "analysis"}
    for name, module in sea_diagnostics._EXPORTS.items():
        assert module.split(".")[0] in allowed, (name, module)
        assert getattr(sea_diagnostics, name) is not None
    assert set(sea_diagnostics.__all__) == set(sea_diagnostics._EXPORTS) | {"__version__"}


def test_every_layer_below_the_nodes_imports_without_ros():
    names = [m for m in layers.modules(layers.ROOT / layers.PACKAGE)
             if layers.layer_of(m) not in ("nodes", "app") and not m.endswith("__main__")]
    code = (f"import sys\nsys.path.insert(0, {str(layers.ROOT / 'test')!r})\nimport noros\n"
            "noros.install()\n" + "".join(f"import {m}\n" for m in names)
            + "import sea_diagnostics as sd\n"
            + "".join(f"sd.{n}\n" for n in sea_diagnostics._EXPORTS)
            + "from sea_diagnostics.app import cli, report, param_docs\n"
            + f"bad = sorted(m for m in sys.modules if m.split('.')[0] in {noros.BLOCKED!r})\n"
            + "print(len(sys.modules), bad)\nsys.exit(1 if bad else 0)\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert len(names) > 30


def test_every_module_outside_the_nodes_declares_what_it_exports():
    import importlib

    for name in layers.modules(layers.ROOT / layers.PACKAGE):
        if layers.layer_of(name) == "nodes" or name.endswith(("__main__",)) \
                or (layers.ROOT / layers.PACKAGE / name.split(".", 1)[-1].replace(".", "/")
                    / "__init__.py").is_file():
            continue  # node modules need rclpy (test/nodes imports them); packages hold none
        module = importlib.import_module(name)
        assert isinstance(getattr(module, "__all__", None), list), name
        missing = [n for n in module.__all__ if not hasattr(module, n)]
        assert not missing, (name, missing)
