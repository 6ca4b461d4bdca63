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
import json
import logging
import math
import os
import sys
import time
import traceback
import zlib
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from planners import InputError
from planners.validation import json_scalar

from ._store import Store
from ._studyfile import ProblemSpec, SolverSpec, StudyConfig

__all__ = ["run_seed", "Task", "plan_tasks", "execute_task", "run_study", "StudyOutcome"]
__all__ += ["WorkerLost"]

log = logging.getLogger(__name__)

_PATH_METRICS = ("length", "clearance", "feasible", "optimality_gap")


def run_seed(master: int, problem: str, run: int) -> int:
    """The seed of run ``run`` of ``problem`` in a study with master seed ``master``."""
    seq = np.random.SeedSequence(master, spawn_key=(zlib.crc32(problem.encode()), run))
    return int(seq.generate_state(1, np.uint64)[0] >> np.uint64(1))


@dataclass(frozen=True)
class Task:
    """A batch of runs of one solver on one problem (picklable, for any executor)."""

    problem: ProblemSpec
    problem_name: str
    solver: SolverSpec
    runs: tuple[int, ...]
    seeds: tuple[int, ...]


def plan_tasks(
    config: StudyConfig, done: set[tuple[str, str, int]] = frozenset(), batch: int | None = None
) -> list[Task]:
    """The tasks that produce every run not yet in ``done``, ``batch`` runs each."""
    tasks = []
    size = batch or config.runs
    for spec, pname in zip(config.problems, config.problem_names, strict=True):
        seeds = [run_seed(config.seed, pname, r) for r in range(config.runs)]
        for solver in config.solvers:
            todo = [r for r in range(config.runs) if (pname, solver.label, r) not in done]
            for k in range(0, len(todo), size):
                chunk = tuple(todo[k : k + size])
                tasks.append(Task(spec, pname, solver, chunk, tuple(seeds[r] for r in chunk)))
    return tasks


@functools.lru_cache(maxsize=32)
def _problem(spec: ProblemSpec) -> Any:
    # A worker rebuilds each problem once (a scenario's exact optimum is not free).
    return spec.build()


@functools.lru_cache(maxsize=32)
def _solver(spec: SolverSpec) -> Any:
    return spec.build()


def execute_task(task: Task) -> list[dict[str, Any]]:
    """Run a task and return one record per run (a row plus its history arrays).

    A solver that raises does not stop the study: its runs are recorded with
    ``status = "failed: ..."``.
    """
    problem, solver = _problem(task.problem), _solver(task.solver)
    try:
        if hasattr(solver, "solve_many"):
            results = solver.solve_many(problem, list(task.seeds))
        else:
            results = [solver.solve(problem, rng=s) for s in task.seeds]
    except Exception as exc:  # recorded, not raised: one bad solver must not sink a study
        log.debug("task failed:\n%s", traceback.format_exc())
        status = f"failed: {type(exc).__name__}: {exc}"
        return [
            {
                "problem": task.problem_name,
                "solver": task.solver.label,
                "run": r,
                "seed": s,
                "status": status[:500],
            }
            for r, s in zip(task.runs, task.seeds, strict=True)
        ]
    metrics = getattr(problem, "metrics", None)
    f_opt = getattr(problem, "f_opt", None)
    n = getattr(solver, "particles", None)
    records = []
    for r, s, res in zip(task.runs, task.seeds, results, strict=True):
        row = res.to_row()
        extra = {k: v for k, v in row.items() if k not in _ROW_KEYS}
        rec = {
            "problem": task.problem_name,
            "solver": task.solver.label,
            "run": r,
            "seed": s,
            "fun": row["fun"],
            "nfev": row["nfev"],
            "nit": row["nit"],
            "wall_time_s": row["wall_time_s"],
            "status": "ok",
            "message": row["message"],
            "success": int(bool(row["success"])),
            "f_opt": f_opt,
        }
        if metrics is not None:
            m = metrics(res.x)
            rec.update({k: m.get(k) for k in _PATH_METRICS})
            rec["feasible"] = int(bool(rec["feasible"]))
        for k in _PATH_METRICS:  # a solver's own figures (refined paths) take precedence
            if k in extra:
                rec[k] = extra.pop(k)
        if metrics is None:  # not a path problem: no path figures, whatever a solver said
            rec.update(dict.fromkeys(_PATH_METRICS))
        elif rec.get("feasible") is not None:
            rec["feasible"] = int(bool(rec["feasible"]))
        rec["extra"] = _json_extra(extra)
        rec["x"] = json.dumps(np.asarray(res.x, dtype=float).tolist())
        hist = np.asarray(res.history, dtype=float)
        rec["history_best"] = hist
        rec["history_nfev"] = (
            n * (np.arange(hist.size) + 1) if n else np.linspace(0, res.nfev, hist.size)
        ).astype(np.int64)
        records.append(rec)
    return records


