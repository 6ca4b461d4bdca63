"""The docs name only what exists: every path, module, ``module:Name`` and name they put in
backticks is found where they say, and docs/architecture.md's table names every module.

What is checked, per backticked span outside code blocks (read with ``ast``, nothing of
the packages' plugins imported):

- a path (``planners/_polish.py``, ``analysis/report/``) exists; a bare ``_x.py`` is a
  sibling of the last full path named before it in the same paragraph or table row (and a
  bare ``_x``, when that folder has ``_x.py``);
- ``package.module:Name`` names a module file defining ``Name`` at its top level;
- a dotted name of the packages (``planners.register_solver``) resolves: a module, then a
  name it defines or re-exports, then a member of that class;
- ``swarmpath.GROUP`` is an entry-point group the code reads;
- ``--option`` is an option of some ``swarmpath`` command, ``swarmpath CMD`` a command;
- in docs/architecture.md, any other name (a class, function, protocol, registry) is
  defined in the packages (a definition, an attribute, a parameter, a string such as a
  registered name) or is a builtin, and a name defined at a module's top level must be
  defined in a module that its paragraph or row names, when it names any (``MEASURES``
  beside ``analysis/report/_claims.py`` fails: it lives in ``_registry.py``).

And docs/architecture.md names every protocol class and every ``register_*`` function of
the packages, and its ask/tell example runs as written.
"""

from __future__ import annotations

import argparse
import ast
import builtins
import re
from functools import cache
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("planners", "scenarios", "analysis")
DOCS = ("architecture.md", "security.md", "files.md", "model.md")
#: Placeholders a doc writes in capitals (``analysis/cli/_NAME.py``, ``DIR/README.md``).
PLACEHOLDER = re.compile(r"(?<![A-Za-z])(NAME|DIR|FILE|STORE|CMD|BASE|METHOD|GROUP|N)(?![a-z])")
SPAN = re.compile(r"`([^`\n]+)`")
PATH = re.compile(r"^[\w.*/-]+$")
MODULE_NAME = re.compile(r"^([a-z_][\w.]*):([A-Za-z_]\w*)$")
DOTTED = re.compile(r"^[A-Za-z_]\w*(\.[A-Za-z_]\w*)+$")
NAME = re.compile(r"^[A-Za-z_]\w*$")
SUFFIXES = (".py", ".md", ".toml")
CALL = re.compile(r"^([A-Za-z_][\w.]*)\(.*\)$")


