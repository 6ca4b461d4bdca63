"""``swarmpath plan`` and ``swarmpath track``: a path through a scenario, and a robot
swarm following it."""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from planners import InputError

from ._options import (
    figure_path,
    gif_path,
    nonneg,
    output_path,
    positive_float,
    positive_int,
    seed_int,
    set_default_text,
)
from ._output import save_figure, write_json
from ._solver_options import add_solver_options, check_solver, solver_params

__all__ = ["add_commands"]

#: Whose parameter defaults the help of plan and track shows.
SHOWN_SOLVERS = ("pso", "vpso", "pso+ipopt", "vpso+ipopt")


@dataclasses.dataclass(frozen=True)
class _TrackOption:
    """A track option: an argument of analysis.harness._plan.track, or a TrackingParams field."""

    flag: str
    dest: str
    type: Callable[[str], Any] | None
    metavar: str | None
    help: str
    field: str | None = None  # the TrackingParams field; None: a keyword of track()
    choices: tuple[str, ...] | None = None


_TRACK_OPTIONS = (
    _TrackOption("--robots", "robots", positive_int, "M", "number of robots"),
    _TrackOption("--speed", "speed", positive_float, "V", "reference speed along the path"),
    _TrackOption("--method", "method", None, None, "integrator", choices=("rk4", "euler")),
    _TrackOption(
        "--dt",
        "dt",
        positive_float,
        "SECONDS",
        "time step of the simulation (refused beyond the integrator's stability limit for "
        "the controller)",
    ),
    _TrackOption("--kp", "kp", nonneg, "KP", "PD controller: proportional gain", "k_p"),
    _TrackOption("--kd", "kd", nonneg, "KD", "PD controller: derivative gain", "k_d"),
    _TrackOption(
        "--spawn-radius",
        "spawn_radius",
        nonneg,
        "R",
        "robots start at rest on a disc of this radius around the start",
        "spawn_radius",
    ),
    # Each option is checked against TrackingParams' fields when given (one line if absent).
    _TrackOption(
        "--robot-radius",
        "robot_radius",
        nonneg,
        "R",
        "robots are discs of this radius (0: points); the safety metrics measure from "
        "their surfaces",
        "robot_radius",
    ),
)


def _tracking_params_class() -> Any:
    from planners.tracking import TrackingParams

    return TrackingParams


def _track_default(option: _TrackOption) -> str:
    """The library's default of a track option, for --help."""
    from ._options import show_value

    if option.field is None:
        from ..harness import track

        return show_value(inspect.signature(track).parameters[option.dest].default)
    for f in dataclasses.fields(_tracking_params_class()):
        if f.name == option.field:
            return show_value(f.default)
    return "not supported by this version of the tracking model"


def _tracking_params(args: argparse.Namespace) -> Any:
    """The TrackingParams of the options given (None: the defaults)."""
    chosen = {o.field: (o.flag, vars(args)[o.dest]) for o in _TRACK_OPTIONS if o.field}
    chosen = {k: v for k, v in chosen.items() if v[1] is not None}
    if not chosen:
        return None
    cls = _tracking_params_class()
    fields = {f.name for f in dataclasses.fields(cls)}
    for name, (flag, _) in chosen.items():
        if name not in fields:
            raise InputError(f"{flag}: not supported by this version of the tracking model")
    return cls(**{name: value for name, (_, value) in chosen.items()})


def _track_margin() -> float:
    from ..harness import TRACK_MARGIN

    return TRACK_MARGIN


def _default_track_solver() -> str:
    from planners import solver_names

    return "vpso+ipopt" if "vpso+ipopt" in solver_names() else "vpso"


def _plan_from_args(args: argparse.Namespace, scenario: Any = None) -> Any:
    from ..harness import plan

    check_solver(args.solver)
    params = solver_params(args)
    scenario = args.scenario if scenario is None else scenario
    return plan(scenario, args.solver, seed=args.seed, fitness=args.fitness, **params)


