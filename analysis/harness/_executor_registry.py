"""What an executor is, and executors by name: the one place ``--executor NAME`` is looked up.

An executor is one small object with ``slots`` and ``map`` (:class:`Executor`). A name
maps to a factory called with the command line's options (:class:`ExecutorOptions`); the
registration declares which options the executor takes, and an option given to one that
does not take it is refused with one line. The built-ins (``serial``, ``processes``,
``dask``) are registered in ``_executors``; an installed package may publish one in the
entry-point group ``swarmpath.executors`` (``name = "package.module:factory"``), loaded
only when its name is asked for; and ``--executor package.module:Name`` names a class with
``map`` (imported as a ``package.module:Name`` solver is, then called with the options
given). No store, plan or study file names an executor: the choice is the caller's, never
the data's.
"""

from __future__ import annotations

import importlib
import inspect
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from importlib import metadata
from typing import Any, Protocol

from planners.validation import InputError, shown

__all__ = ["Executor", "ExecutorOptions", "register_executor", "unregister_executor"]
__all__ += ["executor_names", "make_executor", "EXECUTOR_GROUP"]

#: The entry-point group in which installed packages publish executors.
EXECUTOR_GROUP = "swarmpath.executors"


class Executor(Protocol):
    """Where a study's tasks run: one small object, chosen once (:func:`make_executor`).

    ``map(tasks, run)`` yields ``run(task)`` for every task as it finishes (in any order);
    ``slots`` is how many tasks it runs at once (the default batch size follows it).
    Adding an executor is one class with these two members and one registration.
    """

    slots: int

    def map(self, tasks: Sequence[Any], run: Callable[[Any], list[dict]]) -> Iterator[list[dict]]:
        """Yield each task's records as it finishes (``_executors``: what a failure does)."""
        ...


@dataclass(frozen=True)
class ExecutorOptions:
    """The options an executor may take: ``--workers N`` and ``--scheduler ADDRESS``."""

    workers: int | None = None
    scheduler: str | None = None


@dataclass(frozen=True)
class _Entry:
    factory: Callable[[ExecutorOptions], Executor]
    takes: frozenset[str]
    description: str


_EXECUTORS: dict[str, _Entry] = {}
#: Option name -> how the command line spells it (for the one line of a refusal).
_SPELLING = {"workers": "--workers", "scheduler": "--scheduler"}


def register_executor(
    name: str,
    factory: Callable[[ExecutorOptions], Executor],
    *,
    takes: Sequence[str] = (),
    description: str = "",
    overwrite: bool = False,
) -> None:
    """Make ``factory(options)`` available as ``make_executor(name, ...)`` and
    ``swarmpath study --executor NAME``.

    Parameters
    ----------
    name : str
        The executor's name (letters, digits, ``-`` and ``_``).
    factory : callable
        Called with an :class:`ExecutorOptions`; returns an :class:`Executor`.
    takes : sequence of str
        The options of :class:`ExecutorOptions` it uses (``"workers"``, ``"scheduler"``);
        any other one given is refused.
    description : str
        One line for help texts.
    overwrite : bool
        Replace an executor already registered under ``name``.
    """
    if not name or not name.replace("-", "_").isidentifier():
        raise InputError(f"executor name {shown(name)}: letters, digits, '-' and '_' only")
    unknown = set(takes) - set(_SPELLING)
    if unknown:
        raise InputError(f"executor {name!r}: unknown options {sorted(unknown)}")
    if not callable(factory):
        raise InputError(f"executor {name!r}: the factory is not callable")
    if name in _EXECUTORS and not overwrite:
        raise InputError(f"executor {name!r} is already registered")
    _EXECUTORS[name] = _Entry(factory, frozenset(takes), description)


def unregister_executor(name: str) -> None:
    """Forget the executor ``name`` (tests; a plugin replaced in a session)."""
    _EXECUTORS.pop(name, None)


def executor_names() -> dict[str, str]:
    """Every registered executor (the built-ins and the published ones): name -> description."""
    for ep in metadata.entry_points(group=EXECUTOR_GROUP):
        if ep.name not in _EXECUTORS:
            try:
                _load(ep)
            except InputError:  # said when its name is asked for
                continue
    return {n: e.description for n, e in sorted(_EXECUTORS.items())}


def make_executor(
    name: str, *, workers: int | None = None, scheduler: str | None = None
) -> Executor:
    """The executor ``name`` built with the options given; one line for an unknown name or
    an option it does not take."""
    entry = _EXECUTORS.get(name) or _published(name)
    given = {k for k, v in (("workers", workers), ("scheduler", scheduler)) if v is not None}
    refused = sorted(given - entry.takes)
    if refused:
        raise InputError(f"--executor {name}: takes no {_SPELLING[refused[0]]}")
    return entry.factory(ExecutorOptions(workers=workers, scheduler=scheduler))


def _published(name: str) -> _Entry:
    """The entry of ``name`` from the entry-point group or its ``package.module:Name``, or
    one line naming the known ones."""
    if ":" in name:
        return _imported(name)
    for ep in metadata.entry_points(group=EXECUTOR_GROUP, name=name):
        _load(ep)
        return _EXECUTORS[name]
    known = ", ".join(executor_names())
    raise InputError(f"--executor {shown(name)}: no such executor (known: {known})")


def _load(ep: metadata.EntryPoint) -> None:
    """Register the factory an entry point names (``takes`` both options: the factory
    decides); one line if it cannot be loaded."""
    # dist is None for an entry point not read from an installed distribution's metadata
    dist = (ep.dist.name if ep.dist is not None else None) or "an installed package"
    try:
        factory = ep.load()
    except Exception as exc:  # a broken plugin is reported when its name is used
        raise InputError(
            f"executor {ep.name!r} (plugin {ep.value} of {dist}) failed to load: "
            f"{type(exc).__name__}: {exc}"
        ) from None
    register_executor(ep.name, factory, takes=tuple(_SPELLING), description=f"plugin of {dist}")


def _imported(name: str) -> _Entry:
    """``package.module:Name``: a class with ``map``, called with the options given; any
    other object is refused before it is called (``os:system`` never runs)."""
    module, _, attr = name.partition(":")
    if not attr.isidentifier() or not all(p.isidentifier() for p in module.split(".")):
        raise InputError(f"--executor {shown(name)}: expected a name or package.module:Name")
    try:
        obj = inspect.getattr_static(importlib.import_module(module), attr, None)
    except Exception as exc:  # not found, or an error in the module's own import
        raise InputError(f"--executor {shown(name)}: cannot import {module} ({exc})") from None
    if not inspect.isclass(obj) or not callable(inspect.getattr_static(obj, "map", None)):
        raise InputError(f"--executor {shown(name)}: not a class with map(tasks, run)")

    def build(options: ExecutorOptions) -> Executor:
        given = {k: v for k, v in vars(options).items() if v is not None}
        try:
            return obj(**given)
        except TypeError as exc:  # an option its constructor does not take
            raise InputError(f"--executor {shown(name)}: {exc}") from None

    return _Entry(build, frozenset(_SPELLING), f"{module}:{attr}")