_ROW_KEYS = {"problem", "solver", "seed", "fun", "nfev", "nit", "wall_time_s", "success"}
_ROW_KEYS |= {"message"}


def _json_extra(extra: dict[str, Any]) -> str | None:
    if not extra:
        return None
    return json.dumps({k: json_scalar(v) for k, v in extra.items()}, sort_keys=True)


@dataclass(frozen=True)
class StudyOutcome:
    """What a call of :func:`run_study` did."""

    total: int
    skipped: int
    ran: int
    failed: int
    wall_time_s: float
    config_hash: str


def _version() -> str:
    try:
        return metadata.version("swarmpath")
    except metadata.PackageNotFoundError:  # pragma: no cover - running from a checkout
        return "0+unknown"


def default_batch(total_runs: int, runs: int, workers: int) -> int:
    """Runs per task: large for vectorised speed, small enough to feed every worker."""
    return max(1, min(runs, 30, math.ceil(total_runs / (4 * max(1, workers)))))


def run_study(
    config: StudyConfig,
    db: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    batch: int | None = None,
    progress: bool = True,
    on_task: Callable[[int], None] | None = None,
) -> StudyOutcome:
    """Run every run of ``config`` not yet in the store ``db``.

    Parameters
    ----------
    config : StudyConfig
        From :func:`load_study`.
    db : path-like
        The SQLite store (created if absent; refused if it holds another configuration).
    workers : int, optional
        Local processes (default: the number of cores); 1 runs serially in this process.
    scheduler : str, optional
        Address of a Dask ``distributed`` scheduler (``tcp://host:8786``); overrides
        ``workers``. Workers need swarmpath installed.
    batch : int, optional
        Runs per task (default :func:`default_batch`).
    progress : bool
        Show a tqdm progress bar on stderr.
    on_task : callable, optional
        Called with the number of runs stored after each task (tests use it).
    """
    t0 = time.perf_counter()
    if workers is None:
        workers = os.cpu_count() or 1
    if workers < 1:
        raise InputError(f"--workers must be >= 1, got {workers}")
    with Store(db) as store:
        store.bind(config.canonical(), config.hash, _version())
        done = store.done()
        total = config.runs * len(config.problems) * len(config.solvers)
        size = batch or default_batch(total, config.runs, 1 if scheduler else workers)
        tasks = plan_tasks(config, done, size)
        todo = sum(len(t.runs) for t in tasks)
        skipped = total - todo
        failed = ran = 0
        from tqdm import tqdm

        bar = tqdm(
            total=total,
            initial=skipped,
            unit="run",
            desc=config.name,
            disable=not progress,
            file=sys.stderr,
            dynamic_ncols=True,
        )
        try:
            for records in _execute(tasks, workers, scheduler):
                store.write(records)
                ran += len(records)
                failed += sum(rec["status"] != "ok" for rec in records)
                bar.update(len(records))
                if on_task is not None:
                    on_task(len(records))
        finally:
            bar.close()
    return StudyOutcome(total, skipped, ran, failed, time.perf_counter() - t0, config.hash)


def _execute(tasks: list[Task], workers: int, scheduler: str | None) -> Iterator[list[dict]]:
    """Yield each task's records as it finishes, on the chosen executor."""
    if not tasks:
        return
    if scheduler is not None:
        yield from _execute_dask(tasks, scheduler)
    elif workers == 1 or len(tasks) == 1:
        for task in tasks:
            yield execute_task(task)
    else:
        yield from _execute_processes(tasks, workers)


def _execute_processes(tasks: list[Task], workers: int) -> Iterator[list[dict]]:
    import multiprocessing

    # spawn: no fork of a process holding threads (tqdm) or an open SQLite file.
    ctx = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(
        max_workers=min(workers, len(tasks)),
        mp_context=ctx,
        initializer=_watch_parent,
        initargs=(os.getpid(),),
    )
    try:
        pending = {pool.submit(execute_task, t) for t in tasks}
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in finished:
                try:
                    yield fut.result()
                except BrokenProcessPool:
                    raise WorkerLost("a worker process died") from None
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _watch_parent(parent: int) -> None:
    """Worker initializer: exit when the driver dies (even by SIGKILL), not linger orphaned."""
    import threading

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="swarmpath-parent-watch").start()


class WorkerLost(RuntimeError):
    """A worker process died; the runs finished before are stored."""


def _execute_dask(tasks: list[Task], scheduler: str) -> Iterator[list[dict]]:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise InputError(
            "--scheduler needs Dask distributed: pip install 'swarmpath[dask]'"
        ) from None
    try:
        client = Client(scheduler, timeout="10s")
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        reason = " ".join(str(exc).split()) or type(exc).__name__
        raise InputError(f"--scheduler {scheduler}: cannot connect ({reason})") from None
    try:
        futures = client.map(execute_task, tasks, pure=False)
        for fut in as_completed(futures):
            yield fut.result()
    finally:
        client.close()