def _margined(args: argparse.Namespace) -> Any:
    """The scenario ``track`` plans on: d_safe plus ``--margin`` (default the formation
    margin measured from flights), or the largest margin a feasible path leaves."""
    from scenarios import load_scenario, with_margin

    from ..harness import TRACK_MARGIN, track_margin

    scn = load_scenario(args.scenario)
    asked = TRACK_MARGIN if args.margin is None else args.margin
    margin = track_margin(scn, asked)
    if margin < asked:
        print(
            f"note: no feasible path of {scn.name} keeps d_safe + {asked:g}; planned with "
            f"d_safe + {margin:.3g}, the largest margin that leaves one (the formation may "
            "come closer than d_safe)"
        )
    return with_margin(scn, margin) if margin > 0 else scn


def _number(value: Any) -> float | None:
    """``value`` as a float, None when it is missing or not finite."""
    return None if value is None or not math.isfinite(value) else float(value)


def _print_plan(out: Any, prog: str) -> None:
    m, res = out.metrics, out.result
    gap, optimum = _number(m["optimality_gap"]), _number(m["optimal_length"])
    optimum_text = "none known" if optimum is None else f"{optimum:.4f}"
    if m["optimal_length"] is not None and math.isinf(m["optimal_length"]):
        optimum_text = "none: no feasible path"
        # Not an error: the scenario is valid and the plan is written (feasible: false);
        # one line says why no solver can make it feasible.
        print(
            f"{prog}: warning: no feasible path exists: {out.problem.scenario.name!r} has "
            "start and goal separated by obstacles (or a wall) inflated by d_safe; the plan "
            "is the solver's best path, which is NOT feasible",
            file=sys.stderr,
        )
    gap_text = "" if gap is None else f", gap {100 * gap:.2f}%"
    what = "" if out.polyline is None else f" (a polyline of {len(out.polyline)} waypoints)"
    splines = len(res.x) // 4
    if out.polyline is None and splines != out.problem.n_splines:  # a refined polish
        what = f" ({splines} splines)"
    if out.polyline is not None and len(out.polyline) < 2:
        print(
            f"{res.solver} on {out.problem.name}: found no path ({res.message}), "
            f"{res.wall_time_s:.3f} s"
        )
        return
    print(
        f"{res.solver} on {out.problem.name}{what}: length {m['length']:.4f} "
        f"(optimum {optimum_text}{gap_text}), "
        f"clearance {m['clearance']:.4f} vs d_safe {out.problem.scenario.d_safe:g} "
        f"({'feasible' if m['feasible'] else 'NOT feasible'}), "
        f"{res.nfev} evaluations, {res.wall_time_s:.3f} s"
    )
    e = res.extra
    accepted = e.get("polish_accepted")
    if accepted is not None:
        reason = e.get("polish_reason", "")
        base = e.get("base_fun")
        base_text = "" if base is None else f"; the search's fitness {base:.4f}"
        print(f"  polish {'accepted' if accepted else 'rejected'}: {reason}{base_text}")


def _cmd_plan(args: argparse.Namespace) -> int:
    from ..harness import plan_record

    out = _plan_from_args(args)
    _print_plan(out, args.prog)
    if args.json is not None:
        write_json(args.json, plan_record(out))
        print(f"wrote {args.json}")
    if args.plot is not None:
        from ..evidence import plan_plot

        save_figure(plan_plot(out.problem, out.result), args.plot)
        print(f"wrote {args.plot}")
    return 0


def _path_to_fly(args: argparse.Namespace) -> tuple[Any, dict[str, Any], str]:
    """The problem and the path ``track`` flies (``{"x": ...}`` or ``{"waypoints": ...}``),
    from ``--path`` or planned now, and the path's type."""
    from ..harness import read_plan

    if args.path is not None:
        loaded = read_plan(args.path)
        problem = loaded.problem
        if args.scenario is not None:
            from scenarios import load_scenario

            named = load_scenario(args.scenario)  # the plan's splines may be more (refined)
            if dataclasses.replace(named, n_splines=problem.n_splines) != problem.scenario:
                raise InputError(
                    f"--path {args.path}: plans scenario {problem.scenario.name!r}, "
                    f"not {args.scenario!r}; drop SCENARIO or give the matching one"
                )
        if loaded.waypoints is not None:
            return problem, {"waypoints": loaded.waypoints}, loaded.path_type
        return problem, {"x": loaded.x}, loaded.path_type
    if args.scenario is None:
        raise InputError("give a SCENARIO to plan, or --path PLAN.json")
    out = _plan_from_args(args, _margined(args))
    _print_plan(out, args.prog)
    if out.polyline is not None:
        return out.problem, {"waypoints": out.polyline}, out.path_type
    return out.problem, {"x": out.result.x}, out.path_type