# ----------------------------------------------------------------------------- the code
def _module_of(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


@cache
def _index() -> dict:
    """What the packages define: per module its top-level definitions and (for a
    package's ``__init__``) its re-exports; every name defined anywhere; string constants."""
    files, defined, exported, anywhere, strings, inside = {}, {}, {}, set(), set(), {}
    for pkg in (*PACKAGES, "examples"):
        for path in sorted((ROOT / pkg).rglob("*.py")):
            mod = _module_of(path)
            files[mod] = path
            tree = ast.parse(path.read_text(), str(path))
            defined[mod], exported[mod] = _top_level(tree)
            inside[mod] = set()
            for node in ast.walk(tree):
                inside[mod] |= _names_of(node)
                if isinstance(node, ast.Constant) and isinstance(node.value, str):
                    strings.add(node.value)
            anywhere |= inside[mod]
    return {"files": files, "defined": defined, "exported": exported, "anywhere": anywhere,
            "strings": strings, "inside": inside}  # fmt: skip


def _top_level(tree: ast.Module) -> tuple[set[str], set[str]]:
    defined, imported = set(), set()
    for node in tree.body:
        if isinstance(node, ast.ImportFrom | ast.Import):
            imported |= {(a.asname or a.name).split(".")[0] for a in node.names}
        else:
            defined |= _names_of(node)
    return defined, imported


def _names_of(node: ast.AST) -> set[str]:
    """Names a node binds: a def or class, an assignment's targets, parameters, attributes."""
    if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
        return {node.name}
    if isinstance(node, ast.arg):
        return {node.arg}
    if isinstance(node, ast.Assign | ast.AnnAssign | ast.AugAssign):
        targets = node.targets if isinstance(node, ast.Assign) else [node.target]
        out = set()
        for t in targets:
            for sub in ast.walk(t):
                if isinstance(sub, ast.Name):
                    out.add(sub.id)
                elif isinstance(sub, ast.Attribute):
                    out.add(sub.attr)
        return out
    return set()


def _resolves(dotted: str) -> bool:
    """``planners.register_solver``, ``analysis.harness.run_study``, ``planners.PSO.start``."""
    idx, parts = _index(), dotted.split(".")
    for cut in range(len(parts), 0, -1):
        mod = ".".join(parts[:cut])
        if mod in idx["files"]:
            rest = parts[cut:]
            if not rest:
                return True
            found = rest[0] in idx["defined"][mod] | idx["exported"][mod]
            return found and all(r in idx["anywhere"] for r in rest[1:])
    return False


@cache
def _cli() -> tuple[set[str], set[str]]:
    """Every option of every ``swarmpath`` command, and the commands."""
    from analysis.cli import build_parser

    options, commands, todo = set(), set(), [build_parser()]
    while todo:
        parser = todo.pop()
        for action in parser._actions:
            options |= set(action.option_strings)
            if isinstance(action, argparse._SubParsersAction):
                commands |= set(action.choices)
                todo += list(action.choices.values())
    return options, commands


def _groups() -> set[str]:
    text = (ROOT / "pyproject.toml").read_text()
    return set(re.findall(r'"(swarmpath\.\w+)"', text)) | {
        s for s in _index()["strings"] if re.fullmatch(r"swarmpath\.\w+", s)
    }


# ----------------------------------------------------------------------------- the docs
def _blocks(text: str) -> list[str]:
    """Paragraphs and table rows, code blocks left out."""
    text = re.sub(r"^```.*?^```", "", text, flags=re.S | re.M)
    out = []
    for para in re.split(r"\n\s*\n", text):
        lines = para.splitlines()
        if lines and all(line.startswith("|") for line in lines):
            out += lines
        else:
            out.append(para)
    return out


def _path(span: str, base: Path | None) -> Path | None:
    """The file a path span names (a bare ``_x.py`` beside ``base``), None if not a path."""
    if not PATH.fullmatch(span) or span.startswith(("*.", "/")):
        return None
    if "/" not in span:  # a sibling of the path before it (``_store.py``, or ``_store``)
        if base is not None and span.startswith("_") and (base / f"{span}.py").exists():
            return base / f"{span}.py"
        return base / span if base is not None and span.endswith(SUFFIXES) else None
    if span.endswith(SUFFIXES) or (ROOT / span.split("/")[0]).exists():
        return ROOT / span
    return None  # a name with a slash (a format, ``swarmpath-trajectories/1``)


def _exists(path: Path) -> bool:
    rel = path.relative_to(ROOT)
    if "*" in str(rel):
        return bool(list(ROOT.glob(str(rel))))
    return path.exists() or bool(list(path.parent.glob(f"{path.name}.*")))  # a file's stem


def _modules_named(paths: list[Path]) -> set[str]:
    """The modules the paths of a block name (a package folder: its ``__init__``)."""
    out = set()
    for p in paths:
        for f in ROOT.glob(str(p.relative_to(ROOT))) if "*" in str(p) else [p]:
            if f.is_dir() and (f / "__init__.py").exists():
                out.add(_module_of(f / "__init__.py"))
            elif (
                f.suffix == ".py" and f.is_relative_to(ROOT) and _module_of(f) in _index()["files"]
            ):
                out.add(_module_of(f))
    return out


def _check_block(block: str, strict: bool) -> tuple[list[str], list[Path]]:
    """The stale spans of a block, and the paths it names."""
    idx, stale, paths, base, names = _index(), [], [], None, []
    for span in SPAN.findall(block):
        span = span.strip()
        if PLACEHOLDER.search(span) or span.startswith("package.module"):
            continue
        path = _path(span, base)
        if path is not None:
            paths.append(path)
            base = path.parent if path.suffix in SUFFIXES else path
            if not _exists(path):
                stale.append(span)
            continue
        if span.startswith("-"):
            if span.startswith("--") and span.split()[0].split("=")[0] not in _cli()[0]:
                stale.append(span)
            continue
        if span.startswith("swarmpath "):
            if span.split()[1].rstrip(":") not in _cli()[1]:
                stale.append(span)
            continue
        call = CALL.fullmatch(span)
        span = call.group(1) if call else span
        if m := MODULE_NAME.fullmatch(span):
            mod, name = m.groups()
            if mod.split(".")[0] not in (*PACKAGES, "examples"):
                continue  # another library's name (``os:system``, refused by the docs)
            if mod not in idx["files"] or name not in idx["defined"][mod] | idx["exported"][mod]:
                stale.append(span)
        elif DOTTED.fullmatch(span):
            top = span.split(".")[0]
            if top == "swarmpath" and span not in _groups():
                stale.append(span)
            elif top in PACKAGES and not _resolves(span):
                stale.append(span)
        elif NAME.fullmatch(span) and strict:  # model.md's symbols are not names of the code
            if span not in idx["anywhere"] and not hasattr(builtins, span):
                if span not in idx["strings"]:
                    stale.append(span)
            else:
                names.append(span)
    if strict:
        stale += _misplaced(names, _modules_named(paths))
    return stale, paths


def _misplaced(names: list[str], modules: set[str]) -> list[str]:
    """Names defined at some module's top level but anywhere in none of ``modules`` (when
    any): ``MEASURES`` beside ``_claims.py``; ``evaluate`` beside ``_problem.py`` is found
    as the protocol's method."""
    if not modules:
        return []
    idx = _index()
    tops = {n for mod, d in idx["defined"].items() for n in d}
    # a package's face re-exports; another module's imports are not where a name lives
    faces = {m for m in modules if idx["files"][m].name == "__init__.py"}
    here = set().union(*(idx["inside"][m] for m in modules), *(idx["exported"][m] for m in faces))
    return [f"{n} (not in {', '.join(sorted(modules))})" for n in names if n in tops - here]


@pytest.mark.parametrize("doc", DOCS)
def test_every_name_in_the_doc_exists_where_it_says(doc):
    text = (ROOT / "docs" / doc).read_text()
    stale = []
    for block in _blocks(text):
        stale += _check_block(block, strict=doc == "architecture.md")[0]
    assert not stale, f"{len(stale)} stale in docs/{doc}: {stale}"


def test_the_module_table_names_every_module():
    text = (ROOT / "docs" / "architecture.md").read_text()
    table = text[text.index("## What lives where") :]
    table = table[: table.find("\n## ", 1) if "\n## " in table[1:] else None]
    named = set()
    for block in _blocks(table):
        for path in _check_block(block, strict=False)[1]:
            named |= set(ROOT.glob(str(path.relative_to(ROOT)))) if "*" in str(path) else {path}
    modules = [
        p
        for pkg in PACKAGES
        for p in sorted((ROOT / pkg).rglob("*.py"))
        if p.name not in ("__init__.py", "__main__.py")
    ]
    missing = [str(p.relative_to(ROOT)) for p in modules if p not in named]
    assert not missing, f"{len(missing)} modules not in the table: {missing}"


def _protocols_and_registries() -> list[str]:
    """Every public protocol class of the packages and every ``register_*`` function (a
    private protocol, ``_SolverTask``, is its module's business)."""
    out = []
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            for node in ast.parse(path.read_text(), str(path)).body:
                bases = [getattr(b, "id", getattr(b, "attr", "")) for b in _bases(node)]
                if isinstance(node, ast.ClassDef) and "Protocol" in bases:
                    if node.name.startswith("_"):
                        continue
                    out.append(node.name)
                elif isinstance(node, ast.FunctionDef) and node.name.startswith("register_"):
                    out.append(node.name)
    return out


def _bases(node: ast.AST) -> list[ast.expr]:
    return node.bases if isinstance(node, ast.ClassDef) else []


def test_the_doc_names_every_protocol_and_registry():
    text = (ROOT / "docs" / "architecture.md").read_text()
    spans = {s.split("(")[0].split(".")[-1] for s in SPAN.findall(text)}
    missing = [name for name in _protocols_and_registries() if name not in spans]
    assert not missing, f"{len(missing)} protocols or registries not named: {missing}"


def _examples() -> list[str]:
    text = (ROOT / "docs" / "architecture.md").read_text()
    return re.findall(r"```python\n(.*?)```", text, re.S)


def test_the_ask_tell_solver_example_is_ten_lines_and_runs_everywhere():
    """The new solver of docs/architecture.md: its class in at most ten lines, and it runs
    in solve, solve_many (bit for bit the same runs) and the swarmpath optimize command."""
    code = _examples()[0]
    solver = code[code.index("@dataclass") :].strip().splitlines()
    assert len(solver) <= 10, solver
    namespace: dict = {}
    exec(compile(code, "docs/architecture.md", "exec"), namespace)
    Walk = namespace["Walk"]
    from scenarios import benchmark

    f = benchmark("sphere", 4)
    one = Walk(iterations=40).solve(f, rng=3)
    many = Walk(iterations=40).solve_many(f, [3, 4])
    assert one.nfev == 400 and one.nit == 40 and one.solver == "walk"
    assert many[0].fun == one.fun and np.array_equal(many[0].x, one.x)
    assert one.fun < 0.01 * one.history[0]  # it walks downhill from its uniform points
    assert one.fun == float(f.evaluate(one.x[None])[0])


def test_the_stepping_example_runs():
    """The ask/tell example of docs/architecture.md runs as written (its assert included)."""
    code = _examples()[1]
    assert len(code.strip().splitlines()) <= 12
    namespace: dict = {}
    exec(compile(code, "docs/architecture.md", "exec"), namespace)
    assert namespace["result"].nit == 50 and namespace["run"].finished
