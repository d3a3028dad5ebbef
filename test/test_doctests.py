"""The examples in the docstrings run, for every module outside nodes/ (which needs rclpy)."""
import doctest
import importlib

import pytest

import layers

MODULES = sorted(m for m in layers.modules(layers.ROOT / layers.PACKAGE)
                 if layers.layer_of(m) != "nodes" and not m.endswith("__main__"))


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # examples that write files write them here
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.failed == 0


def test_the_public_api_and_the_numeric_core_have_examples():
    with_examples = [m for m in MODULES
                     if doctest.DocTestFinder().find(importlib.import_module(m))
                     and any(t.examples for t in
                             doctest.DocTestFinder().find(importlib.import_module(m)))]
    for required in ("sea_diagnostics", "sea_diagnostics.core.monitor",
                     "sea_diagnostics.core.filters", "sea_diagnostics.io.formats",
                     "sea_diagnostics.analysis.analyze"):
        assert required in with_examples, required
