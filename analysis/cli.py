"""The ``swarmpath`` command: thin argparse subcommands over the library.

Every subcommand parses its options, calls the library and prints. Bad input
(an :class:`planners.InputError`, or an argparse error) prints one line on stderr
and exits with status 2, without a traceback.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, NoReturn

from planners import BOUNDARY_MODES, InputError, make_solver
from planners.validation import json_scalar
from scenarios import BENCHMARKS, benchmark

__all__ = ["main", "build_parser"]

log = logging.getLogger(__name__)


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line: ``swarmpath optimize: error: ...``."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}\n")


# -- option types: each rejects a bad value with a message naming it ----------------
def _int_at_least(minimum: int) -> Callable[[str], int]:
    """An argparse type: an integer ``>= minimum``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {value}")
        return value

    return parse


_positive_int = _int_at_least(1)
_nonneg_int = _int_at_least(0)


def _finite(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite, got {text}")
    return value


def _positive_float(text: str) -> float:
    value = _finite(text)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


def _default_track_solver() -> str:
    from planners import solver_names

    return "vpso+ipopt" if "vpso+ipopt" in solver_names() else "vpso"


def _nonneg(text: str) -> float:
    value = _finite(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return value


def _inertia(text: str) -> float | tuple[float, float]:
    """``0.7`` (constant) or ``0.9:0.4`` (linear schedule)."""
    parts = text.split(":")
    if len(parts) > 2:
        raise argparse.ArgumentTypeError(f"expected W or START:END, got {text!r}")
    values = tuple(_nonneg(p) for p in parts)
    return values[0] if len(values) == 1 else values


def _range(text: str) -> tuple[float, float]:
    parts = text.split(":")
    if len(parts) != 2:
        raise argparse.ArgumentTypeError(f"expected LOW:HIGH, got {text!r}")
    lo, hi = (_nonneg(p) for p in parts)
    if lo > hi:
        raise argparse.ArgumentTypeError(f"LOW must be <= HIGH, got {text!r}")
    return lo, hi


def _key_value(text: str) -> tuple[str, Any]:
    """``KEY=VALUE`` with VALUE a TOML value (``3``, ``0.5``, ``true``, ``[0.5, 1.0]``, ``"x"``)."""
    import tomllib

    key, sep, value = text.partition("=")
    if not sep or not key.strip().isidentifier():
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    try:
        parsed = tomllib.loads(f"v = {value}")["v"]
    except tomllib.TOMLDecodeError:
        parsed = value  # a bare word: take it as a string
    if isinstance(parsed, float) and not math.isfinite(parsed):
        raise argparse.ArgumentTypeError(f"{key} must be finite, got {value}")
    return key.strip(), tuple(parsed) if isinstance(parsed, list) else parsed


def _output_path(text: str) -> Path:
    """A file path we can write to: checked before any work is done."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a directory")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise argparse.ArgumentTypeError(f"directory {parent} does not exist")
    if not os.access(parent, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise argparse.ArgumentTypeError(f"{text} is not writable")
    return path


def _figure_path(text: str) -> Path:
    """A writable path whose extension matplotlib can save (png, pdf, svg, ...)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    path = _output_path(text)
    formats = FigureCanvasAgg(Figure()).get_supported_filetypes()
    suffix = path.suffix.lower().lstrip(".")
    if suffix not in formats:
        raise argparse.ArgumentTypeError(
            f"{text}: unknown figure format {suffix!r}; use one of {', '.join(sorted(formats))}"
        )
    return path


def _gif_path(text: str) -> Path:
    path = _output_path(text)
    if path.suffix.lower() != ".gif":
        raise argparse.ArgumentTypeError(f"{text}: the animation is a GIF, name it *.gif")
    return path


def _add_swarm_options(p: argparse.ArgumentParser, *, iterations: int) -> None:
    """Options shared by every swarm solver (see planners.PSO for their meaning)."""
    g = p.add_argument_group("swarm parameters")
    g.add_argument("--particles", type=_positive_int, default=20, help="swarm size (default 20)")
    g.add_argument(
        "--iterations",
        type=_positive_int,
        default=iterations,
        help=f"maximum iterations (default {iterations})",
    )
    g.add_argument(
        "--w",
        type=_inertia,
        default=(0.9, 0.4),
        metavar="W|START:END",
        help="inertia weight, constant or a linear schedule (default 0.9:0.4)",
    )
    g.add_argument("--c1", type=_nonneg, default=2.0, help="cognitive coefficient (default 2)")
    g.add_argument("--c2", type=_nonneg, default=2.0, help="social coefficient (default 2)")
    g.add_argument(
        "--vmax",
        type=_finite,
        default=0.2,
        help="velocity limit as a fraction of each dimension's range (default 0.2)",
    )
    g.add_argument(
        "--boundary",
        choices=BOUNDARY_MODES,
        default="clip",
        help="positions leaving the box: clip (keep velocity), absorb (zero it) "
        "or reflect (default clip)",
    )
    g.add_argument(
        "--max-nfev", type=_positive_int, default=None, help="stop before exceeding N evaluations"
    )
    g.add_argument("--target", type=_finite, default=None, help="stop when best <= TARGET")
    g.add_argument(
        "--set",
        dest="extra_params",
        action="append",
        default=[],
        type=_key_value,
        metavar="KEY=VALUE",
        help="any other parameter of the solver, VALUE in TOML syntax (repeatable), e.g. "
        "--set max_iter=50 --set smoothness=0.1 for vpso+ipopt",
    )
    g.add_argument(
        "--reset-range",
        type=_range,
        default=None,
        metavar="LOW:HIGH",
        help="VPSO only: reset factor range (default 0.25:0.75; the other reading is 0.5:1)",
    )


def _swarm_params(args: argparse.Namespace) -> dict[str, Any]:
    params: dict[str, Any] = {
        "particles": args.particles,
        "iterations": args.iterations,
        "w": args.w,
        "c1": args.c1,
        "c2": args.c2,
        "vmax": args.vmax,
        "boundary": args.boundary,
        "max_nfev": args.max_nfev,
        "target": args.target,
    }
    for key, value in args.extra_params:
        params[key] = value
    if args.reset_range is not None:
        if not args.solver.startswith("vpso"):
            raise InputError(f"--reset-range applies to vpso only, not to {args.solver!r}")
        params["reset_range"] = args.reset_range
    return params


def _write_json(path: Path, payload: dict[str, Any]) -> None:
    try:
        path.write_text(json.dumps(payload, indent=2, allow_nan=False) + "\n")
    except OSError as exc:
        raise InputError(f"cannot write {path}: {exc.strerror}") from None


# -- subcommands -------------------------------------------------------------------
def _cmd_optimize(args: argparse.Namespace) -> int:
    problem = benchmark(args.function, args.dim, args.instance)
    solver = make_solver(args.solver, **_swarm_params(args))
    result = solver.solve(problem, rng=args.seed)
    print(
        f"{result.solver} on {result.problem}: best f = {result.fun:.6g} "
        f"after {result.nit} iterations, {result.nfev} evaluations, "
        f"{result.wall_time_s:.3f} s ({result.message})"
    )
    if args.json is not None:
        payload = result.to_dict()
        payload["params"] = solver.params()
        payload["instance"] = args.instance
        _write_json(args.json, payload)
        print(f"wrote {args.json}")
    return 0


def _cmd_study(args: argparse.Namespace) -> int:
    from ._study import WorkerLost, run_study
    from ._studyfile import load_study

    config = load_study(args.study)
    if args.runs is not None or args.iterations is not None:
        config = config.with_overrides(runs=args.runs, iterations=args.iterations)
    try:
        out = run_study(
            config,
            args.db,
            workers=args.workers,
            scheduler=args.scheduler,
            batch=args.batch,
            progress=not args.quiet,
        )
    except KeyboardInterrupt:
        print(
            f"swarmpath study: interrupted; finished runs are kept in {args.db}, "
            "run the same command again to resume",
            file=sys.stderr,
        )
        return 130
    except WorkerLost as exc:
        print(
            f"swarmpath study: {exc}; finished runs are kept in {args.db}, "
            "run the same command again to resume",
            file=sys.stderr,
        )
        return 1
    print(
        f"study {config.name!r} (config {out.config_hash}): {out.ran} runs done, "
        f"{out.skipped} already stored, {out.failed} failed, {out.wall_time_s:.1f} s -> {args.db}"
    )
    return 0


def _cmd_table(args: argparse.Namespace) -> int:
    from ._store import read_history, read_runs
    from ._tables import comparison_table, summary_table, to_csv, to_latex, to_markdown

    runs = read_runs(args.db)
    if runs.empty:
        raise InputError(f"--db {args.db}: holds no finished runs")
    if args.kind == "summary":
        table = summary_table(runs, read_history(args.db))
    else:
        if args.metric not in runs.columns or not _numeric(runs[args.metric]):
            numeric = [c for c in runs.columns if _numeric(runs[c]) and c not in ("run", "seed")]
            raise InputError(
                f"--metric {args.metric!r}: not a numeric column of runs; "
                f"choose from {', '.join(numeric)}"
            )
        table = comparison_table(runs, metric=args.metric)
    text = {"markdown": to_markdown, "latex": to_latex, "csv": to_csv}[args.format](table)
    if args.out is not None:
        args.out.write_text(text)
        print(f"wrote {args.out}")
    else:
        print(text)
    return 0


def _numeric(column: Any) -> bool:
    import pandas as pd

    return bool(pd.api.types.is_numeric_dtype(column) and not pd.api.types.is_bool_dtype(column))


def _cmd_plot(args: argparse.Namespace) -> int:
    from ._plots import save_figures
    from ._store import read_history, read_runs

    runs = read_runs(args.db)
    if runs.empty:
        raise InputError(f"--db {args.db}: holds no finished runs")
    try:
        args.out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--out {args.out}: cannot create ({exc.strerror})") from None
    paths = save_figures(runs, read_history(args.db), args.out)
    for p in paths:
        print(p)
    return 0


def _save_figure(ax: Any, path: Path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig = ax.figure
    FigureCanvasAgg(fig)
    try:
        fig.savefig(path, dpi=130)
    except OSError as exc:
        raise InputError(f"cannot write {path}: {exc.strerror}") from None


def _plan_from_args(args: argparse.Namespace) -> Any:
    from ._plan import plan

    params = _swarm_params(args)
    return plan(args.scenario, args.solver, seed=args.seed, fitness=args.fitness, **params)


def _print_plan(out: Any) -> None:
    m, res = out.metrics, out.result
    gap = m["optimality_gap"]
    print(
        f"{res.solver} on {out.problem.name}: length {m['length']:.4f} "
        f"(optimum {m['optimal_length']:.4f}, gap {100 * gap:.2f}%), "
        f"clearance {m['clearance']:.4f} vs d_safe {out.problem.scenario.d_safe:g} "
        f"({'feasible' if m['feasible'] else 'NOT feasible'}), "
        f"{res.nfev} evaluations, {res.wall_time_s:.3f} s"
    )
    if "refine_accepted" in res.extra:
        e = res.extra
        print(
            f"  refinement {'accepted' if e['refine_accepted'] else 'rejected'}: "
            f"{e.get('refine_reason', '')}; seed length {e.get('seed_length', float('nan')):.4f}"
        )


def _cmd_plan(args: argparse.Namespace) -> int:
    from ._plan import plan_record

    out = _plan_from_args(args)
    _print_plan(out)
    if args.json is not None:
        record = plan_record(out)
        _write_json(args.json, record)
        print(f"wrote {args.json}")
    if args.plot is not None:
        from ._pathplots import plan_plot

        _save_figure(plan_plot(out.problem, out.result), args.plot)
        print(f"wrote {args.plot}")
    return 0


def _cmd_track(args: argparse.Namespace) -> int:
    from planners._tracking import MAX_ROBOTS

    from ._plan import load_plan, track

    if args.robots > MAX_ROBOTS:  # before any planning work
        raise InputError(f"--robots: at most {MAX_ROBOTS}, got {args.robots}")
    if args.path is not None:
        problem, x = load_plan(args.path)
        if args.scenario is not None:
            from scenarios import load_scenario

            if load_scenario(args.scenario) != problem.scenario:
                raise InputError(
                    f"--path {args.path}: plans scenario {problem.scenario.name!r}, "
                    f"not {args.scenario!r}; drop SCENARIO or give the matching one"
                )
    elif args.scenario is None:
        raise InputError("give a SCENARIO to plan, or --path PLAN.json")
    else:
        out = _plan_from_args(args)
        _print_plan(out)
        problem, x = out.problem, out.result.x
    points, result = track(
        problem, x, robots=args.robots, seed=args.seed, speed=args.speed, method=args.method
    )
    met = result.metrics
    print(
        f"{result.robots} robots on {problem.scenario.name} ({result.method}, dt {result.dt:g}, "
        f"{len(result.times) - 1} steps): centre error RMS {met.centre_rms_error:.4f} "
        f"max {met.centre_max_error:.4f}; min spacing {met.min_pair_distance:.3f}; "
        f"min robot clearance {met.min_clearance:.3f}; max swarm radius "
        f"{met.max_swarm_radius:.3f}; goal reached at {met.goal_time:.2f} s"
    )
    verdict = []
    verdict.append("collision-free" if met.collision_free else "COLLISION with an obstacle")
    verdict.append("robots kept apart" if met.robots_separated else "robots came too close")
    print("  " + ", ".join(verdict))
    if args.json is not None:
        row = {k: json_scalar(v) for k, v in result.to_row().items()}
        row["scenario"] = problem.scenario.name
        row["path"] = points[:: max(1, len(points) // 500)].tolist()
        _write_json(args.json, row)
        print(f"wrote {args.json}")
    if args.plot is not None:
        from ._pathplots import tracking_plot

        _save_figure(tracking_plot(problem.scenario, points, result), args.plot)
        print(f"wrote {args.plot}")
    if args.animate is not None:
        from ._pathplots import animate_tracking

        animate_tracking(problem.scenario, points, result, args.animate)
        print(f"wrote {args.animate}")
    return 0


def _cmd_scenarios(args: argparse.Namespace) -> int:
    from scenarios import (
        generate_scenario,
        list_scenarios,
        load_scenario,
        scenario_optimum,
        scenario_to_toml,
    )

    if args.action == "list":
        print(
            f"{'name':<14}{'obstacles':>10}{'d_safe':>8}{'splines':>9}{'optimum':>10}  description"
        )
        for name in list_scenarios():
            scn = load_scenario(name)
            opt = scenario_optimum(scn).length
            desc = " ".join(scn.description.split())
            print(
                f"{name:<14}{scn.n_obstacles:>10}{scn.d_safe:>8g}{scn.n_splines:>9}"
                f"{opt:>10.4f}  {desc[:70]}"
            )
        return 0
    if args.obstacles is None or args.seed is None:
        raise InputError("scenarios generate needs --obstacles K and --seed S")
    scn = generate_scenario(args.obstacles, args.seed, name=args.name)
    text = scenario_to_toml(scn)
    if args.out is None:
        print(text, end="")
    else:
        try:
            args.out.write_text(text)
        except OSError as exc:
            raise InputError(f"cannot write {args.out}: {exc.strerror}") from None
        print(f"wrote {args.out} (optimum length {scenario_optimum(scn).length:.4f})")
    return 0


def _add_plan_options(
    p: argparse.ArgumentParser, *, solver_default: str | None, optional: bool = False
) -> None:
    from planners import solver_names
    from scenarios import FITNESSES

    p.add_argument(
        "scenario",
        nargs="?" if optional else None,
        help="a shipped scenario name (see 'scenarios list') or a TOML file"
        + (" (optional with --path)" if optional else ""),
    )
    p.add_argument(
        "--solver",
        default=solver_default,
        required=solver_default is None,
        choices=solver_names(),
        help="solver" + (f" (default {solver_default})" if solver_default else ""),
    )
    p.add_argument("--seed", type=_nonneg_int, default=0, help="random seed (default 0)")
    p.add_argument(
        "--fitness",
        choices=FITNESSES,
        default="paper",
        help="paper: f1*f2 as in the paper; penalty: length plus a large violation penalty",
    )
    _add_swarm_options(p, iterations=100)


def _cmd_report(args: argparse.Namespace) -> int:
    from ._report import build_report
    from ._study import WorkerLost

    argv = ["swarmpath", "report", "--out", str(args.out)] + (["--quick"] if args.quick else [])
    try:
        outcome = build_report(
            args.out,
            quick=args.quick,
            workers=args.workers,
            scheduler=args.scheduler,
            progress=not args.quiet,
            command=" ".join(argv),
        )
    except KeyboardInterrupt:
        print(
            f"swarmpath report: interrupted; finished runs are kept in {args.out}, "
            "run the same command again to resume",
            file=sys.stderr,
        )
        return 130
    except WorkerLost as exc:
        print(
            f"swarmpath report: {exc}; finished runs are kept in {args.out}, "
            "run the same command again to resume",
            file=sys.stderr,
        )
        return 1
    for name, ran, skipped in outcome.studies:
        print(f"study {name}: {ran} runs computed, {skipped} already stored")
    for claim in outcome.claims:
        print(f"  {claim.verdict:>13}: {claim.claim}")
    print(f"wrote {outcome.readme}")
    return 0


def _db_path(text: str) -> Path:
    return Path(text)


def build_parser() -> argparse.ArgumentParser:
    """The ``swarmpath`` argument parser with all its subcommands."""
    parser = _Parser(
        prog="swarmpath",
        description="Particle swarm optimisation (PSO, VPSO) for multi-robot path planning.",
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress details")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    p = sub.add_parser(
        "optimize",
        help="minimise a benchmark function with one solver and seed",
        description="Minimise one of the benchmark functions with PSO or VPSO.",
    )
    p.add_argument("--function", required=True, choices=list(BENCHMARKS), help="benchmark function")
    p.add_argument("--dim", required=True, type=_positive_int, help="dimension (>= 2 rosenbrock)")
    p.add_argument(
        "--instance",
        type=_nonneg_int,
        default=0,
        help="0 = textbook function, K >= 1 = seeded shift of the optimum (default 0)",
    )
    p.add_argument("--solver", required=True, choices=["pso", "vpso"], help="solver")
    p.add_argument("--seed", required=True, type=_nonneg_int, help="random seed")
    _add_swarm_options(p, iterations=1000)
    p.add_argument("--json", type=_output_path, default=None, help="write the result here")
    p.set_defaults(run=_cmd_optimize)

    p = sub.add_parser(
        "report",
        help="reproduce the paper's experiments and write a report (the main job)",
        description="Run the shipped paper studies (resuming what is stored in DIR) and write "
        "DIR/README.md with figures, tables and a verdict on each of the paper's claims.",
    )
    p.add_argument(
        "--out", type=Path, default=Path("reports/paper"), help="report folder (reports/paper)"
    )
    p.add_argument("--quick", action="store_true", help="few runs and iterations (~1 minute)")
    ex = p.add_mutually_exclusive_group()
    ex.add_argument(
        "--workers", type=_positive_int, default=None, help="local processes (default: cores)"
    )
    ex.add_argument("--scheduler", default=None, help="Dask scheduler address, tcp://HOST:PORT")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(run=_cmd_report)

    p = sub.add_parser(
        "plan",
        help="plan a path through an obstacle scenario",
        description="Plan a string of Ferguson splines from start to goal with a swarm "
        "solver; report its exact length, clearance, feasibility and optimality gap.",
    )
    _add_plan_options(p, solver_default=None)
    p.add_argument("--json", type=_output_path, default=None, help="write the plan here")
    p.add_argument("--plot", type=_figure_path, default=None, help="write a figure (PNG) here")
    p.set_defaults(run=_cmd_plan)

    p = sub.add_parser(
        "track",
        help="plan a path (or read one) and simulate a robot swarm tracking it",
        description="Robots under PD control with attraction/repulsion follow the planned "
        "centre path at constant speed; prints the tracking and safety metrics.",
    )
    _add_plan_options(p, solver_default=_default_track_solver(), optional=True)
    p.add_argument("--path", type=Path, default=None, help="a plan JSON from 'plan --json'")
    p.add_argument("--robots", type=_positive_int, default=6, help="number of robots (default 6)")
    p.add_argument(
        "--speed", type=_positive_float, default=1.0, help="reference speed (default 1.0)"
    )
    p.add_argument("--method", choices=["rk4", "euler"], default="rk4", help="integrator")
    p.add_argument("--json", type=_output_path, default=None, help="write the metrics here")
    p.add_argument("--plot", type=_figure_path, default=None, help="write a figure (PNG) here")
    p.add_argument("--animate", type=_gif_path, default=None, help="write a GIF here")
    p.set_defaults(run=_cmd_track)

    p = sub.add_parser(
        "scenarios",
        help="list the shipped scenarios or generate a random solvable one",
        description="'list' shows the shipped scenarios; 'generate' writes a seeded random "
        "scenario that is guaranteed to have a feasible path.",
    )
    p.add_argument("action", choices=["list", "generate"])
    p.add_argument("--obstacles", type=_nonneg_int, default=None, help="generate: obstacles")
    p.add_argument("--seed", type=_nonneg_int, default=None, help="generate: random seed")
    p.add_argument("--name", default=None, help="generate: scenario name")
    p.add_argument("--out", type=_output_path, default=None, help="generate: write TOML here")
    p.set_defaults(run=_cmd_scenarios)

    p = sub.add_parser(
        "study",
        help="run a study (many seeds x solvers x problems) into a resumable SQLite store",
        description="Run every run of a study not yet in the store. Killed or interrupted, "
        "it keeps the finished runs; the same command resumes.",
    )
    p.add_argument("study", help="a study file (TOML) or a shipped study name")
    p.add_argument("--db", required=True, type=_db_path, help="the study's SQLite store")
    ex = p.add_mutually_exclusive_group()
    ex.add_argument(
        "--workers",
        type=_positive_int,
        default=None,
        help="local worker processes (default: the number of cores; 1 = serial)",
    )
    ex.add_argument(
        "--scheduler", default=None, help="Dask distributed scheduler address, tcp://HOST:PORT"
    )
    p.add_argument(
        "--batch", type=_positive_int, default=None, help="runs per task (default: automatic)"
    )
    p.add_argument("--runs", type=_positive_int, default=None, help="override the study's runs")
    p.add_argument(
        "--iterations", type=_positive_int, default=None, help="override every solver's iterations"
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=_cmd_study)

    p = sub.add_parser(
        "table",
        help="summary or pairwise comparison table of a study store",
        description="Tables from the store only: per (problem, solver) statistics, or the "
        "pairwise Mann-Whitney U comparison with Holm correction and A12 effect sizes.",
    )
    p.add_argument("--db", required=True, type=_db_path, help="the study's SQLite store")
    p.add_argument("--kind", choices=["summary", "comparison"], default="summary")
    p.add_argument("--format", choices=["markdown", "latex", "csv"], default="markdown")
    p.add_argument("--metric", default="fun", help="comparison metric column (default fun)")
    p.add_argument("--out", type=_output_path, default=None, help="write to FILE, not stdout")
    p.set_defaults(run=_cmd_table)

    p = sub.add_parser(
        "plot",
        help="convergence, ECDF and box-plot figures of a study store",
        description="Figures from the store only, one set per problem, as PNG files.",
    )
    p.add_argument("--db", required=True, type=_db_path, help="the study's SQLite store")
    p.add_argument("--out", required=True, type=Path, help="output directory")
    p.set_defaults(run=_cmd_plot)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``swarmpath`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    run: Callable[[argparse.Namespace], int] = args.run
    try:
        return run(args)
    except InputError as exc:
        print(f"swarmpath {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"swarmpath {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