def _cmd_track(args: argparse.Namespace) -> int:
    from planners.tracking import MAX_ROBOTS, MAX_SPEED

    from ..harness import check_track, flight_failure, track

    # every check before any planning work
    if args.robots is not None and args.robots > MAX_ROBOTS:
        raise InputError(f"--robots: at most {MAX_ROBOTS}, got {args.robots}")
    if args.speed is not None and args.speed > MAX_SPEED:
        raise InputError(f"--speed: at most {MAX_SPEED:g}, got {args.speed:g}")
    tracking = _tracking_params(args)
    given = {o.dest: vars(args)[o.dest] for o in _TRACK_OPTIONS if o.field is None}
    given = {k: v for k, v in given.items() if v is not None}
    check_track(**given, params=tracking)  # a step the controller cannot integrate
    problem, path, path_type = _path_to_fly(args)
    points, result = track(problem, **path, seed=args.seed, params=tracking, **given)
    failure = flight_failure(result)
    if failure is not None:  # never reported as a flight, nor written
        raise InputError(failure)
    met = result.metrics
    print(
        f"{result.robots} robots on {problem.scenario.name} ({result.method}, dt {result.dt:g}, "
        f"{len(result.times) - 1} steps): centre error RMS {met.centre_rms_error:.4f} "
        f"max {met.centre_max_error:.4f}; min spacing {met.min_pair_distance:.3f}; "
        f"min robot clearance {met.min_clearance:.3f}; max swarm radius "
        f"{met.max_swarm_radius:.3f}; goal reached at {met.goal_time:.2f} s"
    )
    verdict = [
        "collision-free" if met.collision_free else "COLLISION with an obstacle",
        "robots kept apart" if met.robots_separated else "robots came too close",
    ]
    print("  " + ", ".join(verdict))
    _print_safety(problem, met)
    if args.json is not None:
        _write_track_json(args.json, problem, points, result, path_type, given.get("speed"))
    if args.plot is not None:
        from ..evidence import tracking_plot

        save_figure(tracking_plot(problem.scenario, points, result), args.plot)
        print(f"wrote {args.plot}")
    if args.animate is not None:
        from ..evidence import animate_tracking

        animate_tracking(problem.scenario, points, result, args.animate)
        print(f"wrote {args.animate}")
    return 0


def _print_safety(problem: Any, met: Any) -> None:
    scn = problem.scenario
    print(
        f"  {'SAFE' if met.safe else 'NOT safe'} at d_safe {scn.base_d_safe:g}: min body "
        f"clearance {met.min_clearance:.3f} (needs {met.required_clearance:g}), map clearance "
        f"{met.min_map_clearance:.3f}; largest body excursion from the centre path "
        f"{met.max_excursion:.3f} (planned margin {scn.d_safe - scn.base_d_safe:.3g})"
    )


def _write_track_json(
    path: Path, problem: Any, points: Any, result: Any, path_type: str, speed: float | None
) -> None:
    """The track JSON and, beside it, the trajectory file it names."""
    from ..harness import TRACK_SPEED, track_record, trajectory_path, write_trajectories

    npz = trajectory_path(path)
    speed = TRACK_SPEED if speed is None else speed
    write_trajectories(npz, problem, points, result, speed=speed)
    row = track_record(
        problem, points, result, speed=speed, path_type=path_type, trajectories=npz.name
    )
    write_json(path, row)
    print(f"wrote {path} and {npz}")


