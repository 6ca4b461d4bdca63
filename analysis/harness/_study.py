"""Running a study: seeds, tasks, serial / process / Dask execution, resume.

Seeds
-----
Run ``r`` of problem ``p`` gets the seed ``SeedSequence(master, spawn_key=(crc32(p), r))``
(63 bits of its state), the same for every solver: PSO and VPSO run ``r`` start from
the same swarm, and no seed depends on the order of execution, the number of workers
or the executor.

Tasks
-----
A task is one (problem, solver) pair and a batch of runs. A solver with ``solve_many``
runs the whole batch in one vectorised pass (bit-identical to separate runs). The
driver process alone writes the store, one transaction per finished task, so a study
killed at any moment loses at most the tasks in flight, and running it again skips
what is stored.
"""

from __future__ import annotations

import functools
import logging
import math
import sys
import time
import traceback
import zlib
from collections.abc import Callable
from contextlib import closing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from planners import (
    BatchSolver,
    Counted,
    Recorded,
    check_result,
    known_optimum,
    problem_kind,
    recorded_history,
)
from planners.validation import InputError, json_scalar

from ._claims_record import claims_digest
from ._executors import Executor, WorkerLost, executor_for
from ._fingerprint import code_fingerprint, swarmpath_version
from ._store import Store
from ._studyfile import MAX_RUNS, ProblemSpec, SolverSpec, StudyConfig

__all__ = ["run_seed", "Task", "plan_tasks", "execute_task", "run_study", "StudyOutcome"]
__all__ += ["WorkerLost", "code_fingerprint"]

log = logging.getLogger(__name__)


def run_seed(master: int, problem: str, run: int) -> int:
    """The seed of run ``run`` of ``problem`` in a study with master seed ``master``."""
    seq = np.random.SeedSequence(master, spawn_key=(zlib.crc32(problem.encode()), run))
    return int(seq.generate_state(1, np.uint64)[0] >> np.uint64(1))


@dataclass(frozen=True)
class Task:
    """A batch of runs of one solver on one problem (picklable, for any executor).

    The problem travels as its self-contained spec (a scenario's file content included),
    so a worker never re-reads a file that may have changed since the study started.
    """

    problem: ProblemSpec
    solver: SolverSpec
    runs: tuple[int, ...]
    seeds: tuple[int, ...]
    budget: int | None = None

    @property
    def problem_name(self) -> str:
        return self.problem.name


def plan_tasks(
    config: StudyConfig, done: set[tuple[str, str, int]] = frozenset(), batch: int | None = None
) -> list[Task]:
    """The tasks that produce every run not yet in ``done``, ``batch`` runs each."""
    tasks = []
    size = batch or config.runs
    for spec in config.problems:
        todo_any = [
            (s, [r for r in range(config.runs) if (spec.name, s.label, r) not in done])
            for s in config.solvers
        ]
        if not any(t for _, t in todo_any):
            continue
        seeds = [run_seed(config.seed, spec.name, r) for r in range(config.runs)]
        for solver, todo in todo_any:
            for k in range(0, len(todo), size):
                chunk = tuple(todo[k : k + size])
                tasks.append(
                    Task(spec, solver, chunk, tuple(seeds[r] for r in chunk), config.max_nfev)
                )
    return tasks


@functools.lru_cache(maxsize=32)
def _problem(spec: ProblemSpec) -> Any:
    # A worker rebuilds each problem once (a scenario's exact optimum is not free).
    return spec.build()


@functools.lru_cache(maxsize=32)
def _solver(spec: SolverSpec) -> Any:
    return spec.build()


def _failed(task: Task, status: str, runs=None) -> list[dict[str, Any]]:
    pairs = zip(task.runs, task.seeds, strict=True)
    return [
        {
            "problem": task.problem_name,
            "solver": task.solver.label,
            "run": r,
            "seed": s,
            "status": status[:500],
            "budget": task.budget,
        }
        for r, s in pairs
        if runs is None or r in runs
    ]


