"""``swarmpath report``, ``study`` and ``studies``: experiments in a resumable store
(what is drawn from stores: :mod:`._results`)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from ._options import MAX_WORKERS, integer, output_dir, positive_int
from ._output import wrap
from ._suite import add_suite

__all__ = ["add_commands"]

_workers = integer(1, MAX_WORKERS)


def _cmd_study(args: argparse.Namespace) -> int:
    from ..harness import WorkerLost, executor_for, load_study, run_study

    config = load_study(args.study)
    executor = executor_for(args.workers, args.scheduler, args.executor)
    if args.runs is not None or args.iterations is not None:
        config = config.with_overrides(runs=args.runs, iterations=args.iterations)
    try:
        out = run_study(
            config,
            args.db,
            executor=executor,
            batch=args.batch,
            progress=not args.quiet,
            recompute_stale=args.recompute_stale,
            wait=args.wait,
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
    cells = f", {out.new_cells} new cells" if out.new_cells else ""
    stale = f", {out.stale} stale recomputed" if out.stale else ""
    tracked = f", {out.tracked} flights tracked" if out.tracked else ""
    print(
        f"study {config.name!r}: {out.ran} runs done, {out.skipped} already stored, "
        f"{out.failed} failed{stale}{cells}{tracked}, {out.wall_time_s:.1f} s -> {args.db}"
    )
    if out.ran and out.failed == out.ran:
        print(f"swarmpath study: error: every run failed (see {args.db})", file=sys.stderr)
        return 1
    return 0


def _study_description(name: str) -> str:
    """The ``description`` of the shipped study ``name``, read from its TOML only (a
    listing must not fail because one study does not validate here)."""
    import tomllib
    from importlib.resources import files

    try:
        data = tomllib.loads(files("analysis").joinpath("studies", f"{name}.toml").read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        return f"(unreadable: {exc})"
    description = data.get("description", "")
    return description if isinstance(description, str) else ""


def _plural(n: int, word: str) -> str:
    return f"{n} {word}" if n == 1 else f"{n} {word}s"


def _settings(pairs: Any) -> str:
    """``key = value`` pairs as a study file writes them."""
    from ._solvers import toml_value

    return ", ".join(f"{k} = {toml_value(v)}" for k, v in pairs)


def _show_study(name: str) -> int:
    """One study's contents: what it runs, how often, with which budget and stages."""
    import json

    from ..harness import load_study

    cfg = load_study(name)  # an unknown name or a broken file is one line (InputError)
    print(f"{cfg.name} ({cfg.source})")
    for line in wrap([("", cfg.description)], indent=2):
        print(line)
    budget = (
        f"{cfg.max_nfev} evaluations per run for every solver"
        if cfg.max_nfev is not None
        else "each solver's own iterations"
    )
    cells = len(cfg.problems) * len(cfg.solvers)
    print(
        f"seed {cfg.seed}; {_plural(cfg.runs, 'run')} per (problem, solver) cell; budget: {budget}"
    )
    print(f"{_plural(cells, 'cell')}, {_plural(cells * cfg.runs, 'run')}")
    print(f"problems ({len(cfg.problems)}):")
    rows = []
    for p in cfg.problems:
        # a digest fingerprints a file's content: not a setting a reader looks for
        ident = {k: v for k, v in p.identity().items() if k not in ("kind", "digest")}
        rows.append((f"  {p.name}", f"{p.kind}: {_settings(ident.items())}"))
    width = max(len(r[0]) for r in rows) + 2
    for line in wrap(rows, indent=width):
        print(line)
    print(f"solvers ({len(cfg.solvers)}; the parameters not set keep their defaults):")
    rows = []
    for s in cfg.solvers:
        label = s.label if s.label == s.name else f"{s.label} ({s.name})"
        rows.append((f"  {label}", _settings(s.params) or "defaults"))
    width = max(len(r[0]) for r in rows) + 2
    for line in wrap(rows, indent=width):
        print(line)
    t = cfg.tracking
    if t is None:
        print("tracking: none")
    else:
        spawn = "the model's" if t.spawn_radius is None else f"{t.spawn_radius:g}"
        text = (
            f"the paths of {', '.join(t.solvers)}, {_plural(t.runs, 'run')} per problem, "
            f"{_plural(t.spawn_seeds, 'spawn layout')} each; {_plural(t.robots, 'robot')}, "
            f"speed {t.speed:g}, robot radius {t.robot_radius:g}, spawn radius {spawn}"
        )
        for line in wrap([("tracking: ", text)], indent=10):
            print(line)
    claims = json.loads(cfg.claims) if cfg.claims else []
    ids = ", ".join(str(c.get("id", "?")) for c in claims)
    print(f"claims: {len(claims)}" + (f" ({ids})" if claims else ""))
    return 0