def _add_plan_options(
    p: argparse.ArgumentParser, *, solver_default: str | None, optional: bool = False
) -> None:
    from scenarios import FITNESSES

    p.add_argument(
        "scenario",
        nargs="?" if optional else None,
        help="a shipped scenario name (see 'swarmpath scenarios list') or a TOML file"
        + (" (optional with --path)" if optional else ""),
    )
    p.add_argument(
        "--solver",
        default=solver_default,
        required=solver_default is None,
        metavar="NAME",
        help="a solver: a name listed by 'swarmpath solvers', NAME+ipopt or package.module:Name",
    )
    p.add_argument("--seed", type=seed_int, default=0, help="random seed")
    p.add_argument(
        "--fitness",
        choices=FITNESSES,
        default="paper",
        help="paper: f1*f2 as in the paper (length times a mild clearance factor); "
        "penalty: length plus a violation penalty of at least the start-goal distance; "
        "feasible-first: any feasible path beats any infeasible one; feasible paths are "
        "ranked by length, infeasible ones by their violation",
    )
    add_solver_options(p, solvers=SHOWN_SOLVERS)


def add_commands(sub: Any) -> None:
    """Add ``plan`` and ``track`` to the subcommands ``sub``."""
    p = sub.add_parser(
        "plan",
        help="plan a path through an obstacle scenario",
        description="Plan a string of Ferguson splines from start to goal with a solver "
        "(an OMPL planner, ompl-*, plans a polyline: the plan is that polyline, and "
        "ompl-*+ipopt polishes a spline fitted to it); report its exact length, clearance, "
        "feasibility and optimality gap. On a scenario "
        "where no feasible path exists the plan is still made and written (feasible: false), "
        "with a warning line on stderr and exit status 0.",
    )
    _add_plan_options(p, solver_default=None)
    p.add_argument(
        "--json", type=output_path, default=None, metavar="FILE", help="write the plan here"
    )
    p.add_argument(
        "--plot",
        type=figure_path,
        default=None,
        metavar="FILE",
        help="write a figure here (PNG, PDF, SVG, ...)",
    )
    p.set_defaults(run=_cmd_plan, prog=p.prog)
    _add_track_command(sub)


def _add_track_command(sub: Any) -> None:
    """Add ``track`` to the subcommands ``sub``."""
    p = sub.add_parser(
        "track",
        help="plan a path (or read one) and simulate a robot swarm tracking it",
        description="Robots under PD control with attraction/repulsion follow the planned "
        "centre path at constant speed; prints the tracking and safety metrics.",
    )
    _add_plan_options(p, solver_default=_default_track_solver(), optional=True)
    p.add_argument(
        "--path",
        type=Path,
        default=None,
        metavar="PLAN.json",
        help="a plan from 'plan --json': a spline, or the polyline of an OMPL planner",
    )
    p.add_argument(
        "--margin",
        type=nonneg,
        default=None,
        metavar="M",
        help="plan the centre path with d_safe + M, the room the formation needs beside it "
        f"(default: the formation margin measured from flights, {_track_margin():g}; less on "
        "a scene where no feasible path keeps it; not used with --path)",
    )
    g = p.add_argument_group(
        "robots and controller",
        "Passed to the simulation only when given; the defaults "
        "shown are the tracking model's own.",
    )
    for o in _TRACK_OPTIONS:
        action = g.add_argument(
            o.flag,
            dest=o.dest,
            type=o.type,
            choices=o.choices,
            default=None,
            metavar=o.metavar,
            help=o.help,
        )
        set_default_text(action, lambda o=o: _track_default(o))
    p.add_argument(
        "--json",
        type=output_path,
        default=None,
        metavar="FILE",
        help="write the metrics here, and every robot's trajectory beside it (FILE without "
        ".json, plus .trajectories.npz; the JSON names it)",
    )
    p.add_argument(
        "--plot",
        type=figure_path,
        default=None,
        metavar="FILE",
        help="write a figure here (PNG, PDF, SVG, ...)",
    )
    p.add_argument(
        "--animate", type=gif_path, default=None, metavar="FILE", help="write a GIF here"
    )
    p.set_defaults(run=_cmd_track, prog=p.prog)
