"""Capabilities are declared, not probed: no ``hasattr(...)`` and no ``getattr(obj, name,
default)`` in the packages outside the allow-list below.

A solver declares what it supports (``planners.capabilities``: the protocols ``Declares`` and
``Terminates`` of ``planners/_solver.py``, checked with ``isinstance``); a problem declares
its capabilities by protocols too (``Polishable``, ``RouteParticles``, ``KnownOptimum``, ...).
The scan reads the source with ``ast`` (nothing imported). Reading a dataclass's own fields
by name (``getattr(self, f.name)``, two arguments) is no probe and is not matched. Every
entry of the allow-list is ``(file, function, reason)``; an entry that no longer matches a
probe fails too, so the list only shrinks.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("planners", "scenarios", "analysis")

#: (file, function, reason): where a probe is accepted, and why.
ALLOWED = [
    ("planners/validation.py", "<module>", "OS constants some platforms lack (os.O_CLOEXEC)"),
]


def probes(source: str) -> list[tuple[str, str]]:
    """``(function, call)`` of every ``hasattr(...)`` and three-argument ``getattr(...)`` in
    ``source``; ``function`` is the dotted name of the enclosing defs (``<module>``)."""
    found: list[tuple[str, str]] = []

    def visit(node: ast.AST, where: tuple[str, ...]) -> None:
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
            where = (*where, node.name)
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
            name, n = node.func.id, len(node.args) + len(node.keywords)
            if name == "hasattr" or (name == "getattr" and n >= 3):
                found.append((".".join(where) or "<module>", ast.unparse(node)))
        for child in ast.iter_child_nodes(node):
            visit(child, where)

    visit(ast.parse(source), ())
    return found


def _all_probes() -> dict[tuple[str, str], list[str]]:
    out: dict[tuple[str, str], list[str]] = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            rel = path.relative_to(ROOT).as_posix()
            for where, call in probes(path.read_text(encoding="utf-8")):
                out.setdefault((rel, where), []).append(call)
    return out


def test_the_scan_finds_a_probe_and_passes_a_field_read():
    src = (
        "import os\n"
        "F = getattr(os, 'O_X', 0)\n"
        "class A:\n"
        "    def f(self, s):\n"
        "        return hasattr(s, 'polish') or getattr(s, 'm', default=None)\n"
        "    def g(self, f):\n"
        "        return getattr(self, f.name)\n"
    )
    assert probes(src) == [
        ("<module>", "getattr(os, 'O_X', 0)"),
        ("A.f", "hasattr(s, 'polish')"),
        ("A.f", "getattr(s, 'm', default=None)"),
    ]


def test_no_capability_is_probed_outside_the_allow_list():
    allowed = {(f, fn) for f, fn, _ in ALLOWED}
    found = _all_probes()
    new = {k: v for k, v in found.items() if k not in allowed}
    assert not new, f"capability probes (declare a protocol instead): {new}"


def test_every_allow_list_entry_still_matches_a_probe():
    found = _all_probes()
    stale = [(f, fn) for f, fn, _ in ALLOWED if (f, fn) not in found]
    assert not stale, f"allow-list entries without a probe (remove them): {stale}"


@pytest.mark.parametrize("entry", [e for e in ALLOWED if e[0].startswith("planners/")])
def test_planners_allows_only_what_it_must(entry):
    """planners/ has no probe but the OS constants: every other capability is declared."""
    assert entry == ALLOWED[0] and "OS constants" in entry[2]
