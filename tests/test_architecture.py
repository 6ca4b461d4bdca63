"""The structure the packages promise: who may import whom, and sizes a reader can hold.

- Four layers, each importing only the ones below it: ``planners`` (solvers and the
  problem interface; every module of it but ``planners.paths``) imports nothing from
  ``scenarios``, ``planners.paths`` or ``analysis``; ``scenarios`` nothing from
  ``planners.paths`` or ``analysis``; ``planners.paths`` (the path planners, on the
  scenarios' geometry) nothing from ``analysis``.
- No module imports another layer's private module (``scenarios._spline`` from
  ``analysis``, ``planners._result`` from ``scenarios``, ``planners._driver`` from
  ``planners.paths``, ...): layers talk through their public names.
- Inside ``analysis``, three rooms with one direction: ``harness`` (study files,
  execution, store) imports no other room; ``evidence`` (statistics, tables, figures,
  exports) imports the harness; ``report`` (claims, verdicts, text) imports both; ``cli``
  sits on top. No import cycle among the modules, function-local imports included.
- No module over 450 lines, no function over 60 lines of code (docstrings excluded).
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("planners", "scenarios", "analysis")
#: The layer above scenarios inside ``planners`` (a subpackage, a layer of its own).
PATHS = "planners.paths"
#: Which layers each layer may import.
ALLOWED = {
    "planners": {"planners"},
    "scenarios": {"planners", "scenarios"},
    PATHS: {"planners", "scenarios", PATHS},
    "analysis": {"planners", "scenarios", PATHS, "analysis"},
}
#: Which rooms of ``analysis`` each room may import.
ROOMS = {
    "harness": {"harness"},
    "evidence": {"harness", "evidence"},
    "report": {"harness", "evidence", "report"},
    "cli": {"harness", "evidence", "report", "cli"},
}
MAX_MODULE_LINES = 450
MAX_FUNCTION_LINES = 60


def _modules() -> list[tuple[str, Path]]:
    out = []
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            out.append((pkg, path))
    return out


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT) if path.is_relative_to(ROOT) else Path(path.name)
    parts = list(rel.with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path) -> list[tuple[int, str]]:
    """``(line, dotted module)`` of every import in a file, relative ones resolved
    (``from ..harness import X`` in ``analysis/report/_build.py`` is
    ``analysis.harness`` and ``analysis.harness.X``)."""
    tree = ast.parse(path.read_text(), str(path))
    package = _module_name(path).split(".")
    if path.name != "__init__.py":
        package = package[:-1]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = package[: len(package) - node.level + 1] if node.level else []
            module = ".".join(base + ([node.module] if node.module else []))
            if not module:
                continue
            found.append((node.lineno, module))
            found += [(node.lineno, f"{module}.{a.name}") for a in node.names]
    return found


MODULES = _modules()


def _layer(module: str) -> str | None:
    """The layer of a dotted module name (None: not one of ours)."""
    if module == PATHS or module.startswith(PATHS + "."):
        return PATHS
    top = module.split(".")[0]
    return top if top in PACKAGES else None


def _layer_violations(module: str, imports: list[tuple[int, str]]) -> list[str]:
    """The imports of ``module`` that go up a layer, or into another layer's private module."""
    here, bad = _layer(module), []
    for line, name in imports:
        there = _layer(name)
        if there is None:
            continue
        if there not in ALLOWED[here]:
            bad.append(f"line {line}: {name}")
        inside = name.split(".")[len(there.split(".")) :]  # the names below the layer
        if there != here and inside and inside[0].startswith("_"):
            bad.append(f"line {line}: private {name}")
    return bad


@pytest.mark.parametrize(
    ("pkg", "path"), MODULES, ids=[str(p.relative_to(ROOT)) for _, p in MODULES]
)
def test_imports_respect_the_layers(pkg, path):
    bad = _layer_violations(_module_name(path), _imports(path))
    assert not bad, f"{path.relative_to(ROOT)}: " + "; ".join(bad)


def test_the_layer_rule_catches_back_edges():
    # Planted edges, each up a layer or into another layer's private module, are found.
    planted = {
        "planners._solver": "planners.paths.GraphRoutes",
        "planners.tracking._model": "planners.paths",
        "planners._registry": "scenarios.benchmark",
        "scenarios._kinds": "planners.paths._graph",
        "scenarios._spline": "planners.paths",
        "planners.paths._graph": "analysis",
        "planners.paths._ompl": "planners._driver",
        "planners.paths._ompl_planners": "scenarios._route_graph",
        "analysis.evidence._pathplots": "planners.paths._ompl",
    }
    for module, name in planted.items():
        assert _layer_violations(module, [(1, name)]), f"{module} -> {name}: not caught"
    # The layout itself: planners.paths on the public names of planners and scenarios.
    ok = [(1, "scenarios.PathProblem"), (1, "planners.Driven"), (1, "planners.paths._ompl")]
    assert _layer_violations("planners.paths._graph", ok) == []
    assert _layer_violations("analysis.evidence._pathplots", [(1, "planners.paths")]) == []
    assert _layer_violations("scenarios._kinds", [(1, "planners.OptimizeResult")]) == []


