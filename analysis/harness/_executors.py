"""Where a study's tasks run: in this process (:class:`Serial`), in a local process pool
(:class:`Processes`), or on Dask (:class:`Dask`); registered as ``serial``, ``processes``
and ``dask`` (``_executor_registry``), which :func:`executor_for` looks up.

Every executor yields each task's records as the task finishes; the driver stores them.
What happens when things go wrong:

- Ctrl-C (``KeyboardInterrupt`` in the driver): pool workers ignore SIGINT (a Ctrl-C at a
  terminal reaches the whole process group; the driver alone decides), and the driver
  terminates them at once, without waiting for the tasks that run; Dask futures are
  cancelled. The tasks in flight are lost, the stored ones kept.
- The driver killed (SIGKILL, no chance to clean up): on Linux the kernel kills every
  pool worker with it (``PR_SET_PDEATHSIG``), and multiprocessing's resource tracker
  leaves when the last of them is gone (its pipe closes); elsewhere a thread in each
  worker watches for a new parent.
- A worker process dies, the Dask scheduler goes away, or a Dask cluster has had no
  worker for :data:`NO_WORKER_TIMEOUT_S` seconds: :class:`WorkerLost`, one line.
- A Dask address that does not answer within :data:`CONNECT_TIMEOUT_S` seconds (nothing
  listening, or something that is not a scheduler): :class:`InputError`, one line.

A ``module:Name`` solver found outside the installed packages (a study's ``solver_path``,
``--solver-path``) is shipped to the Dask workers before the first task
(``Client.upload_file``: the module's ``.py`` file, or its top-level package's ``.py``
files as a zip); an installed one is not shipped, the workers must find it. Either way a
module the workers cannot import is refused before any task, with one line saying how to
install it there.
"""

from __future__ import annotations

import contextlib
import importlib.util
import logging
import os
import sysconfig
import tempfile
import threading
import time
import zipfile
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, CancelledError, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

from planners.validation import InputError, shown

from ._executor_registry import Executor, ExecutorOptions, make_executor, register_executor
from ._task_failures import cancelled, describe, failure, killed_worker
from ._workers import pool_initializer, sigint_held, terminate

__all__ = ["WorkerLost", "Executor", "Serial", "Processes", "Dask", "executor_for"]
__all__ += ["MAX_WORKERS", "CONNECT_TIMEOUT_S", "NO_WORKER_TIMEOUT_S"]

log = logging.getLogger(__name__)

#: Most local worker processes (more than the cores only adds memory and start-up time; a
#: pool starts its processes at once). The command line's ``--workers`` has the same limit.
MAX_WORKERS = 256
#: Seconds a Dask scheduler has to answer the first connection.
CONNECT_TIMEOUT_S = 10.0
#: Seconds a Dask study waits with no worker in the cluster before it stops.
NO_WORKER_TIMEOUT_S = 60.0
#: Seconds between two looks at a Dask cluster while waiting for results.
POLL_S = 1.0


class WorkerLost(RuntimeError):
    """A worker process died or the Dask cluster failed; the runs finished before are stored."""


@dataclass(frozen=True)
class Serial:
    """Every task in this process, one after the other."""

    slots: int = 1

    def map(self, tasks: Sequence[Any], run: Callable[[Any], list[dict]]) -> Iterator[list[dict]]:
        for task in tasks:
            yield run(task)


@dataclass(frozen=True)
class Processes:
    """A pool of ``workers`` local processes (spawned; they ignore SIGINT and exit with
    the driver). A single task runs in this process."""

    workers: int

    def __post_init__(self) -> None:
        if not 1 <= self.workers <= MAX_WORKERS:
            raise InputError(f"--workers must be between 1 and {MAX_WORKERS}, got {self.workers}")

    @property
    def slots(self) -> int:
        return self.workers

    def map(self, tasks: Sequence[Any], run: Callable[[Any], list[dict]]) -> Iterator[list[dict]]:
        if self.workers == 1 or len(tasks) <= 1:
            yield from Serial().map(tasks, run)
        else:
            yield from _execute_processes(tasks, run, self.workers)


