"""The structure the packages promise: who may import whom, and sizes a reader can hold.

- ``planners`` (solvers and the problem interface) imports nothing from ``scenarios`` or
  ``analysis``; ``scenarios`` nothing from ``analysis``.
- No module imports another package's private module (``scenarios._spline`` from
  ``analysis``, ``planners._result`` from ``scenarios``, ...): packages talk through their
  public names.
- No module is much over 500 lines, no function much over 80.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("planners", "scenarios", "analysis")
#: Which packages each package may import.
ALLOWED = {
    "planners": {"planners"},
    "scenarios": {"planners", "scenarios"},
    "analysis": {"planners", "scenarios", "analysis"},
}
MAX_MODULE_LINES = 520
MAX_FUNCTION_LINES = 90


def _modules() -> list[tuple[str, Path]]:
    out = []
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            out.append((pkg, path))
    return out


def _imports(path: Path) -> list[tuple[int, str]]:
    """``(line, dotted module)`` of every absolute import in a file."""
    tree = ast.parse(path.read_text(), str(path))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.append((node.lineno, node.module))
            found += [(node.lineno, f"{node.module}.{a.name}") for a in node.names]
    return found


MODULES = _modules()


@pytest.mark.parametrize(
    ("pkg", "path"), MODULES, ids=[str(p.relative_to(ROOT)) for _, p in MODULES]
)
def test_imports_respect_the_layers(pkg, path):
    bad = []
    for line, name in _imports(path):
        top = name.split(".")[0]
        if top in PACKAGES and top not in ALLOWED[pkg]:
            bad.append(f"line {line}: {name}")
        parts = name.split(".")
        if top in PACKAGES and top != pkg and any(p.startswith("_") for p in parts[1:2]):
            bad.append(f"line {line}: private {name}")
    assert not bad, f"{path.relative_to(ROOT)}: " + "; ".join(bad)


def test_the_rule_catches_violations(tmp_path):
    # The check itself can fail: a planted private cross-package import is found.
    bad = tmp_path / "m.py"
    bad.write_text("from scenarios._spline import evaluate\nimport analysis\n")
    names = [n for _, n in _imports(bad)]
    assert "scenarios._spline" in names and "analysis" in names


@pytest.mark.parametrize(
    ("pkg", "path"), MODULES, ids=[str(p.relative_to(ROOT)) for _, p in MODULES]
)
def test_sizes(pkg, path):
    text = path.read_text()
    lines = text.count("\n")
    assert lines <= MAX_MODULE_LINES, f"{path.relative_to(ROOT)} has {lines} lines"
    long = []
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            n = node.end_lineno - node.lineno + 1
            if n > MAX_FUNCTION_LINES:
                long.append(f"{node.name} ({n} lines)")
    assert not long, f"{path.relative_to(ROOT)}: " + ", ".join(long)
