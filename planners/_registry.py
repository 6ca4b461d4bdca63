"""Solvers by name, so studies, the CLI and users' own solvers meet in one place."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ._errors import InputError
from ._problem import Problem
from ._pso import PSO, VPSO
from ._refine import PSOIpopt, VPSOIpopt
from ._result import OptimizeResult

__all__ = ["Solver", "SOLVERS", "register_solver", "make_solver", "solver_names"]


@runtime_checkable
class Solver(Protocol):
    """What the harness needs of a solver: a name and ``solve``.

    A solver is configured when built and keeps no state between calls. It may
    also offer ``solve_many(problem, seeds)``, a batched equivalent of calling
    ``solve`` once per seed; the harness uses it when present.
    """

    name: str

    def solve(
        self, problem: Problem, *, rng: int | np.random.Generator | None = None
    ) -> OptimizeResult: ...


#: name -> factory taking keyword parameters and returning a :class:`Solver`.
SOLVERS: dict[str, Callable[..., Solver]] = {
    "pso": PSO,
    "vpso": VPSO,
    "pso+ipopt": PSOIpopt,
    "vpso+ipopt": VPSOIpopt,
}


def register_solver(name: str, factory: Callable[..., Solver], *, overwrite: bool = False) -> None:
    """Make ``factory(**params)`` available as ``make_solver(name, **params)``."""
    if name in SOLVERS and not overwrite:
        raise ValueError(f"solver {name!r} is already registered (pass overwrite=True)")
    SOLVERS[name] = factory


def solver_names() -> list[str]:
    """Names of the registered solvers."""
    return list(SOLVERS)


def make_solver(name: str, **params: Any) -> Solver:
    """Build a registered solver from keyword parameters.

    Raises
    ------
    InputError
        For an unknown solver name or parameter.
    """
    if name not in SOLVERS:
        raise InputError(f"unknown solver {name!r}; choose from {', '.join(SOLVERS)}")
    factory = SOLVERS[name]
    if dataclasses.is_dataclass(factory):
        known = {f.name for f in dataclasses.fields(factory)}
        unknown = sorted(set(params) - known)
        if unknown:
            raise InputError(
                f"solver {name!r}: unknown parameter {unknown[0]!r}; "
                f"known: {', '.join(sorted(known))}"
            )
    return factory(**params)