@dataclass(frozen=True)
class Dask:
    """The workers of a Dask ``distributed`` scheduler at ``scheduler`` (they need swarmpath
    installed; a ``package.module:Name`` solver from a solver path is shipped to them)."""

    scheduler: str
    slots: int = 1  # the cluster's size is not known up front: batches stay large

    def map(self, tasks: Sequence[Any], run: Callable[[Any], list[dict]]) -> Iterator[list[dict]]:
        if tasks:
            yield from _execute_dask(tasks, run, self.scheduler)


def executor_for(
    workers: int | None = None, scheduler: str | None = None, name: str | None = None
) -> Executor:
    """The executor the command-line options ``--executor`` / ``--workers`` /
    ``--scheduler`` ask for, looked up by name: ``name`` if given, else ``dask`` when a
    scheduler is given, else ``processes`` (default: one per core; 1 is serial)."""
    if name is None and scheduler is not None:
        name, workers = "dask", None  # as ever: a scheduler given wins over --workers
    return make_executor(name or "processes", workers=workers, scheduler=scheduler)


def _processes(options: ExecutorOptions) -> Executor:
    n = (os.cpu_count() or 1) if options.workers is None else options.workers
    return Serial() if n == 1 else Processes(n)


def _dask(options: ExecutorOptions) -> Executor:
    if options.scheduler is None:
        raise InputError("--executor dask needs --scheduler ADDRESS (tcp://HOST:PORT)")
    return Dask(options.scheduler)


register_executor("serial", lambda options: Serial(), description="every task in this process")
register_executor(
    "processes", _processes, takes=("workers",), description="local processes (--workers N)"
)
register_executor(
    "dask", _dask, takes=("scheduler",), description="a Dask cluster (--scheduler ADDRESS)"
)


# ----------------------------------------------------------------------------- processes
def _execute_processes(tasks: Sequence[Any], run: Callable, workers: int) -> Iterator[list[dict]]:
    import multiprocessing

    # spawn: no fork of a process holding threads (tqdm) or an open SQLite file.
    ctx = multiprocessing.get_context("spawn")
    initializer, initargs = pool_initializer()
    pool = ProcessPoolExecutor(
        max_workers=min(workers, len(tasks)),
        mp_context=ctx,
        initializer=initializer,
        initargs=initargs,
    )
    done = False
    try:
        with sigint_held():  # the workers spawned here start with SIGINT blocked
            pending = {pool.submit(run, t) for t in tasks}
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for fut in finished:
                yield _pool_result(fut)
        done = True
    finally:
        if done:
            pool.shutdown(wait=True)
        else:  # interrupted, failed or closed early: stop the workers now, not after their tasks
            terminate(pool)


def _pool_result(fut: Any) -> list[dict]:
    """A finished task's records; a dead worker or a task that could not run is one line."""
    try:
        return fut.result()
    except BrokenProcessPool:
        raise WorkerLost("a worker process died") from None
    except Exception as exc:  # the task never ran (pickling, import): run() catches the rest
        log.debug("task failed in a worker process", exc_info=True)
        raise WorkerLost(f"a task failed in a worker process ({failure(exc)})") from None


# ----------------------------------------------------------------------------- Dask
def _execute_dask(tasks: Sequence[Any], run: Callable, scheduler: str) -> Iterator[list[dict]]:
    with _quiet_dask():
        client = _connect(scheduler)
        futures: list[Any] = []
        try:
            _ship_local_solvers(client, tasks)
            futures = client.map(run, list(tasks), pure=False)
            yield from _dask_results(client, futures, scheduler)
        finally:
            try:
                if futures:
                    client.cancel(futures)
            except Exception:  # the scheduler may be gone; closing is enough
                pass
            client.close(timeout=5)