def test_importing_planners_imports_no_scenarios():
    # planners.paths sits above scenarios: the core must not pull either in.
    code = (
        "import planners, sys; print(*(m in sys.modules for m in ('scenarios', 'planners.paths')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.stdout.split() == ["False", "False"], out.stderr


def _room(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if parts[0] == "analysis" and len(parts) > 1 and parts[1] in ROOMS else None


ANALYSIS = [(pkg, p) for pkg, p in MODULES if pkg == "analysis"]


@pytest.mark.parametrize(
    ("pkg", "path"), ANALYSIS, ids=[str(p.relative_to(ROOT)) for _, p in ANALYSIS]
)
def test_analysis_rooms_have_one_direction(pkg, path):
    here = _room(_module_name(path))
    if here is None:  # analysis/__init__.py
        return
    bad = [
        f"line {line}: {name}"
        for line, name in _imports(path)
        if (there := _room(name)) is not None and there not in ROOMS[here]
    ]
    assert not bad, f"{path.relative_to(ROOT)} ({here}): " + "; ".join(bad)


def _graph() -> dict[str, set[str]]:
    """Module -> the project modules it imports (a name imported from a package counts as
    that package unless it is a module of its own)."""
    known = {_module_name(p) for _, p in MODULES}
    graph: dict[str, set[str]] = {}
    for _, path in MODULES:
        me = _module_name(path)
        graph[me] = {n for _, n in _imports(path) if n in known and n != me}
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle among the modules (a package's ``__init__`` importing its own
    modules is how it shows its face, not a cycle), or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if nxt.startswith(node + ".") or node.startswith(nxt + "."):
                continue  # a package and its own modules
            if state.get(nxt) == 1:
                return stack[stack.index(nxt) :] + [nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_no_import_cycles():
    cycle = _cycle(_graph())
    assert cycle is None, " -> ".join(cycle)


def test_the_cycle_check_finds_a_planted_cycle():
    assert _cycle({"a.x": {"a.y"}, "a.y": {"a.z"}, "a.z": {"a.x"}}) == ["a.x", "a.y", "a.z", "a.x"]
    assert _cycle({"a": {"a.x"}, "a.x": {"a"}}) is None  # a package's face
    assert _room("analysis.evidence._plots") == "evidence" and _room("analysis") is None


def test_the_rule_catches_violations(tmp_path):
    # The check itself can fail: a planted private cross-package import is found.
    bad = tmp_path / "m.py"
    bad.write_text("from scenarios._spline import evaluate\nimport analysis\n")
    names = [n for _, n in _imports(bad)]
    assert "scenarios._spline" in names and "analysis" in names


def _code_lines(node: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    """Lines of a function, its docstring excluded."""
    n = node.end_lineno - node.lineno + 1
    first = node.body[0]
    if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
        if isinstance(first.value.value, str):
            n -= first.end_lineno - first.lineno + 1
    return n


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
            n = _code_lines(node)
            if n > MAX_FUNCTION_LINES:
                long.append(f"{node.name} ({n} lines)")
    assert not long, f"{path.relative_to(ROOT)}: " + ", ".join(long)


def _protocol_bodies(tree: ast.AST) -> list[str]:
    """Methods of ``Protocol`` classes whose body is more than a docstring and ``...``."""
    bad = []
    for cls in ast.walk(tree):
        bases = [getattr(b, "id", getattr(b, "attr", "")) for b in getattr(cls, "bases", [])]
        if not isinstance(cls, ast.ClassDef) or "Protocol" not in bases:
            continue
        for f in cls.body:
            if not isinstance(f, ast.FunctionDef | ast.AsyncFunctionDef):
                continue
            body = f.body[1:] if ast.get_docstring(f) is not None else f.body
            if not body:
                continue  # a docstring alone
            stub = len(body) == 1 and isinstance(body[0], ast.Expr)
            if not (stub and getattr(body[0].value, "value", None) is Ellipsis):
                bad.append(f"{cls.name}.{f.name}")
    return bad


@pytest.mark.parametrize(
    ("pkg", "path"), MODULES, ids=[str(p.relative_to(ROOT)) for _, p in MODULES]
)
def test_protocols_declare_and_never_implement(pkg, path):
    # A copy of an implementation in a protocol's body is dead code that drifts (twice).
    assert not _protocol_bodies(ast.parse(path.read_text())), path.relative_to(ROOT)


def test_the_protocol_check_finds_a_body():
    tree = ast.parse(
        "class P(Protocol):\n    def f(self) -> int:\n        'doc'\n        return 1\n"
        "    def g(self) -> int: ...\n"
    )
    assert _protocol_bodies(tree) == ["P.f"]
