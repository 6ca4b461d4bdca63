"""Solvers named ``package.module:Name``: where they are looked for, and what a name must
declare before anything of it is called.

The module is imported from the import path (the installed packages, then directories
added by :func:`add_solver_path`, the command line's ``--solver-path`` or the environment
variable ``SWARMPATH_SOLVER_PATH``); the current directory is never searched unless
named. ``Name`` must be a class with a ``solve`` method or a function marked with
:func:`solver_factory`; anything else is refused without being called, so a name such as
``os:system`` can never run.
"""

from __future__ import annotations

import importlib
import inspect
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .validation import InputError, shown

__all__ = ["solver_factory", "add_solver_path", "import_solver"]

#: The attribute :func:`solver_factory` sets on a function.
_FACTORY_MARK = "__swarmpath_solver_factory__"
#: Built-in solvers that moved, by the ``package.module:Name`` they had (their entry points
#: until issue 30): a study file that named one still resolves. Names only, nothing runs.
MOVED = {
    "scenarios:GraphRoutes": "planners.paths:GraphRoutes",
    "scenarios:OMPLPlanner": "planners.paths:OMPLPlanner",
    **{
        f"scenarios._path_solvers:{n}": f"planners.paths:{n}"
        for n in ("GraphRoutes", "OMPLPlanner", "BITstar", "RRTstar", "InformedRRTstar", "PRMstar")
    },
}


def solver_factory(func: Callable[..., Any]) -> Callable[..., Any]:
    """Mark ``func`` as a solver factory, so that ``package.module:func`` may name it.

    A class with a ``solve`` method needs no mark; a function does, because a name such
    as ``os:system`` must never be called just because a study file or a command line
    names it.
    """
    setattr(func, _FACTORY_MARK, True)
    return func


def add_solver_path(*directories: str | os.PathLike[str]) -> None:
    """Let ``package.module:Name`` solvers be imported from ``directories`` as well (after
    everything on the import path, so a file there never shadows an installed package).

    Worker processes started afterwards inherit the path; Dask workers do not (install
    the module there, or upload it).

    Raises
    ------
    InputError
        A directory that does not exist.
    """
    for d in directories:
        path = Path(d).expanduser().resolve()
        if not path.is_dir():
            raise InputError(f"solver path {shown(str(d))}: not a directory")
        if str(path) not in sys.path:
            sys.path.append(str(path))


def _environment_path() -> None:
    """Directories of ``SWARMPATH_SOLVER_PATH`` (``os.pathsep``-separated), once."""
    text = os.environ.get("SWARMPATH_SOLVER_PATH", "")
    if text and text != _ENV_SEEN[0]:
        _ENV_SEEN[0] = text
        add_solver_path(*[p for p in text.split(os.pathsep) if p])


_ENV_SEEN = [""]


def import_solver(name: str) -> Callable[..., Any]:
    """The solver class or marked factory ``package.module:Name``; anything else is
    refused before it is called (a name in :data:`MOVED` is read as its new one)."""
    module, _, attr = MOVED.get(name, name).partition(":")
    if (
        not module
        or not attr.isidentifier()
        or not all(part.isidentifier() for part in module.split("."))
    ):
        raise InputError(f"solver {shown(name)}: expected package.module:Name")
    _environment_path()
    try:
        mod = importlib.import_module(module)
    except ModuleNotFoundError as exc:
        hint = " (a module in the current directory needs --solver-path .)"
        local = Path(module.split(".")[0]).is_dir() or Path(f"{module.split('.')[0]}.py").exists()
        raise InputError(
            f"solver {shown(name)}: no module {exc.name!r}{hint if local else ''}"
        ) from None
    except Exception as exc:  # an error inside the plugin's own import
        raise InputError(
            f"solver {shown(name)}: importing {module} failed: {type(exc).__name__}: {exc}"
        ) from None
    obj = inspect.getattr_static(mod, attr, None)
    if obj is None:
        raise InputError(f"solver {shown(name)}: module {module} has no {attr!r}")
    if inspect.isclass(obj):
        if not callable(inspect.getattr_static(obj, "solve", None)):
            raise InputError(f"solver {shown(name)}: the class {attr} has no solve() method")
        return obj
    if inspect.isfunction(obj) and inspect.getattr_static(obj, _FACTORY_MARK, False) is True:
        return obj
    what = "a function" if inspect.isroutine(obj) else f"a {type(obj).__name__} object"
    raise InputError(
        f"solver {shown(name)}: is {what}, not a solver (a class with solve(), "
        "or a factory marked with @planners.solver_factory)"
    )
