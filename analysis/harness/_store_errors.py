"""One-line errors for an SQLite error on a study store while reading or writing: a
damaged file, a full disk, a statement stopped by its bound; a Ctrl-C that stopped a
statement is raised again as ``KeyboardInterrupt``."""

from __future__ import annotations

import functools
import sqlite3
from collections.abc import Callable, Iterator
from contextlib import closing, contextmanager
from pathlib import Path
from typing import Any

import pandas as pd

from planners.validation import InputError

from ._store_connect import take_tripped

__all__ = ["damaged", "sqlite_code", "store_errors", "reading", "check_integrity"]


def sqlite_code(exc: BaseException) -> int | None:
    """The primary SQLite result code (``sqlite3.SQLITE_BUSY``, ...) of ``exc`` or of the
    sqlite3 error it wraps (pandas' ``DatabaseError``); None for an error that did not
    come from the SQLite library (sqlite3's own: a closed connection, a bad parameter)."""
    cause = exc.__cause__ if isinstance(exc.__cause__, sqlite3.Error) else exc
    if not isinstance(cause, sqlite3.Error):
        return None
    try:
        # The extended code (SQLITE_BUSY_RECOVERY, ...); its low byte is the primary one.
        return cause.sqlite_errorcode & 0xFF
    except AttributeError:  # sqlite3 sets the code only on the errors SQLite reports
        return None


def damaged(path: str | Path, exc: BaseException) -> BaseException:
    """The exception to raise for an SQLite failure ``exc`` (sqlite3's or pandas' wrapper
    of it) on the store ``path``: one line (:class:`InputError`) naming what happened, or
    ``KeyboardInterrupt`` for a statement that Ctrl-C stopped."""
    code = sqlite_code(exc)
    cause = exc.__cause__ if isinstance(exc.__cause__, sqlite3.Error) else exc
    # shown, never compared: the code decides (pandas puts the SQL before "': ")
    reason = " ".join(str(cause).split()).rsplit("': ", 1)[-1] or type(cause).__name__
    if code == sqlite3.SQLITE_INTERRUPT:
        bound = take_tripped()
        if bound is None:
            return KeyboardInterrupt()  # Ctrl-C landed in SQLite's progress handler
        return InputError(
            f"--db {path}: refused: a statement on this store ran over {bound:g} s of CPU, "
            "which no store swarmpath writes needs (docs/security.md)"
        )
    if code == sqlite3.SQLITE_AUTH:  # the authorizer denied what a trigger or view does
        return InputError(
            f"--db {path}: refused: a statement would have run SQL the store brings along "
            f"({reason}); a store's own SQL never runs"
        )
    if code == sqlite3.SQLITE_FULL:
        folder = Path(path).resolve().parent
        return InputError(
            f"--db {path}: the disk is full (no room left in {folder}); free some space and "
            "run again: the runs already stored are kept"
        )
    return InputError(f"--db {path}: not a readable study store ({reason})")


def store_errors(method: Callable) -> Callable:
    """Decorate a ``Store`` method: an SQLite error (a damaged file) becomes one line."""

    @functools.wraps(method)
    def wrapped(self: Any, *args: Any, **kwargs: Any) -> Any:
        try:
            return method(self, *args, **kwargs)
        except sqlite3.DatabaseError as exc:
            raise damaged(self.path, exc) from None

    return wrapped


@contextmanager
def reading(open_read: Callable[[Any], sqlite3.Connection], path: Any) -> Iterator[Any]:
    """``open_read(path)``'s connection, closed after the block; any SQLite error while
    reading (a damaged file, seen by sqlite3 or by pandas) is one line."""
    with closing(open_read(path)) as con:
        try:
            yield con
        except (sqlite3.DatabaseError, pd.errors.DatabaseError) as exc:
            raise damaged(path, exc) from None


def check_integrity(con: sqlite3.Connection, path: Any) -> None:
    """Refuse a store whose pages are damaged (``PRAGMA quick_check``), with one line."""
    check = con.execute("PRAGMA quick_check(1)").fetchone()[0]
    if check != "ok":
        raise InputError(f"--db {path}: damaged study store (SQLite: {check})")
