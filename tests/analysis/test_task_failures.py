"""A failed task's line is built from the types distributed declares (a cancelled future's
reason, a killed worker), not from the exception's text."""

from __future__ import annotations

from concurrent.futures import CancelledError

import pytest

from analysis.harness._task_failures import cancelled, describe, failure, killed_worker

distributed = pytest.importorskip("distributed")
from distributed.client import (  # noqa: E402
    CancelledFuturesGroup,
    FutureCancelledError,
    FuturesCancelledError,
)


def test_one_cancelled_future_says_its_reason():
    exc = FutureCancelledError("run-3", "scheduler-connection-lost")
    assert cancelled(exc) == "run-3 cancelled for reason: scheduler-connection-lost."


def test_many_cancelled_futures_say_their_reasons_not_every_key():
    keys = [f"task-{i:04d}-{'x' * 40}" for i in range(50)]
    lost = [FutureCancelledError(k, "scheduler-connection-lost") for k in keys[:40]]
    short = FuturesCancelledError([CancelledFuturesGroup(lost, "scheduler-connection-lost")])
    assert cancelled(short) == (
        "40 Futures cancelled: Reasons: 40 Futures cancelled for reason: "
        "scheduler-connection-lost. Message: None"
    )  # the list of keys cut off
    # a long message of the scheduler's: the declared reasons, the larger group first
    why = "the scheduler restarted " * 20
    gone = [FutureCancelledError(k, "lost dependencies", msg=why) for k in keys[40:]]
    lost = [FutureCancelledError(k, "scheduler-connection-lost", msg=why) for k in keys[:40]]
    exc = FuturesCancelledError(
        [
            CancelledFuturesGroup(gone, "lost dependencies"),
            CancelledFuturesGroup(lost, "scheduler-connection-lost"),
            CancelledFuturesGroup(gone[:1], "lost dependencies"),
        ]
    )
    assert cancelled(exc) == "cancelled: scheduler-connection-lost, lost dependencies"


def test_an_error_without_a_declared_reason_is_its_text():
    assert cancelled(CancelledError()) == "CancelledError"
    assert cancelled(OSError("connection reset\n by peer")) == "connection reset by peer"
    # the text of a bare CancelledError decides nothing, whatever it says
    long = CancelledError("reason: " + "y" * 400)
    assert cancelled(long) == ("reason: " + "y" * 400)[:200]


def test_a_killed_worker_by_its_type():
    from distributed import KilledWorker

    died = KilledWorker("task-1", "tcp://127.0.0.1:1", allowed_failures=3)
    assert killed_worker(died)
    assert not killed_worker(RuntimeError("KilledWorker"))  # its name in the text: no
    assert failure(ValueError("bad\n  value")) == "ValueError: bad value"
    assert describe(RuntimeError()) == "RuntimeError" and len(describe(OSError("z" * 900))) == 300
