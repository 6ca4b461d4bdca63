"""Solvers, polish methods and problem kinds by name: where studies, the CLI and users'
own code meet.

A solver name is resolved in this order:

1. a registered name (:func:`register_solver`; the built-ins ``pso``, ``vpso``,
   ``random-search``, ``de``, ``cmaes``, ``nelder-mead`` and ``pso+ipopt``,
   ``vpso+ipopt``);
2. a name published by an installed package in the entry-point group
   ``swarmpath.solvers`` (``name = "package.module:Factory"``);
3. ``BASE+METHOD``: the solver ``BASE`` (any of these forms) followed by the registered
   polish ``METHOD`` (:class:`planners.Polished`); the parameters are split between the
   two by name;
4. ``package.module:Name``: imported by that name, it must *declare* itself a solver
   before anything of it is called: a class with a ``solve`` method, or a factory marked
   with :func:`solver_factory`. Functions, other classes and other objects are refused
   without being called (``os:system`` is a function: refused, never run). The module is
   looked up on the import path only: the current directory is not searched unless asked
   for (:func:`add_solver_path`, ``swarmpath --solver-path DIR``, the environment
   variable ``SWARMPATH_SOLVER_PATH`` or a study file's ``solver_path``).

Importing a module runs its top-level code, as ``import`` always does: a solver name in a
study file or on the command line is code, like a Python script. Reading a store never
resolves a name (see ``analysis``).

Names, not objects, travel to worker processes and Dask workers, which resolve them the
same way: no pickled closures. Polish methods (group ``swarmpath.polishers``) and problem
kinds (group ``swarmpath.problems``) are registered and published alike.
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from importlib import metadata
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ._plugins import add_solver_path, import_solver, solver_factory
from ._polish import Polished
from ._problem import Named, Problem
from ._result import OptimizeResult
from .validation import InputError, shown

__all__ = [
    "Solver",
    "Parameter",
    "register_solver",
    "unregister_solver",
    "make_solver",
    "solver_names",
    "solver_parameters",
    "solver_description",
    "compose",
    "Composite",
    "solver_factory",
    "add_solver_path",
    "solver_origin",
    "broken_solvers",
    "register_polisher",
    "polisher",
    "register_problem_kind",
    "problem_kind",
    "problem_kinds",
]


@runtime_checkable
class Solver(Protocol):
    """What the harness needs of a solver: a name and ``solve``.

    A solver is configured when built and keeps no state between calls. It may
    also offer ``solve_many(problem, seeds)``, a batched equivalent of calling
    ``solve`` once per seed; the harness uses it when present, and ``params()``, its
    configuration as a dict, which stores record.
    """

    name: str

    def solve(
        self, problem: Problem, *, rng: int | np.random.Generator | None = None
    ) -> OptimizeResult: ...


@runtime_checkable
class _Solves(Protocol):
    """What a factory must return: an object with ``solve`` (its name may be a property)."""

    def solve(self, problem: Problem, *, rng: Any = None) -> OptimizeResult: ...


@dataclass(frozen=True)
class Parameter:
    """One parameter of a solver: its name, default (``inspect.Parameter.empty`` if
    required) and where it goes (``"base"`` or the polish method)."""

    name: str
    default: Any
    part: str = "base"


@dataclass(frozen=True)
class _Entry:
    factory: Callable[..., Any]
    description: str
    defaults: dict[str, Any] = field(default_factory=dict)


_SOLVERS: dict[str, _Entry] = {}
_POLISHERS: dict[str, type] = {}
_KINDS: dict[str, Any] = {}
_LOADED: set[str] = set()


# ----------------------------------------------------------------------------- plugins
def _entry_points(group: str) -> Iterator[metadata.EntryPoint]:
    yield from metadata.entry_points(group=group)


def _load_plugins(group: str) -> None:
    """Register what installed packages publish in ``group`` (once per process). A plugin
    that fails to load is remembered with its error, which :func:`make_solver` reports
    when its name is asked for."""
    if group in _LOADED:
        return
    _LOADED.add(group)
    for ep in _entry_points(group):
        dist = (None if ep.dist is None else ep.dist.name) or "an installed package"
        origin = "built-in" if dist == "swarmpath" else f"plugin {ep.value} of {dist}"
        try:
            obj = ep.load()
        except Exception as exc:  # a broken plugin must not break the built-ins
            _BROKEN[(group, ep.name)] = f"{origin} failed to load: {type(exc).__name__}: {exc}"
            continue
        if group == "swarmpath.solvers" and ep.name not in _SOLVERS:
            register_solver(ep.name, obj)
            if origin != "built-in":
                _ORIGINS[ep.name] = origin
        elif group == "swarmpath.polishers" and ep.name not in _POLISHERS:
            register_polisher(ep.name, obj)
        elif group == "swarmpath.problems" and ep.name not in _KINDS:
            register_problem_kind(obj)


#: (group, name) -> why the entry point could not be loaded.
_BROKEN: dict[tuple[str, str], str] = {}
#: solver name -> where it comes from, for plugins (``plugin VALUE of DISTRIBUTION``).
_ORIGINS: dict[str, str] = {}


def broken_solvers() -> dict[str, str]:
    """Solver plugins that failed to load: name -> the entry point, its distribution and
    the error."""
    _load_plugins("swarmpath.solvers")
    return {n: why for (g, n), why in _BROKEN.items() if g == "swarmpath.solvers"}


def solver_origin(name: str) -> str:
    """Where registered solver ``name`` comes from: ``"built-in"`` (registered by the
    toolkit or in this process) or ``"plugin MODULE:NAME of DISTRIBUTION"``."""
    _load_plugins("swarmpath.solvers")
    return _ORIGINS.get(name, "built-in")


# ----------------------------------------------------------------------------- solvers
def register_solver(
    name: str,
    factory: Callable[..., Any],
    *,
    description: str | None = None,
    defaults: dict[str, Any] | None = None,
    overwrite: bool = False,
) -> None:
    """Make ``factory(**params)`` available as ``make_solver(name, **params)``.

    Parameters
    ----------
    name : str
        The solver's name in study files and on the command line (no ``:``; a name with
        ``+`` takes precedence over the composition of that name).
    factory : callable
        A class (a frozen dataclass, typically) or a function taking the parameters as
        keywords and returning a solver.
    description : str, optional
        One line for ``swarmpath solvers`` (default: the first line of its docstring).
    defaults : dict, optional
        Parameter defaults that differ from the factory's own.
    overwrite : bool
        Replace an existing registration.
    """
    if not isinstance(name, str) or not name or ":" in name:
        raise ValueError(f"solver name must be a non-empty string without ':': {name!r}")
    if name in _SOLVERS and not overwrite:
        raise ValueError(f"solver {name!r} is already registered (pass overwrite=True)")
    if description is None:
        description = factory.description if isinstance(factory, Composite) else _summary(factory)
    _SOLVERS[name] = _Entry(factory, description, dict(defaults or {}))
    _resolve.cache_clear()


def unregister_solver(name: str) -> None:
    """Forget a registered solver (tests and interactive sessions); unknown names are ignored."""
    _SOLVERS.pop(name, None)
    _resolve.cache_clear()


def _summary(factory: Any) -> str:
    """The first paragraph of a factory's docstring, on one line."""
    doc = (inspect.getdoc(factory) or "").strip()
    return " ".join(doc.split("\n\n")[0].split())


