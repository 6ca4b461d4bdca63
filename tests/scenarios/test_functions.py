"""The four benchmark functions: optima, formulas, shifts, lookup errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planners import InputError, Problem
from scenarios import BENCHMARKS, benchmark


def _textbook(name, x):
    n = len(x)
    if name == "sphere":
        return sum(v * v for v in x)
    if name == "rosenbrock":
        return sum(100 * (x[i + 1] - x[i] ** 2) ** 2 + (x[i] - 1) ** 2 for i in range(n - 1))
    if name == "rastrigin":
        return sum(v * v - 10 * math.cos(2 * math.pi * v) + 10 for v in x)
    s = sum(v * v for v in x) / 4000
    p = math.prod(math.cos(x[i] / math.sqrt(i + 1)) for i in range(n))
    return 1 + s - p


@pytest.mark.parametrize("name", list(BENCHMARKS))
@pytest.mark.parametrize("dim", [2, 7, 30])
def test_vectorised_equals_textbook(name, dim):
    f = benchmark(name, dim)
    rng = np.random.default_rng(dim)
    X = rng.uniform(f.lower, f.upper, size=(25, dim))
    want = [_textbook(name, list(x)) for x in X]
    np.testing.assert_allclose(f.evaluate(X), want, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("name", list(BENCHMARKS))
@pytest.mark.parametrize("instance", [0, 1, 5])
def test_known_optimum(name, instance):
    f = benchmark(name, 10, instance)
    assert isinstance(f, Problem)
    assert f.f_opt == 0.0
    assert abs(f.evaluate(f.x_opt[None, :])[0]) < 1e-12
    assert np.all((f.x_opt > f.lower) & (f.x_opt < f.upper))
    # Nearby points are worse.
    rng = np.random.default_rng(instance)
    X = f.x_opt + rng.normal(scale=1e-3 * (f.upper - f.lower), size=(50, 10))
    assert np.all(f.evaluate(X) > 0)


def test_textbook_optima_and_bounds():
    assert np.all(benchmark("rosenbrock", 4).x_opt == 1.0)
    assert np.all(benchmark("sphere", 4).x_opt == 0.0)
    bounds = {"sphere": 100, "rosenbrock": 30, "rastrigin": 5.12, "griewank": 600}
    for name, b in bounds.items():
        f = benchmark(name, 3)
        assert np.all(f.lower == -b) and np.all(f.upper == b)


def test_shift_is_seeded_by_instance():
    a, b = benchmark("rastrigin", 30, 3), benchmark("rastrigin", 30, 3)
    np.testing.assert_array_equal(a.x_opt, b.x_opt)
    assert not np.array_equal(a.x_opt, benchmark("rastrigin", 30, 4).x_opt)
    assert a.name == "rastrigin-30d-i3" and benchmark("rastrigin", 30).name == "rastrigin-30d"


def test_lookup_errors():
    with pytest.raises(InputError, match="unknown function 'ackley'"):
        benchmark("ackley", 3)
    with pytest.raises(InputError, match="dim: must be >= 2"):
        benchmark("rosenbrock", 1)
    with pytest.raises(InputError, match="dim: must be >= 1"):
        benchmark("sphere", 0)
    with pytest.raises(InputError, match="instance: must be >= 0"):
        benchmark("sphere", 3, -1)
    assert benchmark("SPHERE", 2).function == "sphere"
