"""The solver options shared by ``optimize``, ``plan`` and ``track``: one flag per common
solver parameter (``--particles``, ``--w``, ...), ``--set KEY=VALUE`` for any other, their
defaults shown from :func:`planners.solver_parameters`, and the parameters they give
(only those set: the solver keeps its own defaults for the rest)."""

from __future__ import annotations

import argparse
import dataclasses
import functools
from collections.abc import Callable, Sequence
from typing import Any

from planners import BOUNDARY_MODES, InputError, solver_parameters

from ._options import (
    finite,
    inertia,
    key_value,
    nonneg,
    positive_int,
    set_default_text,
    show_value,
    value_range,
)

__all__ = ["SolverOption", "SOLVER_OPTIONS", "solver_default_text", "add_solver_options"]
__all__ += ["check_solver", "solver_params"]


# -- the solver options ------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class SolverOption:
    """A command-line option that sets the solver parameter ``param``."""

    flag: str
    param: str
    type: Callable[[str], Any] | None
    metavar: str | None
    help: str
    choices: tuple[str, ...] | None = None


#: The swarm parameters with an option of their own (any other parameter: --set KEY=VALUE).
SOLVER_OPTIONS: tuple[SolverOption, ...] = (
    SolverOption("--particles", "particles", positive_int, "N", "swarm size"),
    SolverOption("--iterations", "iterations", positive_int, "N", "maximum iterations"),
    SolverOption(
        "--w",
        "w",
        inertia,
        "W|START:END",
        "inertia weight, a constant or a linear schedule from START to END",
    ),
    SolverOption("--c1", "c1", nonneg, "C1", "cognitive coefficient"),
    SolverOption("--c2", "c2", nonneg, "C2", "social coefficient"),
    SolverOption(
        "--vmax", "vmax", finite, "FRACTION", "velocity limit as a fraction of each range"
    ),
    SolverOption(
        "--boundary",
        "boundary",
        None,
        None,
        "positions leaving the box: clip (keep the velocity), absorb (zero it) or reflect",
        BOUNDARY_MODES,
    ),
    SolverOption(
        "--max-nfev", "max_nfev", positive_int, "N", "stop before exceeding N evaluations"
    ),
    SolverOption("--target", "target", finite, "F", "stop when the best value is <= F"),
    SolverOption(
        "--reset-range",
        "reset_range",
        value_range,
        "LOW:HIGH",
        "VPSO's velocity reset factor range (0.5:1 is the paper's other reading)",
    ),
)


def solver_default_text(param: str, solvers: Sequence[str]) -> str:
    """The defaults of parameter ``param`` in ``solvers``, read from the solvers
    themselves: ``"1000 for pso, vpso; 100 for vpso+ipopt"``."""
    groups: dict[str, list[str]] = {}
    for name in solvers:
        try:
            params = solver_parameters(name)
        except InputError:  # a solver that is not available here
            continue
        for p in params:
            if p.name == param:
                groups.setdefault(show_value(p.default), []).append(name)
    if not groups:
        return "the solver's own"
    return "; ".join(f"{value} for {', '.join(names)}" for value, names in groups.items())


def add_solver_options(parser: argparse.ArgumentParser, *, solvers: Sequence[str]) -> None:
    """The solver parameter options, passed to the solver only when given.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The command's parser.
    solvers : sequence of str
        Whose defaults the help shows (read from :func:`planners.solver_parameters`).
    """
    g = parser.add_argument_group(
        "solver parameters",
        "Passed to the solver only when given (a solver rejects a parameter it does not "
        "take); the defaults shown are the solvers' own. 'swarmpath solvers NAME' lists "
        "all of a solver's parameters.",
    )
    shown_for = tuple(solvers)
    for opt in SOLVER_OPTIONS:
        action = g.add_argument(
            opt.flag,
            dest=opt.param,
            type=opt.type,
            choices=opt.choices,
            default=None,
            metavar=opt.metavar,
            help=opt.help,
        )
        set_default_text(action, functools.partial(solver_default_text, opt.param, shown_for))
    g.add_argument(
        "--set",
        dest="extra_params",
        action="append",
        default=None,
        type=key_value,
        metavar="KEY=VALUE",
        help="any parameter of the solver, VALUE in TOML syntax (repeatable), e.g. "
        "--set max_iter=50 --set smoothness=0.1 for vpso+ipopt",
    )


def check_solver(name: str) -> str:
    """``name`` if the registry resolves it (a registered name, ``BASE+METHOD``,
    ``package.module:Name``), checked before any work.

    Raises
    ------
    InputError
        ``--solver: unknown solver ...``, one line.
    """
    try:
        solver_parameters(name)
    except InputError as exc:
        raise InputError(f"--solver: {exc}") from None
    return name


def solver_params(args: argparse.Namespace) -> dict[str, Any]:
    """The solver parameters the user gave: the options set, then every ``--set``.

    Raises
    ------
    InputError
        For a parameter given twice.
    """
    params: dict[str, Any] = {}
    given: dict[str, str] = {}
    options = vars(args)  # a command without the solver options has none of them
    for opt in SOLVER_OPTIONS:
        value = options.get(opt.param)
        if value is not None:
            params[opt.param], given[opt.param] = value, opt.flag
    for key, value in options.get("extra_params") or ():
        if key in given:
            raise InputError(f"--set {key}: given twice (also as {given[key]})")
        params[key], given[key] = value, f"--set {key}"
    return params