def execute_task(task: Task) -> list[dict[str, Any]]:
    """Run a task and return one record per run (a row, its metrics and its history).

    A solver that raises, or returns a malformed result (see
    :func:`planners.check_result`: its ``nfev`` must equal the evaluations the problem
    saw, its history must carry ``history_nfev``), does not stop the study: its runs are
    recorded with ``status = "failed: ..."`` and the reason. A solver run by ``solve``
    evaluates through a :class:`planners.Recorded`, whose evaluation-exact history is
    stored when the solver gives none or one that disagrees with it
    (:func:`planners.recorded_history`); a batch (``solve_many``) keeps its own.
    A result whose ``fun`` is not the value of its ``x`` (one evaluation by the harness,
    kept in ``extra["fun_check"]``, not counted in ``nfev``), whose ``x`` is no point of the
    problem, or whose ``fun`` lies below the problem's ``f_opt``, is refused the same way
    (:func:`planners.check_fun`). A run over the study's budget is stored cut at the budget
    (``nfev``, ``fun`` and the history within it; checked before the cut). Each run's
    ``extra`` holds ``cpu_time_s``: the task's process time (:func:`time.process_time`,
    this worker's own) per run, as ``wall_time_s`` is for a batch.
    """
    problem, solver = _problem(task.problem), _solver(task.solver)
    kind = problem_kind(task.problem.kind)
    where = f"solver {task.solver.label!r} on {task.problem_name!r}"
    cpu0 = time.process_time()  # the worker's own CPU time: the runs' cpu_time_s
    try:
        if isinstance(solver, BatchSolver):
            counted = Counted(problem)
            results = solver.solve_many(counted, list(task.seeds))
            seen = [None] * len(results)
            if len(results) != len(task.seeds):
                raise InputError(f"{where}: solve_many returned {len(results)} results")
            total = counted.seen
            claimed = sum(r.nfev - r.polish_nfev for r in results)  # the polish's own
            if total != claimed:
                raise InputError(
                    f"{where}: reports {claimed} evaluations over the batch but the problem "
                    f"evaluated {total}"
                )
        else:
            # One recorder per run: its evaluation-exact history is the run's when the
            # solver gives none or one that disagrees with it.
            recorders = [Recorded(problem) for _ in task.seeds]
            results = [
                recorded_history(solver.solve(rec, rng=s), rec)
                for rec, s in zip(recorders, task.seeds, strict=True)
            ]
            seen = [rec.seen for rec in recorders]
    except InputError as exc:
        return _failed(task, f"failed: {exc}")
    except Exception as exc:  # recorded, not raised: one bad solver must not sink a study
        log.debug("task failed:\n%s", traceback.format_exc())
        return _failed(task, f"failed: {type(exc).__name__}: {exc}")
    cpu = (time.process_time() - cpu0) / max(len(results), 1)  # a batch's share, as wall
    code = code_fingerprint(solver, kind)
    records = []
    for r, s, res, n_seen in zip(task.runs, task.seeds, results, seen, strict=True):
        try:  # and its fun is the value of its x (planners.check_fun: extra["fun_check"])
            res = check_result(res, n_seen, where=where, problem=problem)
        except InputError as exc:
            records += _failed(task, f"failed: {exc}", runs={r})
            continue
        records.append(_record(task, r, s, res, problem, kind, code))
        records[-1]["extra"] = (records[-1]["extra"] or {}) | {"cpu_time_s": cpu}
    return records


