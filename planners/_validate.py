"""Checks shared by the TOML file loaders (scenarios, studies).

Each check raises :class:`InputError` with one line: ``WHERE: KEY: PROBLEM, got VALUE``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ._errors import InputError

__all__ = ["fail", "check_keys", "number", "integer", "string", "pair"]


def fail(where: str, key: str, problem: str, value: Any) -> None:
    """Raise the one-line error for ``key`` in ``where``."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    raise InputError(f"{where}: {key}: {problem}, got {value!r}")


def check_keys(
    table: Any, allowed: set[str], required: tuple[str, ...], where: str, prefix: str
) -> None:
    """``table`` is a dict with only ``allowed`` keys and every ``required`` one."""
    if not isinstance(table, dict):
        fail(where, prefix.rstrip(".") or "<top>", "must be a table", table)
    unknown = sorted(set(table) - allowed)
    if unknown:
        fail(
            where,
            prefix + unknown[0],
            f"unknown key (allowed: {', '.join(sorted(allowed))})",
            table[unknown[0]],
        )
    for key in required:
        if key not in table:
            raise InputError(f"{where}: {prefix}{key}: missing required key")


def number(value: Any, where: str, key: str, *, minimum: float | None = None) -> float:
    """A finite TOML number (int or float, not bool), optionally ``>= minimum``."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        fail(where, key, "must be a number", value)
    x = float(value)
    if not math.isfinite(x):
        fail(where, key, "must be finite", value)
    if minimum is not None and x < minimum:
        fail(where, key, f"must be >= {minimum:g}", value)
    return x


def integer(value: Any, where: str, key: str, *, minimum: int | None = None) -> int:
    """A TOML integer (not bool), optionally ``>= minimum``."""
    if isinstance(value, bool) or not isinstance(value, int):
        fail(where, key, "must be an integer", value)
    if minimum is not None and value < minimum:
        fail(where, key, f"must be >= {minimum}", value)
    return int(value)


def string(value: Any, where: str, key: str) -> str:
    """A non-empty TOML string."""
    if not isinstance(value, str) or not value:
        fail(where, key, "must be a non-empty string", value)
    return value


def pair(value: Any, where: str, key: str) -> list[float]:
    """A list of two finite numbers."""
    if not isinstance(value, list) or len(value) != 2:
        fail(where, key, "must be a list of 2 numbers", value)
    return [number(v, where, f"{key}[{k}]") for k, v in enumerate(value)]
