"""
The layer rules of docs/design.md, checked against the imports of every module.

``python test/layers.py [PACKAGE_DIR]`` prints each violation and exits 1 if there is one.
"""
import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RULES_DOC = ROOT / "docs" / "design.md"
PACKAGE = "sea_diagnostics"
ROOT_LAYER = "(root)"


def read_rules(path=RULES_DOC) -> dict:
    """
    Layer -> (package layers it may import, outside modules it may import, never imports).

    From the table between ``<!-- layer-rules:begin -->`` and ``<!-- layer-rules:end -->``.
    """
    text = path.read_text(encoding="utf-8")
    block = text.split("<!-- layer-rules:begin -->", 1)[1].split("<!-- layer-rules:end -->")[0]
    rules = {}
    for line in block.strip().splitlines()[2:]:  # after the header and its rule
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        layer, _holds, inside, outside, never = cells
        rules[layer.strip("`")] = tuple(_names(c) for c in (inside, outside, never))
    return rules


def _names(cell: str) -> frozenset:
    return frozenset() if cell in ("-", "") else frozenset(
        n.strip().strip("`") for n in cell.split(","))


def modules(package_dir: Path) -> dict:
    """Dotted module name -> file, for every ``.py`` file of the package."""
    out = {}
    for path in sorted(package_dir.rglob("*.py")):
        parts = list(path.relative_to(package_dir.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


def layer_of(module: str) -> str:
    parts = module.split(".")
    if len(parts) == 1 or (len(parts) == 2 and parts[1] in ("__init__", "__main__")):
        return ROOT_LAYER
    return parts[1]


def imports(module: str, path: Path, known: dict) -> list:
    """
    ``(line, imported module)`` of every import in the file, also inside functions.

    Imports within the package resolve to the module imported (``from ..core import params``
    gives ``sea_diagnostics.core.params``); outside ones to their top-level name. A dynamic
    import (``importlib.import_module``, ``__import__``) counts when its name is a literal.
    """
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    is_package = path.name == "__init__.py"
    base = module.split(".") if is_package else module.split(".")[:-1]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                head = ".".join(base[:len(base) - node.level + 1] + ([node.module] if
                                                                     node.module else []))
            else:
                head = node.module
            for alias in node.names:
                sub = f"{head}.{alias.name}"
                found.append((node.lineno, sub if sub in known else head))
        elif isinstance(node, ast.Call) and _is_dynamic_import(node.func) and node.args \
                and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str):
            found.append((node.lineno, node.args[0].value))  # a literal name only
    return found


def _is_dynamic_import(func) -> bool:
    """Tell whether ``func`` is ``importlib.import_module`` or ``__import__``."""
    return (isinstance(func, ast.Name) and func.id in ("__import__", "import_module")) or (
        isinstance(func, ast.Attribute) and func.attr == "import_module")


def check(package_dir: Path = ROOT / PACKAGE, rules: dict | None = None) -> list:
    """Every violation of the rules, as ``path:line: message`` strings."""
    rules = read_rules() if rules is None else rules
    known = modules(package_dir)
    stdlib = set(sys.stdlib_module_names)
    problems, graph = [], {}
    for module, path in known.items():
        layer = layer_of(module)
        if layer not in rules:
            problems.append(f"{path}: layer {layer!r} has no rule in {RULES_DOC.name}")
            continue
        inside, outside, never = rules[layer]
        graph[module] = set()
        for line, target in imports(module, path, known):
            where = f"{path.relative_to(package_dir.parent)}:{line}"
            top = target.split(".")[0]
            if top == PACKAGE:
                other = layer_of(target)
                graph[module].add(target)
                if other in never or (other != layer and other not in inside):
                    problems.append(f"{where}: {layer} imports {target} (layer {other}); "
                                    f"{layer} may import {', '.join(sorted(inside)) or 'none'}")
            elif top in never:
                problems.append(f"{where}: {layer} imports {top}, which it never may")
            elif top not in stdlib and top not in outside:
                problems.append(f"{where}: {layer} imports {top}; from outside the package "
                                f"{layer} may import {', '.join(sorted(outside)) or 'nothing'}")
    problems += [f"import circle: {' -> '.join(c)}" for c in circles(graph)]
    return problems


def circles(graph: dict) -> list:
    """Each import circle between modules once, as a list of modules ending where it starts."""
    found, state, stack = [], {}, []

    def visit(m):
        state[m] = "open"
        stack.append(m)
        for n in sorted(graph.get(m, ())):
            if state.get(n) == "open":
                found.append(stack[stack.index(n):] + [n])
            elif n not in state:
                visit(n)
        stack.pop()
        state[m] = "done"

    for m in sorted(graph):
        if m not in state:
            visit(m)
    return found


def rules_are_acyclic(rules: dict) -> bool:
    """Whether the allowed edges between layers form no circle."""
    graph = {layer: set(inside) for layer, (inside, _, _) in rules.items()}
    return not circles(graph)


if __name__ == "__main__":
    target = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / PACKAGE
    found = check(target)
    print("\n".join(found) or "no violations")
    sys.exit(1 if found else 0)