@contextlib.contextmanager
def _quiet_dask() -> Iterator[None]:
    """Dask's own log records (a lost scheduler logs tracebacks) only at debug level: what
    went wrong is reported as one line (:class:`WorkerLost`)."""
    if log.isEnabledFor(logging.DEBUG):
        yield
        return
    try:
        import distributed  # noqa: F401 - its loggers exist once it is imported
    except ImportError:  # reported by _connect
        yield
        return

    names = [n for n in logging.root.manager.loggerDict if n.split(".")[0] == "distributed"]
    loggers = [logging.getLogger(n) for n in ["distributed", *names]]
    levels = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        for lg, level in zip(loggers, levels, strict=True):
            lg.setLevel(level)


def _installed_dirs() -> set[Path]:
    """Where installed packages and the standard library live (not shipped to workers)."""
    return {Path(sysconfig.get_path(k)).resolve() for k in ("purelib", "platlib", "stdlib")}


@runtime_checkable
class _SolverTask(Protocol):
    """A task that carries its solver's spec, whose ``name`` may be ``module:Name``."""

    solver: Any


def _solver_modules(tasks: Sequence[Any]) -> tuple[dict[str, Path], list[str]]:
    """The top-level modules of the ``module:Name`` solvers of ``tasks``: those outside
    the installed packages (name -> file or package directory, to ship), and the
    installed ones (the workers must have them).

    The harness's tasks carry their solver's spec (:class:`_SolverTask`); a task of any
    other shape names no solver module.
    """
    installed = _installed_dirs()
    local: dict[str, Path] = {}
    others: list[str] = []
    for task in tasks:
        name = str(task.solver.name) if isinstance(task, _SolverTask) else ""
        top = name.partition(":")[0].split(".")[0]
        if ":" not in name or top in local or top in others:
            continue  # a registered solver (part of swarmpath), or seen
        spec = importlib.util.find_spec(top)
        if spec is None or not spec.origin or not spec.has_location:
            continue
        origin = Path(spec.origin).resolve()
        if any(origin.is_relative_to(d) for d in installed):
            others.append(top)
        else:
            local[top] = origin.parent if spec.submodule_search_locations else origin
    return local, others


def _ship_local_solvers(client: Any, tasks: Sequence[Any]) -> None:
    """Upload each local solver module to the cluster (workers that join later get it
    too) and check that the workers find the installed ones; else one line saying how to
    install the module there."""
    local, installed = _solver_modules(tasks)
    how = "install it on every worker (pip install it, or put its directory on the workers' "
    how += "PYTHONPATH)"
    for top, where in local.items():
        with tempfile.TemporaryDirectory(prefix="swarmpath-ship-") as tmp:
            upload = where
            if where.is_dir():  # a package: its .py files, zipped under its own name
                upload = Path(tmp) / f"{top}.zip"
                with zipfile.ZipFile(upload, "w") as zf:
                    for f in sorted(where.rglob("*.py")):
                        zf.write(f, Path(top) / f.relative_to(where))
            try:
                client.upload_file(str(upload), load=True)
            except Exception as exc:  # the upload, or the import on a worker
                raise InputError(
                    f"solver module {top!r} ({where}): cannot ship it to the Dask workers "
                    f"({failure(exc)}); {how}"
                ) from None
    for top in installed:
        found = client.run(_importable, top)
        lacking = sorted(w for w, ok in found.items() if not ok)
        if lacking:
            raise InputError(
                f"solver module {top!r} is installed here but not on the Dask worker(s) "
                f"{', '.join(lacking[:3])}{' ...' if len(lacking) > 3 else ''}; {how}"
            )


def _importable(name: str) -> bool:
    """On a worker: whether the module ``name`` can be found."""
    return importlib.util.find_spec(name) is not None


def _connect(scheduler: str) -> Any:
    """A Dask client of ``scheduler``, or one line saying why not (within the timeout)."""
    try:
        from distributed import Client
    except ImportError:
        raise InputError(
            "--scheduler needs Dask distributed: pip install 'swarmpath[dask]'"
        ) from None
    where = f"--scheduler {shown(scheduler)}"
    reason = _probe(scheduler, CONNECT_TIMEOUT_S)
    if reason is not None:
        raise InputError(f"{where}: cannot connect ({reason})")
    try:
        return Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S}s")
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise InputError(f"{where}: cannot connect ({describe(exc)})") from None


