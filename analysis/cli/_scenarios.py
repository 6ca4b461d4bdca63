"""``swarmpath scenarios list`` and ``swarmpath scenarios generate``."""

from __future__ import annotations

import argparse
from typing import Any

from ._options import Parser, nonneg_int, output_path, seed_int
from ._output import wrap, write_text

__all__ = ["add_commands"]

_COLUMNS = f"{'name':<14}{'obstacles':>10}{'d_safe':>8}{'splines':>9}{'optimum':>10}  "


def _cmd_list(args: argparse.Namespace) -> int:
    from scenarios import list_scenarios, load_scenario, scenario_optimum

    rows = [(_COLUMNS, "description")]
    for name in list_scenarios():
        scn = load_scenario(name)
        opt = scenario_optimum(scn).length
        left = f"{name:<14}{scn.n_obstacles:>10}{scn.d_safe:>8g}{scn.n_splines:>9}{opt:>10.4f}  "
        rows.append((left, scn.description))
    for line in wrap(rows, indent=len(_COLUMNS)):
        print(line)
    return 0


def _cmd_generate(args: argparse.Namespace) -> int:
    from scenarios import generate_scenario, scenario_optimum, scenario_to_toml

    scn = generate_scenario(args.obstacles, args.seed, name=args.name)
    text = scenario_to_toml(scn)
    if args.out is None:
        print(text, end="")
    else:
        write_text(args.out, text)
        print(f"wrote {args.out} (optimum length {scenario_optimum(scn).length:.4f})")
    return 0


def add_commands(sub: Any) -> None:
    """Add ``scenarios`` (with its actions ``list`` and ``generate``) to ``sub``."""
    p = sub.add_parser(
        "scenarios",
        help="list the shipped scenarios or generate a random solvable one",
        description="'list' shows the shipped scenarios; 'generate' writes a seeded random "
        "scenario that is guaranteed to have a feasible path.",
    )
    actions = p.add_subparsers(dest="action", metavar="ACTION", parser_class=Parser)
    actions.required = True

    a = actions.add_parser(
        "list",
        help="the shipped scenarios with their exact optimum and description",
        description="The shipped scenarios: obstacles, safety distance, splines, the exact "
        "shortest feasible length and the description.",
    )
    a.set_defaults(run=_cmd_list, prog=a.prog)

    a = actions.add_parser(
        "generate",
        help="write a seeded random scenario that has a feasible path",
        description="Draw a random scene on a 10 x 10 map (start and goal near opposite "
        "corners) until it has a feasible path; print or write it as TOML.",
    )
    a.add_argument(
        "--obstacles", required=True, type=nonneg_int, metavar="K", help="number of obstacles"
    )
    a.add_argument("--seed", required=True, type=seed_int, help="random seed")
    a.add_argument(
        "--name",
        default=None,
        help="scenario name (default: random-K, K the number of obstacles)",
    )
    a.add_argument(
        "--out",
        type=output_path,
        default=None,
        metavar="FILE",
        help="write the TOML here (default: print it)",
    )
    a.set_defaults(run=_cmd_generate, prog=a.prog)
