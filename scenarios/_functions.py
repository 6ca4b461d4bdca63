"""The paper's four benchmark functions (``docs/model.md``, section 2), vectorised.

Instance 0 is the textbook function. Instance ``k >= 1`` moves the optimum to a
point drawn uniformly from the central 80% of the box, seeded by the function's
name, the dimension and ``k`` (so the same ``k`` always gives the same shift):
``f_k(x) = f_0(x - x_opt_k + x_opt_0)``. This is COCO's reason for shifting: an
optimum at the centre of the box favours centre-seeking swarms.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from planners.validation import InputError, integer, shown

__all__ = ["BenchmarkFunction", "benchmark", "BENCHMARKS", "sphere", "rosenbrock"]
__all__ += ["rastrigin", "griewank"]

# Fixed entropy so that shifts are the same on every machine and in every version.
_SHIFT_ENTROPY = 20260101
#: Largest accepted dimension (a 20-particle swarm then still fits in a few MiB per array).
MAX_DIM = 100_000


def sphere(Z: np.ndarray) -> np.ndarray:
    """F1, ``sum x_i^2`` over the last axis."""
    # einsum: a short last axis reduces several times faster than np.sum(Z * Z, -1).
    return np.einsum("...i,...i->...", Z, Z)


def rosenbrock(Z: np.ndarray) -> np.ndarray:
    """F2, ``sum_{i<n} 100 (x_{i+1} - x_i^2)^2 + (x_i - 1)^2`` over the last axis."""
    a, b = Z[..., :-1], Z[..., 1:]
    q, r = b - a * a, a - 1.0
    return 100.0 * np.einsum("...i,...i->...", q, q) + np.einsum("...i,...i->...", r, r)


def rastrigin(Z: np.ndarray) -> np.ndarray:
    """F3, ``sum x_i^2 - 10 cos(2 pi x_i) + 10`` over the last axis."""
    c = np.cos(2.0 * np.pi * Z)
    return np.einsum("...i,...i->...", Z, Z) - 10.0 * np.einsum("...i->...", c) + 10.0 * Z.shape[-1]


def griewank(Z: np.ndarray) -> np.ndarray:
    """F4, ``1 + sum x_i^2 / 4000 - prod cos(x_i / sqrt(i))`` over the last axis."""
    i = np.arange(1, Z.shape[-1] + 1)
    s = np.einsum("...i,...i->...", Z, Z)
    return 1.0 + s / 4000.0 - np.prod(np.cos(Z / np.sqrt(i)), axis=-1)


@dataclass(frozen=True)
class _Spec:
    formula: Callable[[np.ndarray], np.ndarray]
    bound: float
    optimum: float  # textbook x_opt component (0, or 1 for Rosenbrock)
    min_dim: int = 1


BENCHMARKS: dict[str, _Spec] = {
    "sphere": _Spec(sphere, 100.0, 0.0),
    "rosenbrock": _Spec(rosenbrock, 30.0, 1.0, min_dim=2),
    "rastrigin": _Spec(rastrigin, 5.12, 0.0),
    "griewank": _Spec(griewank, 600.0, 0.0),
}


@dataclass(frozen=True)
class BenchmarkFunction:
    """One of the four benchmark functions in a given dimension and instance.

    Implements the :class:`planners.Problem` protocol. Build it with
    :func:`benchmark`.

    Attributes
    ----------
    name : str
        ``"sphere-30d"`` for instance 0, ``"sphere-30d-i3"`` for instance 3.
    function : str
        The function's name.
    dim, instance : int
    lower, upper : ndarray, shape (dim,)
    x_opt : ndarray, shape (dim,)
        The global minimiser; ``f_opt`` is 0 for all four.
    """

    function: str
    dim: int
    instance: int
    lower: np.ndarray = field(repr=False)
    upper: np.ndarray = field(repr=False)
    x_opt: np.ndarray = field(repr=False)
    f_opt: float = 0.0

    @property
    def name(self) -> str:
        base = f"{self.function}-{self.dim}d"
        return base if self.instance == 0 else f"{base}-i{self.instance}"

    def evaluate(self, X: np.ndarray) -> np.ndarray:
        """Objective values of a batch ``X`` of shape ``(n, dim)`` -> ``(n,)``."""
        spec = BENCHMARKS[self.function]
        X = np.asarray(X, dtype=float)
        if self.instance == 0:
            return spec.formula(X)
        return spec.formula(X - (self.x_opt - spec.optimum))


def benchmark(name: str, dim: int, instance: int = 0) -> BenchmarkFunction:
    """Look up a benchmark function by name.

    Parameters
    ----------
    name : {"sphere", "rosenbrock", "rastrigin", "griewank"}
        Case-insensitive.
    dim : int
        Dimension, >= 1 (>= 2 for Rosenbrock).
    instance : int, default 0
        0 for the textbook function, ``k >= 1`` for a seeded shift of the optimum.

    Examples
    --------
    >>> f = benchmark("rastrigin", dim=30)
    >>> float(f.evaluate(f.x_opt[None, :])[0])
    0.0
    """
    key = str(name).lower()
    if key not in BENCHMARKS:
        raise InputError(f"unknown function {shown(name)}; choose from {', '.join(BENCHMARKS)}")
    spec = BENCHMARKS[key]
    dim = integer(dim, key, "dim", minimum=spec.min_dim, maximum=MAX_DIM)
    instance = integer(instance, key, "instance", minimum=0)
    lower = np.full(dim, -spec.bound)
    upper = np.full(dim, spec.bound)
    if instance == 0:
        x_opt = np.full(dim, spec.optimum)
    else:
        seq = np.random.SeedSequence([_SHIFT_ENTROPY, zlib.crc32(key.encode()), dim, instance])
        u = np.random.default_rng(seq).random(dim)
        x_opt = lower + (0.1 + 0.8 * u) * (upper - lower)
    for a in (lower, upper, x_opt):
        a.setflags(write=False)
    return BenchmarkFunction(key, dim, instance, lower, upper, x_opt)
