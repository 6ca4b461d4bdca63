"""No exception is told apart by its text in analysis/: an ``except`` decides by the
exception's type (or a declared code), never by matching ``str(exc)``."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

#: (file, function): a text match another part owns, with the type or code to use instead.
ALLOWED = {
    # issue 30: not the report part's file; exc.sqlite_errorcode in (SQLITE_BUSY,
    # SQLITE_LOCKED) says the same (Python >= 3.11, as pyproject requires).
    ("analysis/harness/_store_schema.py", "open_read"),
}


def _text_of(node: ast.AST, names: set[str]) -> bool:
    """``node`` is ``str(e)``, ``repr(e)``, ``e.args`` or ``f"{e}"`` of a caught ``e``."""
    for n in ast.walk(node):
        if isinstance(n, ast.Call) and isinstance(n.func, ast.Name):
            if n.func.id in ("str", "repr") and any(
                isinstance(a, ast.Name) and a.id in names for a in n.args
            ):
                return True
        if isinstance(n, ast.Attribute) and n.attr == "args":
            if isinstance(n.value, ast.Name) and n.value.id in names:
                return True
        if isinstance(n, ast.FormattedValue) and isinstance(n.value, ast.Name):
            if n.value.id in names:
                return True
    return False


def _matches(test: ast.AST, names: set[str]) -> bool:
    """A condition that compares or searches an exception's text."""
    for n in ast.walk(test):
        if isinstance(n, ast.Compare) and any(
            _text_of(part, names) for part in (n.left, *n.comparators)
        ):
            return True
        if isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute):
            searched = n.func.attr in ("startswith", "endswith", "search", "match", "find")
            if searched and (
                _text_of(n.func.value, names) or any(_text_of(a, names) for a in n.args)
            ):
                return True
    return False


def text_matches(source: str) -> list[tuple[str, int]]:
    """(function, line) of every condition on a caught exception's text in ``source``."""
    tree = ast.parse(source)
    found = []
    for fn in ast.walk(tree):
        if not isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef):
            continue
        for handler in ast.walk(fn):
            if not isinstance(handler, ast.ExceptHandler) or handler.name is None:
                continue
            names = {handler.name}
            for n in ast.walk(handler):
                if isinstance(n, ast.If | ast.IfExp | ast.While | ast.Assert):
                    if _matches(n.test, names):
                        found.append((fn.name, n.lineno))
    return found


def test_no_exception_is_matched_by_its_text():
    found = []
    for path in sorted((ROOT / "analysis").rglob("*.py")):
        rel = path.relative_to(ROOT).as_posix()
        found += [(rel, fn, line) for fn, line in text_matches(path.read_text())]
    assert [(f, fn) for f, fn, _ in found if (f, fn) not in ALLOWED] == []
    assert {(f, fn) for f, fn, _ in found} == ALLOWED  # an entry no longer needed goes


def test_the_scan_finds_each_form_of_a_text_match():
    forms = [
        'if "locked" in str(exc): pass',
        'if str(exc).startswith("no such"): pass',
        "if exc.args[0] == 'x': pass",
        'x = 1 if re.search("busy", f"{exc}") else 2',
        'if repr(exc).endswith("!"): pass',
    ]
    for form in forms:
        src = f"def f():\n    try:\n        g()\n    except ValueError as exc:\n        {form}\n"
        assert text_matches(src) == [("f", 5)], form
    typed = "def f():\n    try:\n        g()\n    except ValueError as exc:\n"
    typed += "        if isinstance(exc, KeyError): raise\n        print(str(exc))\n"
    assert text_matches(typed) == []  # a type decides; the text is only shown
