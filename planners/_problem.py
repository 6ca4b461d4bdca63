"""The problem protocol every solver works against."""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from .validation import InputError

__all__ = ["MultiStart", "Named", "Problem", "check_problem", "name_of", "resolve_rng"]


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


@runtime_checkable
class MultiStart(Protocol):
    """A problem whose polish may start from several points of different kinds (for a path:
    of different route classes), the capability :class:`planners.Polished` composes.

    ``polish_starts(settings)`` is how many starts the problem's polish settings ask for (1:
    the base's best only). ``select_starts(X, f, k)`` gives the indices of the best point of
    each of the ``k`` best distinct kinds among candidates ``X`` with values ``f`` (smaller
    first), best first. The candidates are the base's best and its ``population``; a base
    without one is polished from its best (the result says why).
    """

    def polish_starts(self, settings: Any) -> int: ...

    def select_starts(self, X: np.ndarray, f: np.ndarray, k: int) -> list[int]: ...


@runtime_checkable
class Named(Protocol):
    """An object that names itself (a problem, a solver, a problem kind)."""

    name: str


def name_of(obj: Any) -> str:
    """``obj.name`` for a :class:`Named` object, else its type's name (for a message about
    an object that may lack the very attribute it is refused for)."""
    return str(obj.name) if isinstance(obj, Named) else type(obj).__name__


def check_problem(problem: Problem) -> tuple[np.ndarray, np.ndarray]:
    """Validate a problem's bounds and return them as float arrays.

    Raises
    ------
    InputError
        If the bounds have the wrong shape, are not finite, or are empty.
    """
    name = name_of(problem)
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


def resolve_rng(rng: int | np.random.Generator | None) -> tuple[np.random.Generator, int | None]:
    """The generator of a run and the integer seed that replays it.

    An integer seed is returned as it is; ``None`` draws fresh entropy from the operating
    system and returns it (a 128-bit integer), so that ``default_rng(seed)`` replays the
    run; a :class:`numpy.random.Generator` is used as it is (its seed is unknown: None).
    """
    if isinstance(rng, np.random.Generator):
        return rng, None
    if rng is None:
        seed = int(np.random.SeedSequence().entropy)
        return np.random.default_rng(seed), seed
    if isinstance(rng, bool) or not isinstance(rng, int | np.integer) or rng < 0:
        raise InputError(f"rng must be a seed (an integer >= 0), a Generator or None, got {rng!r}")
    return np.random.default_rng(int(rng)), int(rng)
