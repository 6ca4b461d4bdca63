"""No exception is told apart by its text in analysis/: an ``except`` decides by the
exception's type (or a declared code), never by matching ``str(exc)``."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

#: (file, function): a text match another part owns, with the type or code to use instead.
ALLOWED: set[tuple[str, str]] = set()


def _text_of(node: ast.AST, names: set[str], texts: set[str] = frozenset()) -> bool:
    """``node`` holds ``str(e)``, ``repr(e)``, ``e.args`` or ``f"{e}"`` of an exception
    ``e`` in ``names``, or a variable in ``texts`` (assigned from such a text)."""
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
        if isinstance(n, ast.Name) and n.id in texts:
            return True
    return False


def _matches(test: ast.AST, names: set[str], texts: set[str] = frozenset()) -> bool:
    """A condition that compares or searches an exception's text."""
    for n in ast.walk(test):
        if isinstance(n, ast.Compare) and any(
            _text_of(part, names, texts) for part in (n.left, *n.comparators)
        ):
            return True
        if isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute):
            searched = n.func.attr in ("startswith", "endswith", "search", "match", "find")
            if searched and (
                _text_of(n.func.value, names, texts)
                or any(_text_of(a, names, texts) for a in n.args)
            ):
                return True
    return False


def _is_exception_type(annotation: ast.AST | None) -> bool:
    """An annotation naming an exception class (``BaseException``, ``sqlite3.Error``, ...)."""
    for n in ast.walk(annotation) if annotation is not None else ():
        name = n.id if isinstance(n, ast.Name) else n.attr if isinstance(n, ast.Attribute) else ""
        if name.endswith(("Error", "Exception", "Interrupt")):
            return True
    return False


def _alias(value: ast.AST, names: set[str]) -> bool:
    """``value`` is one of the exceptions: ``e``, ``e.__cause__``, ``a if c else b``."""
    if isinstance(value, ast.Name):
        return value.id in names
    if isinstance(value, ast.Attribute) and value.attr in ("__cause__", "__context__"):
        return _alias(value.value, names)
    if isinstance(value, ast.IfExp):
        return _alias(value.body, names) or _alias(value.orelse, names)
    return False


def _exceptions_and_texts(fn: ast.AST) -> tuple[set[str], set[str]]:
    """The names bound to an exception in ``fn`` (caught, a parameter typed as one, or an
    alias of either) and the names assigned from an exception's text."""
    names = {h.name for h in ast.walk(fn) if isinstance(h, ast.ExceptHandler) and h.name}
    args = fn.args
    names |= {
        a.arg
        for a in (*args.posonlyargs, *args.args, *args.kwonlyargs)
        if _is_exception_type(a.annotation)
    }
    texts: set[str] = set()
    assigns = [
        (n.targets[0].id if isinstance(n, ast.Assign) else n.target.id, n.value)
        for n in ast.walk(fn)
        if (
            isinstance(n, ast.Assign) and len(n.targets) == 1 and isinstance(n.targets[0], ast.Name)
        )
        or (isinstance(n, ast.AnnAssign) and isinstance(n.target, ast.Name) and n.value)
    ]
    while True:  # until nothing new: an alias of an alias, a text of an alias
        before = len(names), len(texts)
        for target, value in assigns:
            if _alias(value, names):
                names.add(target)
            elif _text_of(value, names, texts):
                texts.add(target)
        if (len(names), len(texts)) == before:
            return names, texts


def text_matches(source: str) -> list[tuple[str, int]]:
    """(function, line) of every condition on an exception's text in ``source``: of an
    exception caught or handed in, directly or through a variable assigned from it."""
    tree = ast.parse(source)
    found = []
    for fn in ast.walk(tree):
        if not isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef):
            continue
        names, texts = _exceptions_and_texts(fn)
        if not names:
            continue
        for n in ast.walk(fn):
            if isinstance(n, ast.If | ast.IfExp | ast.While | ast.Assert):
                if _matches(n.test, names, texts):
                    found.append((fn.name, n.lineno))
    return sorted(set(found), key=lambda f: f[1])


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


def test_the_scan_follows_the_text_into_a_variable():
    # _store_errors.damaged before issue 30: the exception handed in, an alias of its
    # cause, the cause's text in a variable, and two conditions on that variable
    damaged = (
        "def damaged(path, exc: BaseException):\n"
        "    cause = exc.__cause__ if isinstance(exc.__cause__, Error) else exc\n"
        "    reason = ' '.join(str(cause).split()).rsplit(': ', 1)[-1]\n"
        "    if code == 9 or reason == 'interrupted':\n"
        "        return 1\n"
        "    if code == 13 or 'disk is full' in reason:\n"
        "        return 2\n"
        "    return f'not readable ({reason})'\n"
    )
    assert text_matches(damaged) == [("damaged", 4), ("damaged", 6)]
    caught = "def f():\n    try:\n        g()\n    except OSError as e:\n"
    caught += "        text: str = repr(e)\n        low = text.lower()\n"
    caught += "        if low.startswith('busy'): pass\n"
    assert text_matches(caught) == [("f", 7)]
    shown = damaged.replace("reason == 'interrupted'", "False").replace(
        "'disk is full' in reason", "False"
    )
    assert text_matches(shown) == []  # the text only shown in the message
    untyped = "def f(message):\n    if 'locked' in message: pass\n"
    assert text_matches(untyped) == []  # a plain string, not an exception's text
