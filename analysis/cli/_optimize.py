"""``swarmpath optimize``: one solver, one seed, one test function."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from planners import InputError, make_solver, params_of, problem_kind, solve_checked

from ._options import nonneg_int, output_path, positive_int, seed_int
from ._output import write_json
from ._solver_options import add_solver_options, check_solver, solver_params

__all__ = ["add_commands", "function_problem", "function_options"]

#: Whose parameter defaults the help of optimize shows.
SHOWN_SOLVERS = ("pso", "vpso")


def function_problem(name: str, dim: int, instance: int | None = None) -> Any:
    """The problem ``--function NAME --dim D --instance K`` names (see
    :func:`function_options`)."""
    kind, options = function_options(name, dim, instance)
    return kind.build(options)


def function_options(name: str, dim: int, instance: int | None = None) -> tuple[Any, dict]:
    """The problem kind ``--function NAME --dim D --instance K`` names and its options.

    ``NAME`` is a benchmark function (the problem kind ``function``), or ``KIND:REST`` for
    another registered problem kind, e.g. ``bbob:f3``: the kind parses
    ``{kind.key: REST, "dim": D, "instance": K}`` into the options it builds from (without
    ``instance`` when it is None: each kind has its own default).

    Raises
    ------
    InputError
        For an unknown kind, or what the kind refuses.
    """
    prefix, sep, rest = name.partition(":")
    try:
        kind = problem_kind(prefix if sep else "function")
    except InputError as exc:
        raise InputError(f"--function {name}: {exc}") from None
    entry = {kind.key or kind.name: rest if sep else name, "dim": dim}
    if instance is not None:
        entry["instance"] = instance
    return kind, kind.parse(entry, "--function", Path("."))


def _cmd_optimize(args: argparse.Namespace) -> int:
    from planners import known_optimum

    check_solver(args.solver)
    kind, options = function_options(args.function, args.dim, args.instance)
    problem = kind.build(options)
    params = solver_params(args)
    solver = make_solver(args.solver, **params)
    result = solve_checked(solver, problem, rng=args.seed, where=f"solver {args.solver!r}")
    f_opt = known_optimum(problem)
    gap = f" (f - f* = {result.fun - f_opt:.6g})" if f_opt else ""
    print(
        f"{result.solver} on {result.problem}: best f = {result.fun:.6g}{gap} "
        f"after {result.nit} iterations, {result.nfev} evaluations, "
        f"{result.wall_time_s:.3f} s ({result.message})"
    )
    if args.json is not None:
        payload = result.to_dict()
        payload["params"] = params_of(solver, params)
        payload["instance"] = options.get("instance", args.instance)  # the kind's default
        write_json(args.json, payload)
        print(f"wrote {args.json}")
    return 0


def _function_names() -> str:
    from scenarios import BENCHMARKS

    return ", ".join(BENCHMARKS)


def add_commands(sub: Any) -> None:
    """Add ``optimize`` to the subcommands ``sub``."""
    p = sub.add_parser(
        "optimize",
        help="minimise a benchmark function with one solver and seed",
        description="Minimise a benchmark function with any solver (PSO, VPSO, a registered "
        "or plugin solver) and one seed; print the best value, optionally write the run.",
    )
    p.add_argument(
        "--function",
        required=True,
        metavar="NAME",
        help=f"a benchmark function ({_function_names()}), or KIND:NAME of another "
        "problem kind (e.g. bbob:f3)",
    )
    p.add_argument(
        "--dim",
        required=True,
        type=positive_int,
        metavar="D",
        help="dimension (>= 2 for rosenbrock)",
    )
    p.add_argument(
        "--instance",
        type=nonneg_int,
        default=None,
        metavar="K",
        help="the instance (default: the kind's own; benchmark functions: 0 = the textbook "
        "function, K >= 1 = a seeded shift of the optimum; bbob: 1)",
    )
    p.add_argument(
        "--solver",
        required=True,
        metavar="NAME",
        help="a solver: a name listed by 'swarmpath solvers', NAME+ipopt or package.module:Name",
    )
    p.add_argument("--seed", required=True, type=seed_int, help="random seed")
    add_solver_options(p, solvers=SHOWN_SOLVERS)
    p.add_argument(
        "--json", type=output_path, default=None, metavar="FILE", help="write the run here"
    )
    p.set_defaults(run=_cmd_optimize, prog=p.prog)
