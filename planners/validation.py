"""Input checks and plain-value helpers shared by every package of swarmpath.

Every check raises :class:`InputError` with one line, ``WHERE: KEY: PROBLEM, got VALUE``
(``WHERE`` is a file, a solver or a command; ``KEY`` the offending key), and every echoed
value is cut to a readable length. The command line prints such an error alone and exits
with status 2; library callers can catch it as a :class:`ValueError`.

The scalar helpers turn numpy values into what JSON (:func:`json_scalar`) and SQLite
(:func:`sql_value`) hold. Every file a user names (a plan, a scenario, a study file) is
read through :func:`read_limited`: a regular file, at most its documented size.
"""

from __future__ import annotations

import math
import os
import stat
import unicodedata
from collections.abc import Iterable
from typing import Any

import numpy as np

__all__ = [
    "InputError",
    "fail",
    "shown",
    "check_keys",
    "integer",
    "real",
    "string",
    "boolean",
    "choice",
    "real_pair",
    "json_scalar",
    "sql_value",
    "read_limited",
]

#: Longest echo of a bad value in an error message (characters).
MAX_SHOWN = 80


class InputError(ValueError):
    """Bad user input: a value, a file, a key.

    The message is one line that says what is wrong and where (file, key, value).
    The command line prints it alone and exits with status 2; library callers can
    catch it as a ``ValueError``.
    """


def shown(value: Any, limit: int = MAX_SHOWN) -> str:
    """``repr(value)`` on one line, cut to ``limit`` characters (a 50 MB junk value must
    not become a 50 MB error message)."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    try:
        text = repr(value)
    except Exception:  # a hostile __repr__
        text = f"<{type(value).__name__}>"
    text = " ".join(text.split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def fail(where: str, key: str, problem: str, value: Any) -> None:
    """Raise the one-line error ``WHERE: KEY: PROBLEM, got VALUE``."""
    prefix = f"{where}: " if where else ""
    raise InputError(f"{prefix}{key}: {problem}, got {shown(value)}")


def check_keys(
    table: Any, allowed: Iterable[str], required: Iterable[str], where: str, prefix: str = ""
) -> None:
    """``table`` is a dict with only ``allowed`` keys and every ``required`` one."""
    allowed = set(allowed)
    if not isinstance(table, dict):
        fail(where, prefix.rstrip(".") or "<top>", "must be a table", table)
    unknown = sorted(set(map(str, table)) - allowed)
    if unknown:
        fail(
            where,
            shown(prefix + unknown[0], 60).strip("'"),
            f"unknown key (allowed: {', '.join(sorted(allowed))})",
            table[unknown[0]],
        )
    for key in required:
        if key not in table:
            raise InputError(f"{where}: {prefix}{key}: missing required key")


def integer(
    value: Any,
    where: str,
    key: str,
    *,
    minimum: int | None = None,
    maximum: int | None = None,
) -> int:
    """An integer (not a bool), optionally within ``[minimum, maximum]``."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        fail(where, key, "must be an integer", value)
    if minimum is not None and value < minimum:
        fail(where, key, f"must be >= {minimum}", value)
    if maximum is not None and value > maximum:
        fail(where, key, f"must be <= {maximum}", value)
    return int(value)


def real(
    value: Any,
    where: str,
    key: str,
    *,
    minimum: float | None = None,
    maximum: float | None = None,
    strict: bool = False,
) -> float:
    """A finite number (int or float, not a bool), optionally ``>= minimum`` (``>`` with
    ``strict``) and ``<= maximum``."""
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        fail(where, key, "must be a number", value)
    try:
        x = float(value)
    except OverflowError:  # an integer beyond the float range
        fail(where, key, "must be finite", value)
    if not math.isfinite(x):
        fail(where, key, "must be finite", value)
    if minimum is not None and (x < minimum or (strict and x == minimum)):
        fail(where, key, f"must be {'>' if strict else '>='} {minimum:g}", value)
    if maximum is not None and x > maximum:
        fail(where, key, f"must be <= {maximum:g}", value)
    return x


def string(value: Any, where: str, key: str) -> str:
    """A non-empty string."""
    if not isinstance(value, str) or not value:
        fail(where, key, "must be a non-empty string", value)
    return value


#: Unicode categories a name may not hold: control, format (bidi overrides), surrogate,
#: private use, line and paragraph separators.
_UNPRINTABLE = {"Cc", "Cf", "Cs", "Co", "Zl", "Zp"}


def printable(value: str, where: str, key: str, maximum: int = 100) -> str:
    """A name that prints as what it is, on one line: at most ``maximum`` characters, no
    control (newline, NUL), bidi-format, surrogate, private-use or separator characters."""
    if len(value) > maximum or any(unicodedata.category(c) in _UNPRINTABLE for c in value):
        fail(
            where,
            key,
            f"must be at most {maximum} printable characters (no control, newline, NUL or "
            "bidi characters)",
            value,
        )
    return value


