"""``swarmpath solvers [NAME]``: the available solvers, or one solver's parameters."""

from __future__ import annotations

import argparse
import inspect
import json
import re
from typing import Any

from planners import (
    InputError,
    Polished,
    broken_solvers,
    capabilities,
    make_solver,
    solver_description,
    solver_names,
    solver_origin,
    solver_parameters,
)

from ._options import one_line
from ._output import wrap
from ._solver_options import SOLVER_OPTIONS

__all__ = ["add_commands", "toml_value"]


def toml_value(value: Any) -> str:
    """A default as a study file (and ``--set``) would write it; ``none`` when unset."""
    if value is inspect.Parameter.empty:
        return "(required)"
    if value is None:
        return "none"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int | float | str):
        return json.dumps(value) if isinstance(value, str) else repr(value)
    if isinstance(value, tuple | list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {toml_value(v)}" for k, v in value.items()) + "}"
    return repr(value)


_SECTION = re.compile(
    r"^\s*Parameters\s*\n\s*-{3,}\s*\n(.*?)(?:\n\s*\n\s*\w[\w ]*\n\s*-{3,}|\Z)", re.S | re.M
)
_ROLE = re.compile(r":\w+:`~?([^`]*)`")


def _numpydoc_parameters(doc: str) -> dict[str, str]:
    """The first sentence of each entry of a numpydoc ``Parameters`` section of ``doc``
    (``a, b : type`` documents both names)."""
    found = _SECTION.search(doc)
    if found is None:
        return {}
    lines = found.group(1).splitlines()
    indent = min((len(x) - len(x.lstrip()) for x in lines if x.strip()), default=0)
    out: dict[str, list[str]] = {}
    names: list[str] = []
    for line in lines:
        if line.strip() and len(line) - len(line.lstrip()) == indent:
            names = [n.strip() for n in line.split(":")[0].split(",") if n.strip()]
            for n in names:
                out.setdefault(n, [])
        elif line.strip():
            for n in names:
                out[n].append(line.strip())
    result = {}
    for n, words in out.items():
        text = _ROLE.sub(r"\1", " ".join(words)).replace("``", "")
        end = re.search(r"(?<!e\.g)(?<!i\.e)\.(\s|$)", text)  # not at "e.g."
        result[n] = text[: end.start() + 1] if end else text
    return result


def _parameter_docs(name: str) -> dict[str, str]:
    """One line per parameter of solver ``name``, from the docstrings of its classes (a
    composite's base solver and polish settings). Empty where a class documents none, or
    when the solver cannot be built with its defaults."""
    try:
        solver = make_solver(name)
    except (InputError, TypeError, ValueError):
        return {}
    parts = [solver.base, solver.settings] if isinstance(solver, Polished) else [solver]
    docs: dict[str, str] = {}
    for part in parts:
        for cls in reversed(type(part).__mro__):  # a subclass's entry wins
            docs |= _numpydoc_parameters(inspect.getdoc(cls) or "")
    return docs


def _described(name: str) -> str:
    """A solver's description, with where it comes from when it is a plugin."""
    origin = solver_origin(name)
    text = solver_description(name)
    return text if origin == "built-in" else f"{text} [{origin}]"


def _cmd_list(args: argparse.Namespace) -> int:
    names = solver_names()
    broken = broken_solvers()
    width = max(len(n) for n in [*names, *broken]) + 2
    for line in wrap(((n, _described(n)) for n in names), indent=width):
        print(line)
    for line in wrap(((n, f"NOT LOADED: {why}") for n, why in broken.items()), indent=width):
        print(line)
    print()
    note = (
        "Also: BASE+METHOD (a solver, then a polish method such as ipopt) and "
        "package.module:Name (a class with solve(), on the import path or --solver-path). "
        "'swarmpath solvers NAME' shows one."
    )
    for line in wrap([("", note)], indent=0):
        print(line)
    return 0


def _cmd_show(args: argparse.Namespace) -> int:
    name = args.name
    params = solver_parameters(name)  # an unknown name is one line (InputError)
    description = one_line(solver_description(name))
    print(f"{name}: {description}" if description else name)
    if ":" not in name and "+" not in name and solver_origin(name) != "built-in":
        print(f"from {solver_origin(name)}")
    print(_stepping(name))
    if not params:
        print("no declared parameters (the factory takes any keyword)")
        return 0
    flags = {o.param: o.flag for o in SOLVER_OPTIONS}
    composite = any(p.part != "base" for p in params)
    base = name.rpartition("+")[0] or "base"
    docs = _parameter_docs(name)
    rows = [("parameter", "default", "part", "option")]
    meaning = {"parameter": "meaning"}
    for p in params:
        part = base if p.part == "base" else p.part
        rows.append((p.name, toml_value(p.default), part, flags.get(p.name, "--set")))
        meaning[p.name] = docs.get(p.name, "")
    widths = [max(len(r[i]) for r in rows) for i in range(4)]
    for row in rows:
        cells = [row[0], row[1]] + ([row[2]] if composite else []) + [row[3]]
        sizes = [widths[0], widths[1]] + ([widths[2]] if composite else []) + [widths[3]]
        left = "  " + "  ".join(f"{c:<{w}}" for c, w in zip(cells, sizes, strict=True)) + "  "
        for line in wrap([(left, meaning[row[0]])], indent=len(left)):
            print(line)
    note = (
        "Set a parameter with its option or --set KEY=VALUE (VALUE in TOML syntax); "
        "in a study file, as a key of its [[solvers]] entry."
    )
    for line in wrap([("", note)], indent=0):
        print(line)
    return 0


def _stepping(name: str) -> str:
    """One line: whether the solver takes a callback, can be stepped by ask/tell, and its
    stopping rules (what it declares; see :func:`planners.capabilities`)."""
    try:
        caps = capabilities(make_solver(name))
    except InputError:
        return "callback, ask/tell, stopping rules: unknown (it needs parameters to be built)"
    term = caps.termination  # of the default configuration; the method may stop on its own
    rules = "none declared" if term is None else str(term) if term.criteria else "its own"
    yes = {True: "yes", False: "no"}
    return (
        f"callback: {yes[caps.callback]}  ask/tell: {yes[caps.ask_tell]}  stopping rules: {rules}"
    )


def _cmd_solvers(args: argparse.Namespace) -> int:
    return _cmd_list(args) if args.name is None else _cmd_show(args)


def add_commands(sub: Any) -> None:
    """Add ``solvers`` to the subcommands ``sub``."""
    p = sub.add_parser(
        "solvers",
        help="list the available solvers, or show one with its parameters",
        description="Without NAME: every registered solver (plugins included) with its "
        "description. With NAME (a registered name, BASE+METHOD such as vpso+ipopt, or "
        "package.module:Name): its parameters and their defaults.",
    )
    p.add_argument("name", nargs="?", default=None, metavar="NAME", help="a solver to show")
    p.set_defaults(run=_cmd_solvers, prog=p.prog)
