"""Connections to a study store on which none of the store's own SQL can run, and whose
every statement is bounded in CPU time (docs/security.md, "A store is data").

Every connection we open to a store, read or write, comes from :func:`connect`: SQLite's
authorizer denies anything a trigger or a view would do, ``trusted_schema`` is off, and a
progress handler stops any statement after :data:`MAX_STATEMENT_CPU_S` of CPU time.
"""

from __future__ import annotations

import sqlite3
import threading
import time
from typing import Any

__all__ = ["MAX_STATEMENT_CPU_S", "connect", "take_tripped"]

#: The CPU time (of the calling thread) one statement on a store may take. The heaviest
#: statement on a legitimate store of a million history rows (30 MB), the long history
#: table with its rows fetched, takes 1.3 s; 60 s is 45 times that (a store of some 40
#: million history rows), and CPU time does not grow when the machine is busy.
MAX_STATEMENT_CPU_S = 60.0

#: SQLite virtual-machine steps between two calls of the progress handler (a call costs
#: about a microsecond; SQLite runs some 10**8 steps a second).
_STEPS = 20_000


class _Tripped(threading.local):
    """Per thread: the bound that stopped the last statement, if one did (a class
    attribute is every thread's default, so ``bound`` is always defined)."""

    bound: float | None = None


_tripped = _Tripped()


def take_tripped() -> float | None:
    """The bound (s) if the last statement aborted in this thread was stopped by it, else
    None (it was stopped by Ctrl-C); the mark is cleared."""
    bound = _tripped.bound
    _tripped.bound = None
    return bound


class _Clock:
    """The CPU time of the statement under way, checked by SQLite's progress handler."""

    __slots__ = ("bound", "start")

    def __init__(self, bound: float) -> None:
        self.bound = bound
        self.start = time.thread_time()

    def restart(self) -> None:
        self.start = time.thread_time()
        _tripped.bound = None

    def tick(self) -> int:
        # Non-zero stops the statement ("interrupted"). A Ctrl-C that lands in here is
        # swallowed by sqlite3, which aborts the statement: the caller re-raises it.
        if time.thread_time() - self.start > self.bound:
            _tripped.bound = self.bound
            return 1
        return 0


class _Cursor(sqlite3.Cursor):
    """A cursor whose every statement starts its connection's clock."""

    def execute(self, sql: str, parameters: Any = (), /) -> _Cursor:
        self.connection.clock.restart()
        return super().execute(sql, parameters)

    def executemany(self, sql: str, parameters: Any, /) -> _Cursor:
        self.connection.clock.restart()
        return super().executemany(sql, parameters)

    def executescript(self, script: str, /) -> _Cursor:
        self.connection.clock.restart()
        return super().executescript(script)


class BoundedConnection(sqlite3.Connection):
    """A store connection: every statement (``execute``, ``executemany``, a cursor's,
    pandas') bounded by its clock."""

    clock: _Clock

    def cursor(self, factory: Any = _Cursor) -> Any:
        return super().cursor(factory)

    def execute(self, sql: str, parameters: Any = (), /) -> Any:
        return self.cursor().execute(sql, parameters)

    def executemany(self, sql: str, parameters: Any, /) -> Any:
        return self.cursor().executemany(sql, parameters)

    def executescript(self, script: str, /) -> Any:
        return self.cursor().executescript(script)


#: What no statement of ours ever does: attach another file, create a trigger or a
#: virtual table (the store's schema is ours alone).
_NEVER = {
    sqlite3.SQLITE_ATTACH,
    sqlite3.SQLITE_DETACH,
    sqlite3.SQLITE_CREATE_TRIGGER,
    sqlite3.SQLITE_CREATE_TEMP_TRIGGER,
    sqlite3.SQLITE_CREATE_VTABLE,
}


def _authorize(action: int, arg1: Any, arg2: Any, db: Any, source: str | None) -> int:
    """SQLite's authorizer: ``source`` names the trigger or view an access comes from;
    our statements name tables only, so anything a trigger or a view would do is denied
    (the statement fails to compile: nothing of it runs)."""
    if source is not None or action in _NEVER:
        return sqlite3.SQLITE_DENY
    return sqlite3.SQLITE_OK


def connect(database: str, *, uri: bool = False, timeout: float = 30.0) -> BoundedConnection:
    """A :class:`BoundedConnection` to ``database`` (a path, or a ``file:`` URI with
    ``uri=True``); ``timeout`` is how long to wait for a lock."""
    con = sqlite3.connect(database, uri=uri, timeout=timeout, factory=BoundedConnection)
    con.clock = _Clock(MAX_STATEMENT_CPU_S)
    try:
        con.execute("PRAGMA trusted_schema = OFF")  # no function of the schema's own choice
        con.set_authorizer(_authorize)
        con.set_progress_handler(con.clock.tick, _STEPS)
    except BaseException:
        con.close()
        raise
    return con