def _cmd_studies(args: argparse.Namespace) -> int:
    from ..harness import list_studies

    if args.name is not None:
        return _show_study(args.name)
    names = list_studies()
    width = max((len(n) for n in names), default=0) + 2
    for line in wrap(((n, _study_description(n)) for n in names), indent=width):
        print(line)
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from ..harness import WorkerLost, executor_for
    from ..report import build_report

    argv = ["swarmpath", "report", "--out", str(args.out)] + (["--quick"] if args.quick else [])
    argv += ["--amend-claims"] if args.amend_claims else []
    try:
        outcome = build_report(
            args.out,
            quick=args.quick,
            executor=executor_for(args.workers, args.scheduler, args.executor),
            progress=not args.quiet,
            command=" ".join(argv),
            amend_claims=args.amend_claims,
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


def _add_workers(p: argparse.ArgumentParser) -> None:
    ex = p.add_mutually_exclusive_group()
    ex.add_argument(
        "--workers",
        type=_workers,
        default=None,
        metavar="N",
        help="local worker processes (default: the number of cores; 1 = serial)",
    )
    ex.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="Dask distributed scheduler address, tcp://HOST:PORT",
    )
    p.add_argument(
        "--executor",
        default=None,
        metavar="NAME",
        help="where the tasks run, by name: processes (the default; --workers N), serial, "
        "dask (the default with --scheduler), one an installed package publishes, or "
        "package.module:Name (a class with map(tasks, run))",
    )


def add_commands(sub: Any) -> None:
    """Add ``report``, ``study`` and ``studies`` to ``sub``."""
    for add in (_add_report, _add_study, _add_studies):
        add(sub)


def _add_report(sub: Any) -> None:
    p = sub.add_parser(
        "report",
        help="reproduce the paper's experiments and write a report (the main job)",
        description="Run the shipped paper studies (resuming what is stored in DIR) and write "
        "DIR/README.md with figures, tables and a verdict on each of the paper's claims. "
        "'swarmpath report bbob --db STORE --out DIR' instead writes a COCO-style report of "
        "the stores (no study is run).",
    )
    p.add_argument(
        "--out", type=output_dir, default=Path("reports/paper"), metavar="DIR", help="report folder"
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help="few runs and iterations, no BBOB section (a smoke test: about 70 CPU-seconds)",
    )
    p.add_argument(
        "--amend-claims",
        action="store_true",
        help="judge claims changed after their study had results (each such verdict names "
        "the amendment; without it such a study is refused)",
    )
    _add_workers(p)
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(run=_cmd_report, prog=p.prog)
    add_suite(p)  # swarmpath report bbob --db ... --out DIR


def _add_study(sub: Any) -> None:
    p = sub.add_parser(
        "study",
        help="run a study (many seeds x solvers x problems) into a resumable SQLite store",
        description="Run every run of a study not yet in the store. Killed or interrupted, "
        "it keeps the finished runs; the same command resumes.",
    )
    p.add_argument("study", help="a study file (TOML) or a shipped study name (see 'studies')")
    p.add_argument(
        "--db", required=True, type=_db_path, metavar="FILE", help="the study's SQLite store"
    )
    _add_workers(p)
    p.add_argument(
        "--batch",
        type=positive_int,
        default=None,
        metavar="N",
        help="runs per task (default: automatic)",
    )
    p.add_argument(
        "--runs", type=positive_int, default=None, metavar="N", help="override the study's runs"
    )
    p.add_argument(
        "--iterations",
        type=positive_int,
        default=None,
        metavar="N",
        help="override every solver's iterations",
    )
    p.add_argument(
        "--recompute-stale",
        action="store_true",
        help="recompute stored runs computed by other code (see 'table': stale rows)",
    )
    p.add_argument(
        "--wait",
        action="store_true",
        help="if another study is writing to the store, wait for it (default: refuse)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=_cmd_study, prog=p.prog)


def _add_studies(sub: Any) -> None:
    p = sub.add_parser(
        "studies",
        help="list the shipped studies, or show one study's contents",
        description="Without NAME: the studies shipped with swarmpath, by the name 'study' "
        "accepts, with their descriptions. With NAME (a shipped name or a study file): its "
        "problems, solvers with the parameters it sets, runs, seed, budget, tracking stage and "
        "claims.",
    )
    p.add_argument(
        "name", nargs="?", default=None, metavar="NAME", help="a shipped study or a study file"
    )
    p.set_defaults(run=_cmd_studies, prog=p.prog)