def _probe(address: str, seconds: float) -> str | None:
    """Why a Dask handshake with ``address`` fails within ``seconds``, or None.

    The client's own timeout does not cover a listener that accepts and stays silent;
    this handshake runs on its own event loop in a thread and is given up on time.
    """
    import asyncio

    from distributed.comm import connect

    outcome: dict[str, BaseException | None] = {}

    async def handshake() -> None:
        comm = await asyncio.wait_for(connect(address, timeout=seconds), seconds)
        await comm.close()

    def attempt() -> None:
        try:
            asyncio.run(handshake())
            outcome["error"] = None
        except BaseException as exc:  # reported as the reason
            outcome["error"] = exc

    thread = threading.Thread(target=attempt, daemon=True, name="swarmpath-dask-probe")
    thread.start()
    thread.join(seconds + 2.0)
    if "error" not in outcome:
        return f"no answer within {seconds:g} s"
    exc = outcome["error"]
    if exc is None:
        return None
    if isinstance(exc, TimeoutError | asyncio.TimeoutError):
        return f"no answer within {seconds:g} s"
    return describe(exc)


def _dask_results(client: Any, futures: list[Any], scheduler: str) -> Iterator[list[dict]]:
    """Each future's result as it finishes; :class:`WorkerLost` when the cluster fails."""
    from distributed import wait as dask_wait

    pending = set(futures)
    idle_since: float | None = None
    while pending:
        try:
            done, pending = _dask_wait(dask_wait, pending)
        except (OSError, CancelledError) as exc:
            raise WorkerLost(f"the Dask scheduler {scheduler} failed ({cancelled(exc)})") from None
        for fut in done:
            yield _dask_result(fut, scheduler)
        if done or not pending:
            idle_since = None
            continue
        if _n_workers(client, scheduler) > 0:
            idle_since = None
        elif idle_since is None:
            idle_since = time.monotonic()
        elif time.monotonic() - idle_since > NO_WORKER_TIMEOUT_S:
            raise WorkerLost(
                f"the Dask cluster at {scheduler} has had no worker for {NO_WORKER_TIMEOUT_S:g} s"
            )


def _dask_wait(dask_wait: Callable, pending: set) -> tuple[set, set]:
    """The futures that finished within :data:`POLL_S` seconds, and the others."""
    try:
        done, rest = dask_wait(list(pending), timeout=POLL_S, return_when="FIRST_COMPLETED")
    except TimeoutError:
        return set(), pending
    return set(done), set(rest)


def _dask_result(fut: Any, scheduler: str) -> list[dict]:
    """A finished future's records; a cancelled or lost task is :class:`WorkerLost`."""
    try:
        return fut.result()
    except CancelledError as exc:
        reason = cancelled(exc)
        raise WorkerLost(f"the Dask scheduler {scheduler} cancelled a task ({reason})") from None
    except OSError as exc:
        raise WorkerLost(f"the Dask scheduler {scheduler} failed ({describe(exc)})") from None
    except Exception as exc:  # a worker died, or the task could not run there
        log.debug("task failed on a Dask worker", exc_info=True)
        if killed_worker(exc):
            raise WorkerLost(f"Dask workers died running a task ({describe(exc)})") from None
        raise WorkerLost(f"a task failed on a Dask worker ({failure(exc)})") from None


def _n_workers(client: Any, scheduler: str) -> int:
    """Workers in the cluster now; :class:`WorkerLost` if the scheduler does not answer."""
    try:
        try:
            info = client.scheduler_info(n_workers=-1)
        except TypeError:  # distributed before 2025: every worker by default
            info = client.scheduler_info()
        return len(info.get("workers", {}))
    except (OSError, TimeoutError, CancelledError) as exc:
        raise WorkerLost(f"the Dask scheduler {scheduler} failed ({describe(exc)})") from None
