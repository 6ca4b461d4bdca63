"""The baselines: they find the sphere's optimum, replay from a seed, count every
evaluation, keep their budgets and refuse bad parameters in one line."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest

from planners import (
    CMAES,
    Counted,
    DifferentialEvolution,
    InputError,
    NelderMead,
    RandomSearch,
    check_result,
    make_solver,
)
from scenarios import benchmark

BASELINES = ["random-search", "de", "cmaes", "nelder-mead"]


def _same(a, b) -> None:
    """Two results are the same run (everything but the wall time)."""
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.history, b.history)
    np.testing.assert_array_equal(a.history_nfev, b.history_nfev)
    assert (a.fun, a.nfev, a.nit, a.success, a.message, a.seed) == (
        b.fun,
        b.nfev,
        b.nit,
        b.success,
        b.message,
        b.seed,
    )


def _honest(res, counted: Counted) -> None:
    """nfev is what the problem saw; the history is the best so far, ending at fun."""
    check_result(res, counted.seen)
    assert res.history.shape == res.history_nfev.shape
    assert np.all(np.diff(res.history) <= 0) and res.history[-1] == res.fun
    assert np.all(np.diff(res.history_nfev) > 0) and res.history_nfev[-1] == res.nfev
    assert float(counted.evaluate(res.x[None, :])[0]) == res.fun or not math.isfinite(res.fun)


# --------------------------------------------------------------------------- optimum
# (solver, parameters, dimension, tolerance on f): the sphere's optimum is f = 0.
OPTIMUM = [
    # 20,000 uniform points in 2-D (the box is [-100, 100]^2): expected best f ~ 0.6.
    ("random-search", {}, 2, 5.0),
    ("de", {}, 5, 1e-12),
    ("cmaes", {}, 5, 1e-10),
    ("nelder-mead", {"xatol": 1e-8, "fatol": 1e-12, "max_nfev": 5000}, 5, 1e-10),
]


@pytest.mark.parametrize("instance", [0, 1])
@pytest.mark.parametrize("name, params, dim, tol", OPTIMUM)
def test_finds_the_sphere_optimum(name, params, dim, tol, instance):
    problem = benchmark("sphere", dim, instance)
    counted = Counted(problem)
    res = make_solver(name, **params).solve(counted, rng=11)
    _honest(res, counted)
    assert res.fun <= tol, res.message
    assert np.linalg.norm(res.x - problem.x_opt) <= math.sqrt(tol) + 1e-6
    assert res.solver == name and res.problem == problem.name and res.seed == 11


@pytest.mark.parametrize("name", ["de", "cmaes", "nelder-mead"])
def test_convergence_is_success(name):
    res = make_solver(name).solve(benchmark("sphere", 3, 1), rng=2)
    assert res.success, res.message


def test_random_search_has_no_convergence():
    res = RandomSearch(iterations=10).solve(benchmark("sphere", 2), rng=0)
    assert not res.success and res.message == "maximum number of iterations reached"
    assert res.nit == 10 and res.nfev == 200 and res.initial_swarm.shape == (20, 2)


# --------------------------------------------------------------------------- replay
SMALL = {
    "random-search": {"particles": 8, "iterations": 30},
    "de": {"popsize": 4, "maxiter": 20},
    "cmaes": {"iterations": 20},
    "nelder-mead": {"start": "random", "max_nfev": 150},
}


@pytest.mark.parametrize("name", BASELINES)
def test_same_seed_same_result(name):
    solver = make_solver(name, **SMALL[name])
    problem = benchmark("rastrigin", 4, 2)
    first, again = solver.solve(problem, rng=7), solver.solve(problem, rng=7)
    _same(first, again)
    other = solver.solve(problem, rng=8)
    assert not np.array_equal(first.x, other.x)
    replay = solver.solve(problem, rng=np.random.default_rng(7))
    np.testing.assert_array_equal(replay.x, first.x)
    assert replay.seed is None
    drawn = solver.solve(problem)  # fresh entropy, reported so the run can be replayed
    _same(solver.solve(problem, rng=drawn.seed), drawn)


@pytest.mark.parametrize("target", [None, 300.0])
def test_random_search_solve_many_equals_solve(target):
    solver = RandomSearch(particles=7, iterations=40, target=target)
    problem = benchmark("sphere", 3, 1)
    seeds = [0, 1, 2, 3, 4]
    counted = Counted(problem)
    batch = solver.solve_many(counted, seeds)
    assert counted.seen == sum(r.nfev for r in batch)
    for seed, res in zip(seeds, batch, strict=True):
        _same(res, solver.solve(problem, rng=seed))
        np.testing.assert_array_equal(
            res.initial_swarm, solver.solve(problem, rng=seed).initial_swarm
        )
    if target is not None:  # some runs stop early, the others go on: still equal
        assert len({r.nit for r in batch}) > 1
    assert solver.solve_many(problem, []) == []


def test_random_search_solve_many_with_non_finite_values():
    solver, problem = RandomSearch(particles=4, iterations=25), _Holes(2)
    batch = solver.solve_many(problem, [0, 1, 2])
    for seed, res in enumerate(batch):
        _same(res, solver.solve(problem, rng=seed))
        assert math.isfinite(res.fun) and res.x[0] >= 0


def test_random_search_batch_is_one_call_per_iteration():
    calls = []
    problem = benchmark("sphere", 2)

    class Spy:
        name, dim, lower, upper = problem.name, problem.dim, problem.lower, problem.upper

        def evaluate(self, X):
            calls.append(X.shape)
            return problem.evaluate(X)

    RandomSearch(particles=5, iterations=3).solve_many(Spy(), [0, 1, 2, 3])
    assert calls == [(20, 2)] * 3


# --------------------------------------------------------------------------- budgets
BUDGETS = [
    ("random-search", {"max_nfev": 130}, 120),  # whole batches of 20
    ("de", {"max_nfev": 500}, 450),  # population 75: the initial one and 5 generations
    ("de", {"max_nfev": 500, "init": "sobol"}, 384),  # population 128 (a power of 2)
    ("de", {"max_nfev": 400, "maxiter": 3, "polish": True}, None),  # polish within budget
    ("de", {"max_nfev": 320, "maxiter": 3, "polish": True, "tol": 0.0}, 320),
    ("cmaes", {"max_nfev": 100}, 96),  # whole generations of 8
    ("nelder-mead", {"max_nfev": 50}, 50),
]


@pytest.mark.parametrize("name, params, expected", BUDGETS)
def test_budget_respected(name, params, expected):
    problem = benchmark("rosenbrock", 5, 1)
    counted = Counted(problem)
    res = make_solver(name, **params).solve(counted, rng=3)
    _honest(res, counted)
    assert res.nfev <= params["max_nfev"]
    if expected is not None:
        assert res.nfev == expected
        assert not res.success and "maximum number of" in res.message


def test_de_nfev_counts_rows_not_calls():
    # scipy's vectorised DE counts one evaluation per call; the adapter counts rows.
    counted = Counted(benchmark("sphere", 4))
    res = DifferentialEvolution(popsize=5, maxiter=10, tol=0.0).solve(counted, rng=0)
    _honest(res, counted)
    assert res.nfev == 20 * 11 and res.nit == 10 and res.history_nfev[[0, -1]].tolist() == [1, 220]
    assert res.initial_swarm.shape == (20, 4)


def test_cmaes_nfev_is_what_the_problem_saw():
    counted = Counted(benchmark("rastrigin", 6))
    res = CMAES(popsize=12, iterations=15).solve(counted, rng=0)
    _honest(res, counted)
    assert res.nfev == 12 * 15 and res.nit == 15
    assert res.message == "maximum number of iterations reached" and not res.success


def test_nelder_mead_history_is_evaluation_exact():
    # The driver's history: one point per improving evaluation and one at the last; the
    # best value after every evaluation (what it was before the driver) is its step function.
    counted = Counted(benchmark("sphere", 3, 1))
    values = []

    class Logged:
        name, dim, lower, upper = counted.name, counted.dim, counted.lower, counted.upper

        def evaluate(self, X):
            f = counted.evaluate(X)
            values.extend(f.tolist())
            return f

    res = NelderMead(maxiter=30).solve(Logged(), rng=0)
    _honest(res, counted)
    dense = np.minimum.accumulate(values)
    at = np.searchsorted(res.history_nfev, np.arange(1, res.nfev + 1), side="right") - 1
    np.testing.assert_array_equal(res.history[at], dense)
    assert res.history_nfev.tolist()[:2] == [1, 2] and res.history_nfev[-1] == res.nfev == 62
    assert res.nit == 30 and not res.success


def test_budget_below_one_population_is_refused():
    problem = benchmark("sphere", 5)
    with pytest.raises(InputError, match=r"^de: max_nfev: must be >= the population of 75"):
        DifferentialEvolution(max_nfev=50).solve(problem, rng=0)
    with pytest.raises(InputError, match=r"^cmaes: max_nfev: must be >= the population of 8"):
        CMAES(max_nfev=5).solve(problem, rng=0)


# --------------------------------------------------------------------------- target
@pytest.mark.parametrize("name", BASELINES)
def test_target_stops_with_success(name):
    problem = benchmark("sphere", 2, 1)
    full = make_solver(name).solve(problem, rng=5)
    res = make_solver(name, target=100.0).solve(problem, rng=5)
    assert res.success and res.message == "target 100 reached"
    assert res.fun <= 100.0 and res.nfev < full.nfev
    missed = make_solver(name, target=-1.0, **SMALL[name]).solve(problem, rng=5)
    assert not missed.success and missed.message.startswith("target -1 not reached")


# --------------------------------------------------------------------------- non-finite
class _Holes:
    """The sphere with NaN and -inf where x[0] < 0 (a non-finite value ranks worst)."""

    def __init__(self, dim: int, everywhere: bool = False) -> None:
        self._f = benchmark("sphere", dim, 1)
        self.name, self.dim = "holes", dim
        self.lower, self.upper = self._f.lower, self._f.upper
        self.everywhere = everywhere

    def evaluate(self, X):
        f = self._f.evaluate(X)
        bad = np.ones(len(f), bool) if self.everywhere else X[:, 0] < 0
        return np.where(bad, np.where(X[:, 1] < 0, np.nan, -np.inf), f)


@pytest.mark.parametrize("name", BASELINES)
def test_non_finite_values_rank_worst(name):
    counted = Counted(_Holes(3))
    res = make_solver(name, **SMALL[name]).solve(counted, rng=1)
    check_result(res, counted.seen)
    assert math.isfinite(res.fun) and res.x[0] >= 0
    assert np.all(np.isfinite(res.history[np.isfinite(res.history)]))
    assert not np.any(np.isnan(res.history))

    nothing = make_solver(name, **SMALL[name]).solve(_Holes(3, everywhere=True), rng=1)
    assert nothing.fun == math.inf and not nothing.success
    assert nothing.message == "no finite objective value found"


# --------------------------------------------------------------------------- cma hygiene
def test_cmaes_is_silent_writes_nothing_and_keeps_the_global_generator(
    tmp_path, monkeypatch, capfd
):
    monkeypatch.chdir(tmp_path)
    np.random.seed(123)  # noqa: NPY002 - the caller's global state, which cma must not move
    before = np.random.get_state()[1].copy()  # noqa: NPY002
    CMAES(iterations=30).solve(benchmark("rastrigin", 4), rng=0)
    np.testing.assert_array_equal(np.random.get_state()[1], before)  # noqa: NPY002
    out, err = capfd.readouterr()
    assert out == "" and err == ""
    assert list(tmp_path.iterdir()) == []


def test_cmaes_without_cma_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "cma", None)  # import cma raises ImportError
    with pytest.raises(InputError, match=r"pip install 'swarmpath\[baselines\]'"):
        CMAES().solve(benchmark("sphere", 2), rng=0)


# --------------------------------------------------------------------------- parameters
@pytest.mark.parametrize(
    "name, params, match",
    [
        ("random-search", {"particles": 0}, "random-search: particles: must be >= 1, got 0"),
        ("random-search", {"iterations": 2.5}, "random-search: iterations: must be an integer"),
        ("random-search", {"max_nfev": 10}, "random-search: max_nfev: must be >= 20, got 10"),
        ("random-search", {"target": math.nan}, "random-search: target: must be finite"),
        ("de", {"strategy": "best3bin"}, "de: strategy: must be one of best1bin"),
        ("de", {"mutation": 2.0}, r"de: mutation: must lie in \[0, 2\), got 2.0"),
        ("de", {"mutation": (0.9, 0.5)}, "de: mutation: must be a pair .* low <= high"),
        ("de", {"mutation": (0.5, 2.5)}, r"de: mutation: must lie in \[0, 2\)"),
        ("de", {"mutation": "big"}, "de: mutation: must be a number"),
        ("de", {"recombination": 1.5}, "de: recombination: must be <= 1"),
        ("de", {"popsize": 0}, "de: popsize: must be >= 1"),
        ("de", {"maxiter": True}, "de: maxiter: must be an integer"),
        ("de", {"tol": -1.0}, "de: tol: must be >= 0"),
        ("de", {"init": "grid"}, "de: init: must be one of latinhypercube"),
        ("de", {"polish": 1}, "de: polish: must be true or false"),
        ("de", {"seed": 3}, "solver 'de': unknown parameter 'seed'"),
        ("cmaes", {"sigma0": 0.0}, "cmaes: sigma0: must be > 0, got 0.0"),
        ("cmaes", {"sigma0": 2.0}, "cmaes: sigma0: must be <= 1"),
        ("cmaes", {"popsize": 1}, "cmaes: popsize: must be >= 2"),
        ("cmaes", {"iterations": 0}, "cmaes: iterations: must be >= 1"),
        ("cmaes", {"start": "corner"}, "cmaes: start: must be one of center, random"),
        ("cmaes", {"options": {}}, "solver 'cmaes': unknown parameter 'options'"),
        ("nelder-mead", {"start": "corner"}, "nelder-mead: start: must be one of center"),
        ("nelder-mead", {"max_nfev": 0}, "nelder-mead: max_nfev: must be >= 1"),
        ("nelder-mead", {"xatol": -1e-3}, "nelder-mead: xatol: must be >= 0"),
        ("nelder-mead", {"initial_step": 0}, "nelder-mead: initial_step: must be > 0"),
        ("nelder-mead", {"adaptive": "yes"}, "nelder-mead: adaptive: must be true or false"),
    ],
)
def test_bad_parameters_raise_one_line(name, params, match):
    with pytest.raises(InputError, match=match) as info:
        make_solver(name, **params)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("name", BASELINES)
def test_params_round_trip_and_frozen(name):
    solver = make_solver(name, **SMALL[name])
    assert make_solver(name, **solver.params()) == solver
    with pytest.raises(AttributeError):
        solver.target = 1.0  # type: ignore[misc]


def test_mutation_pair_is_stored_as_a_tuple():
    assert DifferentialEvolution(mutation=[0.4, 0.9]).mutation == (0.4, 0.9)
