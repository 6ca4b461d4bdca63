"""The processes of a local pool: each worker dies with the driver, and the driver stops
them at once.

A worker ignores SIGINT (the driver decides what Ctrl-C does) and, on Linux, asks the
kernel to SIGKILL it when the driver dies (``PR_SET_PDEATHSIG``), even while a task holds
the interpreter in C code; multiprocessing's resource tracker leaves when the driver and
the last worker are gone (the write end of its pipe closes). Elsewhere a thread in each
worker looks for a new parent twice a second. The request is the worker's first act: this
file is loaded on its own (it imports only the standard library), before the first task
imports ``analysis.harness`` and the solvers (most of a second).
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from typing import Any

__all__ = ["terminate", "worker_init", "pool_initializer", "sigint_held"]

#: What a new worker runs first: this file, loaded by path, then :func:`worker_init`.
#: (The pool pickles its initializer by name; a function of this package would import
#: ``analysis.harness`` first, and a driver killed meanwhile would leave the worker
#: running until its imports are done.)
_BOOT = """
import importlib.util
spec = importlib.util.spec_from_file_location("swarmpath_pool_worker", path)
module = importlib.util.module_from_spec(spec)
spec.loader.exec_module(module)
module.worker_init(parent)
"""


def pool_initializer() -> tuple[Callable[..., None], tuple[Any, ...]]:
    """``(initializer, initargs)`` for a pool started from this process: every worker
    runs :func:`worker_init` before it imports anything of swarmpath."""
    return exec, (_BOOT, {"path": os.path.abspath(__file__), "parent": os.getpid()})


def terminate(pool: ProcessPoolExecutor) -> None:
    """Stop a pool's workers at once (their running tasks are lost) and reap them."""
    if sys.version_info >= (3, 14):  # the pool can do it itself
        pool.terminate_workers()
        return
    # private, but set on every pool of Python 3.11 to 3.13 ({} until started, None once
    # shut down); nothing public names the worker processes before 3.14
    processes = list((pool._processes or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for p in processes:
        p.terminate()
    for p in processes:
        p.join(timeout=5)
        if p.is_alive():  # pragma: no cover - SIGTERM is not ignored by the workers
            p.kill()
            p.join(timeout=5)


def worker_init(parent: int) -> None:
    """Pool worker initializer: ignore SIGINT (the driver handles Ctrl-C and stops the
    workers), and die with the driver (even by SIGKILL), not linger orphaned."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if _die_with_parent():
        if os.getppid() != parent:  # the driver died before the request was made
            os._exit(1)
        return

    # Elsewhere: a thread that looks. It does not run while a task holds the GIL in C
    # code (an IPOPT solve), so the worker may outlive the driver by that long.
    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="swarmpath-parent-watch").start()


#: ``prctl`` option: the signal the kernel sends this process when its parent dies.
_PR_SET_PDEATHSIG = 1


def _die_with_parent() -> bool:
    """Ask the kernel to SIGKILL this process when its parent dies (Linux), whatever
    this process is doing; False where it cannot be asked.

    The signal comes when the parent *thread* that started this process ends; the
    driver starts its pool's workers from its main thread, which lives as long as the
    driver does.
    """
    if not sys.platform.startswith("linux"):
        return False
    import ctypes

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0
    except (OSError, AttributeError):  # no C library, or no prctl in it
        return False


@contextlib.contextmanager
def sigint_held() -> Iterator[None]:
    """Block SIGINT in this thread while the pool spawns its workers: a spawned process
    inherits the blocked signal, so a Ctrl-C to the process group cannot reach a worker
    still starting (before its initializer ignores SIGINT, it would print a traceback of
    its own), and here the signal waits, then is delivered as usual when the block ends."""
    if os.name != "posix":  # pragma: no cover - pthread_sigmask is POSIX only
        yield
        return
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