def boolean(value: Any, where: str, key: str) -> bool:
    """``True`` or ``False`` (numpy booleans included, not integers)."""
    if not isinstance(value, bool | np.bool_):
        fail(where, key, "must be true or false", value)
    return bool(value)


def choice(value: Any, options: Iterable[str], where: str, key: str) -> str:
    """One of ``options`` (case-sensitive)."""
    options = tuple(options)
    if not isinstance(value, str) or value not in options:
        fail(where, key, f"must be one of {', '.join(options)}", value)
    return value


def real_pair(value: Any, where: str, key: str, *, minimum: float | None = None) -> tuple:
    """A list or tuple of two finite numbers, each optionally ``>= minimum``."""
    if not isinstance(value, list | tuple | np.ndarray) or len(value) != 2:
        fail(where, key, "must be a pair of 2 numbers", value)
    return tuple(real(v, where, f"{key}[{k}]", minimum=minimum) for k, v in enumerate(value))


def json_scalar(v: Any) -> Any:
    """A value JSON can hold: numpy scalars become Python ones, and a non-finite float
    becomes None (JSON has no inf or NaN)."""
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def sql_value(v: Any) -> Any:
    """A value SQLite can hold: numpy scalars become Python ones, NaN becomes NULL
    (infinities are kept: SQLite stores them as REAL)."""
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, float) and math.isnan(v):
        return None
    return v


#: What a path that is not a regular file is, by its ``stat`` mode.
_KINDS = (
    (stat.S_ISDIR, "a directory"),
    (stat.S_ISFIFO, "a FIFO"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def _size(n: int) -> str:
    """``n`` bytes in the unit that states it exactly (``16 MiB``, ``1 KiB``, ``300 bytes``)."""
    for unit, shift in (("GiB", 30), ("MiB", 20), ("KiB", 10)):
        if n >= 1 << shift and n % (1 << shift) == 0:
            return f"{n >> shift} {unit}"
    return f"{n} bytes"


def _not_regular(mode: int) -> str | None:
    """Why a file of ``mode`` is not read (None: it is a regular file)."""
    if stat.S_ISREG(mode):
        return None
    kind = next((kind for test, kind in _KINDS if test(mode)), "")
    return f"not a regular file but {kind}" if kind else "not a regular file"


def read_limited(
    path: str | os.PathLike[str], limit: int, what: str, *, where: str | None = None
) -> bytes:
    """The bytes of the regular file ``path``, at most ``limit`` of them.

    A symbolic link is followed to what it names. A FIFO, a device (``/dev/zero``), a
    socket or a directory is refused before it is opened (opening a FIFO for reading
    blocks until a writer comes); the file is then opened non-blocking and its descriptor
    checked again, so a path swapped between the two checks is refused too. At most
    ``limit + 1`` bytes are read, whatever size the file claims (``/dev/zero`` claims 0;
    a file may grow while it is read), and more than ``limit`` is refused.

    Parameters
    ----------
    path : path-like
        The file a user named.
    limit : int
        Most bytes accepted (the limit ``docs/files.md`` states for this kind of file).
    what : str
        What the file should be (``"plan file"``, ``"scenario file"``), for the message.
    where : str, optional
        How the message names the file (``"--path plan.json"``); by default its path.

    Raises
    ------
    InputError
        One line naming the file, what it should be and the limit.
    """
    name = where if where is not None else shown(os.fspath(path), 200)[1:-1]
    rule = f"a {what} is a regular file of at most {_size(limit)}"
    try:
        why = _not_regular(os.stat(path).st_mode)
        if why is None:
            fd = os.open(path, _READ_FLAGS)
            try:
                why = _not_regular(os.fstat(fd).st_mode)
                data = b"" if why else _read_at_most(fd, limit + 1)
            finally:
                os.close(fd)
    except OSError as exc:
        why = exc.strerror or type(exc).__name__
    except ValueError:  # a NUL byte in the name
        why = "a name the file system refuses"
    if why is None and len(data) > limit:
        why = "too large"
    if why is not None:
        raise InputError(f"{name}: cannot read as a {what}: {why} ({rule})")
    return data


#: Opening never blocks (a FIFO swapped in after the check) nor takes a terminal.
_READ_FLAGS = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
_READ_FLAGS |= getattr(os, "O_CLOEXEC", 0)


def _read_at_most(fd: int, count: int) -> bytes:
    """Up to ``count`` bytes from ``fd`` (fewer only at its end)."""
    parts, left = [], count
    while left > 0:
        part = os.read(fd, min(left, 1 << 20))
        if not part:
            break
        parts.append(part)
        left -= len(part)
    return b"".join(parts)