def solver_names() -> list[str]:
    """Names of the registered solvers (plugins included), in registration order."""
    _load_plugins("swarmpath.solvers")
    return list(_SOLVERS)


def register_polisher(method: str, settings: type) -> None:
    """Register a polish method: ``BASE+method`` then polishes with ``settings(**params)``.

    ``settings`` is a frozen dataclass with a class attribute ``method`` equal to
    ``method``; a problem offering the capability receives an instance in ``polish``.
    """
    if not (dataclasses.is_dataclass(settings) and isinstance(settings, _Method)) or (
        settings.method != method
    ):
        raise ValueError(f"polish settings for {method!r} must be a dataclass with method = ...")
    _POLISHERS[method] = settings
    _resolve.cache_clear()


def polisher(method: str) -> type:
    """The settings class of the polish ``method``."""
    _load_plugins("swarmpath.polishers")
    if method not in _POLISHERS:
        known = ", ".join(_POLISHERS) or "none"
        raise InputError(f"unknown polish method {method!r}; registered: {known}")
    return _POLISHERS[method]


@functools.lru_cache(maxsize=256)
def _resolve(name: str) -> tuple[Callable[..., Any], dict[str, Any], str]:
    """``(factory, defaults, description)`` of a solver name (see the module docstring)."""
    if not isinstance(name, str) or not name:
        raise InputError(f"solver name must be a non-empty string, got {shown(name)}")
    if name not in _SOLVERS:
        _load_plugins("swarmpath.solvers")
    if name in _SOLVERS:
        e = _SOLVERS[name]
        return e.factory, e.defaults, e.description
    if "+" in name:
        base, _, method = name.rpartition("+")
        polisher(method)  # fail early for an unknown method or base
        if isinstance(_resolve(base)[0], Composite):
            raise InputError(f"solver {shown(name)}: {base} already ends in a polish; polish once")
        factory = Composite(base, method)
        return factory, {}, factory.description
    if ":" in name:
        factory = import_solver(name)
        return factory, {}, _summary(factory)
    if ("swarmpath.solvers", name) in _BROKEN:
        raise InputError(f"solver {shown(name)}: {_BROKEN[('swarmpath.solvers', name)]}")
    known = ", ".join(solver_names())
    raise InputError(
        f"unknown solver {shown(name)}; choose from {known}, NAME+ipopt, or package.module:Name"
    )


@runtime_checkable
class _Method(Protocol):
    """Polish settings: a class naming its method."""

    method: str


