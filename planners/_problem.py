"""The problem protocol every solver works against."""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from ._errors import InputError

__all__ = ["Problem", "check_problem"]


@runtime_checkable
class Problem(Protocol):
    """A box-bounded minimisation problem evaluated on a whole batch at once.

    Attributes
    ----------
    name : str
        Short identifier used in results and tables.
    dim : int
        Number of decision variables.
    lower, upper : ndarray, shape (dim,)
        Box bounds, ``lower < upper`` component-wise.

    Notes
    -----
    ``evaluate`` takes ``X`` of shape ``(n, dim)`` and returns ``f`` of shape ``(n,)``.
    A problem is pure: no evaluation counter, no randomness. Solvers count
    evaluations. A problem may expose ``f_opt`` and ``x_opt`` (the known optimum)
    or set them to ``None``.
    """

    name: str
    dim: int
    lower: np.ndarray
    upper: np.ndarray

    def evaluate(self, X: np.ndarray) -> np.ndarray: ...


def check_problem(problem: Problem) -> tuple[np.ndarray, np.ndarray]:
    """Validate a problem's bounds and return them as float arrays.

    Raises
    ------
    InputError
        If the bounds have the wrong shape, are not finite, or are empty.
    """
    name = getattr(problem, "name", type(problem).__name__)
    lower = np.asarray(problem.lower, dtype=float)
    upper = np.asarray(problem.upper, dtype=float)
    dim = int(problem.dim)
    if dim < 1:
        raise InputError(f"problem {name!r}: dim must be >= 1, got {dim}")
    if lower.shape != (dim,) or upper.shape != (dim,):
        raise InputError(
            f"problem {name!r}: bounds must have shape ({dim},), "
            f"got lower {lower.shape} and upper {upper.shape}"
        )
    if not (np.all(np.isfinite(lower)) and np.all(np.isfinite(upper))):
        raise InputError(f"problem {name!r}: bounds must be finite")
    if np.any(lower >= upper):
        i = int(np.argmax(lower >= upper))
        raise InputError(
            f"problem {name!r}: lower[{i}] = {lower[i]} is not below upper[{i}] = {upper[i]}"
        )
    return lower, upper