def _improvements(best: np.ndarray, nfev: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The points of a best-so-far history where it improved, plus the first and the last:
    the same step function in far fewer rows."""
    if best.size <= 2:
        return best, nfev
    keep = np.empty(best.size, dtype=bool)
    keep[0] = keep[-1] = True
    np.less(best[1:-1], best[:-2], out=keep[1:-1])
    return best[keep], nfev[keep]


def _cut(best: np.ndarray, nfev: np.ndarray, budget: int) -> tuple[np.ndarray, np.ndarray]:
    """A best-so-far history cut at ``budget`` evaluations, ending there."""
    keep = nfev <= budget
    best, nfev = best[keep], nfev[keep]
    if best.size and nfev[-1] < budget:
        best, nfev = np.append(best, best[-1]), np.append(nfev, budget)
    return best, nfev


def _record(task: Task, r: int, s: int, res: Any, problem: Any, kind: Any, code: str) -> dict:
    """The stored record of one finished run."""
    row = res.to_row()
    extra = {k: v for k, v in row.items() if k not in _ROW_KEYS}
    hist, axis = res.history, res.history_nfev
    fun, message, nfev = row["fun"], row["message"], row["nfev"]
    if res.last_fun is not None:
        extra["last_fun"] = res.last_fun  # the IOH export's last row
    if task.budget is not None and max(nfev, axis[-1]) > task.budget:
        # A solver that overshot its budget: what is stored is the run cut at the budget.
        hist, axis, nfev = *_cut(hist, axis, task.budget), task.budget
        fun = float(hist[-1]) if hist.size else float("nan")
        extra.pop("last_fun", None)  # the value of evaluation `budget` is not known
        message += f"; over the budget of {task.budget}: fun is the best within it"
    hist, axis = _improvements(hist, axis)
    f_opt = known_optimum(problem)
    initial = res.initial_swarm if r == 0 and res.initial_swarm is not None else None
    return {
        "problem": task.problem_name,
        "solver": task.solver.label,
        "run": r,
        "seed": s,
        "status": "ok",
        "fun": fun,
        "f_opt": f_opt,
        "nfev": nfev,
        "nit": row["nit"],
        "budget": task.budget,
        "wall_time_s": row["wall_time_s"],
        "success": int(bool(row["success"])),
        "message": message,
        "x": np.asarray(res.x, dtype=float),
        "extra": {k: json_scalar(v) for k, v in extra.items()} | kind.kept(problem, res) or None,
        "initial": initial,
        "code": code,
        "metrics": kind.measure(problem, res),
        "history_best": hist,
        "history_nfev": axis,
    }


_ROW_KEYS = {"problem", "solver", "seed", "fun", "nfev", "nit", "wall_time_s", "success"}
_ROW_KEYS |= {"message"}


@dataclass(frozen=True)
class StudyOutcome:
    """What a call of :func:`run_study` did."""

    total: int
    skipped: int
    ran: int
    failed: int
    wall_time_s: float
    new_cells: int = 0
    stale: int = 0
    tracked: int = 0


def default_batch(total_runs: int, runs: int, workers: int) -> int:
    """Runs per task: large for vectorised speed, small enough to feed every worker."""
    return max(1, min(runs, 30, math.ceil(total_runs / (4 * max(1, workers)))))


def current_codes(config: StudyConfig) -> dict[tuple[str, str], str]:
    """The code fingerprint each cell of ``config`` would be computed with today."""
    codes = {}
    for spec in config.problems:
        kind = problem_kind(spec.kind)
        for s in config.solvers:
            codes[(spec.name, s.label)] = code_fingerprint(_solver(s), kind)
    return codes


def run_study(
    config: StudyConfig,
    db: str | Path,
    *,
    executor: Executor | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    batch: int | None = None,
    progress: bool = True,
    recompute_stale: bool = False,
    wait: bool = False,
    on_task: Callable[[int], None] | None = None,
) -> StudyOutcome:
    """Run every run of ``config`` not yet in the store ``db``, then the tracking stage.

    Parameters
    ----------
    config : StudyConfig
        From :func:`load_study`.
    db : path-like
        The SQLite store: created if absent, grown by the new cells and runs if present
        (a cell whose configuration changed is refused).
    executor : Executor, optional
        Where the tasks run (:class:`Serial`, :class:`Processes`, :class:`Dask`, or any
        object with ``slots`` and ``map``); default :func:`executor_for` of ``workers``
        and ``scheduler``.
    workers, scheduler : optional
        Shorthand for ``executor_for(workers, scheduler)``: local processes (default: one
        per core; 1 runs serially), or the address of a Dask ``distributed`` scheduler
        (``tcp://host:8786``), whose workers need swarmpath installed.
    batch : int, optional
        Runs per task (default :func:`default_batch`).
    progress : bool
        Show a tqdm progress bar on stderr.
    recompute_stale : bool
        Recompute stored runs whose code fingerprint differs from today's.
    wait : bool
        Wait for another study holding the store instead of refusing at once.
    on_task : callable, optional
        Called with the number of runs stored after each task (tests use it).

    Raises
    ------
    InputError
        Bad input (a store that is not one, a changed cell, a Dask address that does not
        answer), one line.
    WorkerLost
        A worker process died or the Dask cluster failed; the finished runs are stored.
    KeyboardInterrupt
        Ctrl-C: the workers are stopped at once; the finished runs are stored, the runs
        in flight are not (running the study again computes them).
    """
    t0 = time.perf_counter()
    if executor is None:
        executor = executor_for(workers, scheduler)
    if not 1 <= config.runs <= MAX_RUNS:  # an override (--runs) is not checked by the file
        raise InputError(f"runs: must be between 1 and {MAX_RUNS}, got {config.runs}")
    cells = config.cells()
    kinds = {p.name: problem_kind(p.kind) for p in config.problems}
    with Store(db, wait=wait) as store:
        new_cells = store.bind(config.name, cells, kinds, swarmpath_version())
        store.record_claims(config.name, claims_digest(config.claims))
        codes = current_codes(config)
        done_any = store.done()
        done = store.done(stale_codes=codes) if recompute_stale else done_any
        stale = len(done_any - done)
        total = config.runs * len(config.problems) * len(config.solvers)
        size = batch or default_batch(total, config.runs, executor.slots)
        tasks = plan_tasks(config, done, size)
        todo = sum(len(t.runs) for t in tasks)
        store.expect_runs(todo)  # a read-only store: refused before anything runs
        skipped = total - todo
        ran, failed = _drive(store, executor.map(tasks, execute_task), total, skipped,
                             config.name, progress, on_task)  # fmt: skip
        tracked = 0
        if config.tracking is not None:
            from ._stages import run_tracking_stage

            tracked = run_tracking_stage(config, store)
    return StudyOutcome(
        total, skipped, ran, failed, time.perf_counter() - t0, new_cells, stale, tracked
    )


def _drive(store, results, total, skipped, name, progress, on_task):
    """Store each task's records as ``results`` yields them, show progress; returns
    ``(runs stored, runs failed)``."""
    from tqdm import tqdm

    failed = ran = 0
    bar = tqdm(
        total=total,
        initial=skipped,
        unit="run",
        desc=name,
        disable=not progress,
        file=sys.stderr,
        dynamic_ncols=True,
    )
    # closing: an interrupt between two tasks stops the workers now, not at exit.
    try:
        with closing(results):
            for records in results:
                store.write(records)
                ran += len(records)
                failed += sum(rec["status"] != "ok" for rec in records)
                bar.update(len(records))
                if on_task is not None:
                    on_task(len(records))
    finally:
        bar.close()
    return ran, failed