@dataclass(frozen=True)
class Composite:
    """The factory of ``base+method``: splits the parameters between the two parts (the
    polish method is looked up when the factory is called, so registering is cheap)."""

    base: str
    method: str

    @property
    def description(self) -> str:
        return f"{self.base}, then the {self.method} polish (scipy's acceptance rule)."

    def __call__(self, **params: Any) -> Polished:
        settings = polisher(self.method)
        fields = {f.name for f in dataclasses.fields(settings)}
        own = {k: v for k, v in params.items() if k in fields}
        rest = {k: v for k, v in params.items() if k not in fields}
        return Polished(make_solver(self.base, **rest), settings(**own))


def compose(base: str, method: str) -> Composite:
    """A factory of solver ``base`` followed by the polish ``method``, for
    :func:`register_solver` (e.g. with other defaults)."""
    return Composite(base, method)


def solver_parameters(name: str) -> list[Parameter]:
    """The parameters of solver ``name`` with their defaults (registered defaults applied).

    A factory whose signature takes ``**kwargs`` reports the parameters it names only.
    """
    factory, defaults, _ = _resolve(name)
    if isinstance(factory, Composite):
        base, method = factory.base, factory.method
        settings = polisher(method)
        params = solver_parameters(base)
        params += [
            Parameter(f.name, _field_default(f), settings.method)
            for f in dataclasses.fields(settings)
        ]
    elif dataclasses.is_dataclass(factory):
        params = [
            Parameter(f.name, _field_default(f))
            for f in dataclasses.fields(factory)
            if f.init and not f.name.startswith("_")
        ]
    else:
        try:
            sig = inspect.signature(factory)
        except (TypeError, ValueError):
            return []
        params = [
            Parameter(p.name, p.default)
            for p in sig.parameters.values()
            if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)
        ]
    return [dataclasses.replace(p, default=defaults.get(p.name, p.default)) for p in params]


def _field_default(f: dataclasses.Field) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return inspect.Parameter.empty


def solver_description(name: str) -> str:
    """One line describing solver ``name``."""
    return _resolve(name)[2]


def _accepts_any(factory: Callable[..., Any]) -> bool:
    try:
        sig = inspect.signature(factory)
    except (TypeError, ValueError):
        return True
    return any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values())


def make_solver(name: str, **params: Any) -> Any:
    """Build solver ``name`` from keyword parameters.

    Raises
    ------
    InputError
        For an unknown solver, a parameter it does not take, a bad parameter value, or a
        plugin that fails to import or build, in one line naming the solver.
    """
    factory, defaults, _ = _resolve(name)
    comp = factory if isinstance(factory, Composite) else None
    if comp is None and not _accepts_any(factory):
        known = {p.name for p in solver_parameters(name)}
        unknown = sorted(set(params) - known)
        if unknown:
            raise InputError(
                f"solver {name!r}: unknown parameter {unknown[0]!r}; "
                f"known: {', '.join(sorted(known)) or 'none'}"
            )
    elif comp is not None:
        known = {p.name for p in solver_parameters(name)}
        base_accepts_any = _accepts_any(_resolve(comp.base)[0])
        unknown = sorted(set(params) - known)
        if unknown and not base_accepts_any:
            raise InputError(
                f"solver {name!r}: unknown parameter {unknown[0]!r}; "
                f"known: {', '.join(sorted(known))}"
            )
    try:
        solver = factory(**{**defaults, **params})
    except InputError as exc:
        text = str(exc)
        raise InputError(text if text.startswith(name) else f"solver {name!r}: {text}") from None
    except TypeError as exc:  # a factory rejecting a keyword or a value
        raise InputError(f"solver {name!r}: {exc}") from None
    except Exception as exc:  # a plugin's constructor failing: its error, in one line
        raise InputError(
            f"solver {name!r}: building it failed: {type(exc).__name__}: {exc}"
        ) from None
    if not isinstance(solver, _Solves):
        raise InputError(f"solver {name!r}: the factory returned an object without solve()")
    return solver


# ----------------------------------------------------------------------------- problem kinds
def register_problem_kind(kind: Any, *, overwrite: bool = False) -> None:
    """Register a problem kind (an object with ``name``; see :class:`planners.ProblemKind`)."""
    name = kind.name if isinstance(kind, Named) else None
    if not isinstance(name, str) or not name:
        raise ValueError(f"a problem kind needs a name, got {kind!r}")
    if name in _KINDS and not overwrite and _KINDS[name] is not kind:
        raise ValueError(f"problem kind {name!r} is already registered (pass overwrite=True)")
    _KINDS[name] = kind


def problem_kinds() -> dict[str, Any]:
    """The registered problem kinds by name (plugins included)."""
    _load_plugins("swarmpath.problems")
    return dict(_KINDS)


def problem_kind(name: str) -> Any:
    """The problem kind ``name``."""
    kinds = problem_kinds()
    if name not in kinds:
        raise InputError(
            f"unknown problem kind {shown(name)}; registered: {', '.join(kinds) or 'none'}"
        )
    return kinds[name]
