"""One line for a task that failed in an executor: what the exception says, and why Dask
cancelled a future or gave up on a task, read from the types distributed declares
(``FutureCancelledError``, ``FuturesCancelledError``, ``KilledWorker``), never from the
exception's text. distributed is imported only when a Dask failure is described."""

from __future__ import annotations

__all__ = ["cancelled", "describe", "failure", "killed_worker"]


def killed_worker(exc: BaseException) -> bool:
    """Whether the scheduler gave up on a task because the workers running it died."""
    from distributed import KilledWorker  # imported already: the task ran on Dask

    return isinstance(exc, KilledWorker)


def describe(exc: BaseException) -> str:
    """What ``exc`` says, on one line of at most 300 characters."""
    return " ".join(str(exc).split())[:300] or type(exc).__name__


def _cancel_reasons(exc: BaseException) -> list[str]:
    """Dask's reasons for cancelling, as its exceptions declare them: a future's
    ``FutureCancelledError.reason``, each group's of a ``FuturesCancelledError``; none for
    another error (an ``OSError``, the bare ``CancelledError`` of an older distributed)."""
    try:
        from distributed.client import FutureCancelledError, FuturesCancelledError
    except ImportError:  # a distributed before these types (2024): no reason declared
        return []
    if isinstance(exc, FutureCancelledError):
        return [exc.reason]
    if isinstance(exc, FuturesCancelledError):
        return list(dict.fromkeys(group.reason for group in exc.error_groups))
    return []


def cancelled(exc: BaseException) -> str:
    """Why Dask cancelled futures, without the list of every future's key."""
    reasons = ", ".join(_cancel_reasons(exc))
    text = describe(exc).split(" Futures: [")[0]
    return f"cancelled: {reasons}" if reasons and len(text) > 200 else text[:200]


def failure(exc: BaseException) -> str:
    """``exc``'s type and what it says, on one line."""
    return f"{type(exc).__name__}: {describe(exc)}"
