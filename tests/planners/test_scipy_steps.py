"""DE and Nelder-Mead on the one driver, against scipy called directly.

The reference is scipy itself (not a stored result, so the tests hold on another machine
and another scipy of our range): DE must hand the problem the very batches scipy's
``differential_evolution`` evaluates, Nelder-Mead's generator the very points scipy's
``minimize(method="Nelder-Mead")`` evaluates, bit for bit, with scipy's iteration count
and status. Then: stepping by hand equals ``solve``, ``solve_many``, the callback, and the
helper thread of a hand-stepped DE never outliving its run.
"""

from __future__ import annotations

import gc
import math
import threading
import warnings

import numpy as np
import pytest
import scipy
from hypothesis import given, settings
from hypothesis import strategies as st

from planners import DifferentialEvolution, InputError, NelderMead
from planners._de import DE_INITS, DE_STRATEGIES, _de_rng_keyword
from planners._nelder_mead import nelder_mead
from scenarios import benchmark


def _same(a, b) -> None:
    """Two results are the same run (everything but the wall time)."""
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.history, b.history)
    np.testing.assert_array_equal(a.history_nfev, b.history_nfev)
    np.testing.assert_array_equal(a.initial_swarm, b.initial_swarm)
    assert (a.fun, a.nfev, a.nit, a.success, a.message, a.seed, a.last_fun) == (
        b.fun,
        b.nfev,
        b.nit,
        b.success,
        b.message,
        b.seed,
        b.last_fun,
    )


class Logged:
    """A problem that records every row it evaluates, in order."""

    def __init__(self, base) -> None:
        self.base, self.rows = base, []
        self.name, self.dim, self.lower, self.upper = base.name, base.dim, base.lower, base.upper

    def evaluate(self, X):
        self.rows.extend(np.array(X, dtype=float))
        return self.base.evaluate(X)


class Terraced:
    """A random quadratic, floored to a coarse grid (many ties: scipy's sorts decide them),
    with NaN in part of the box (ranked +inf)."""

    def __init__(self, rng: np.random.Generator, dim: int) -> None:
        self.name, self.dim = "terraced", dim
        self.lower = rng.uniform(-5.0, 0.0, dim)
        self.upper = self.lower + rng.uniform(0.5, 6.0, dim)
        self.c = rng.uniform(self.lower, self.upper)
        self.step = float(rng.choice([0.0, 0.01, 0.5]))
        self.hole = float(rng.uniform(0.6, 1.0))

    def evaluate(self, X):
        f = ((X - self.c) ** 2).sum(axis=1)
        if self.step:
            f = np.floor(f / self.step) * self.step
        frac = (X[:, 0] - self.lower[0]) / (self.upper[0] - self.lower[0])
        return np.where(frac > self.hole, np.nan, f)


def _finite(v) -> float:
    v = float(v)
    return v if math.isfinite(v) else math.inf


# --------------------------------------------------------------------------- Nelder-Mead
def _scipy_nm(problem, x0, options):
    """scipy's Nelder-Mead on ``problem`` from ``x0``: (its result, the points it evaluated)."""
    from scipy.optimize import Bounds, minimize

    points = []

    def f(x):
        points.append(np.array(x))
        return _finite(problem.evaluate(x[None, :])[0])

    with warnings.catch_warnings():  # scipy's inf - inf in its convergence test
        warnings.simplefilter("ignore", RuntimeWarning)
        res = minimize(
            f,
            x0,
            method="Nelder-Mead",
            bounds=Bounds(problem.lower, problem.upper),
            options=options,
        )
    return res, points


def _generator_nm(problem, x0, options):
    """:func:`nelder_mead` on ``problem``: (status, nit, the points it asked for)."""

    class Progress:
        nit = 0

    maxiter, maxfev = options.get("maxiter"), options.get("maxfev")
    if maxiter is None and maxfev is None:
        maxiter = maxfev = 200 * x0.size
    steps = nelder_mead(
        Progress,
        x0,
        problem.lower,
        problem.upper,
        simplex=options.get("initial_simplex"),
        adaptive=options.get("adaptive", False),
        xatol=options.get("xatol", 1e-4),
        fatol=options.get("fatol", 1e-4),
        maxiter=np.inf if maxiter is None else maxiter,
        maxfev=np.inf if maxfev is None else maxfev,
    )
    points, x = [], next(steps)
    try:
        while True:
            while x is None:
                x = next(steps)
            points.append(x)
            x = steps.send(_finite(problem.evaluate(x[None, :])[0]))
    except StopIteration as end:
        return end.value, Progress.nit, points


def _random_nm_case(seed: int):
    """A random problem, start and options (budgets, adaptive, initial simplex, tolerances)."""
    rng = np.random.default_rng(seed)
    dim = int(rng.integers(1, 7))
    problem = Terraced(rng, dim)
    span = problem.upper - problem.lower
    x0 = problem.lower + rng.choice([0.0, 0.5, 0.999, 1.0, -1.0]) * span  # faces, centre
    x0 = np.where(x0 < problem.lower, rng.uniform(problem.lower, problem.upper), x0)
    options = {"adaptive": bool(rng.integers(2))}
    kind = int(rng.integers(4))
    if kind == 1:
        options["maxiter"] = int(rng.integers(1, 80))
    elif kind == 2:
        options["maxfev"] = int(rng.integers(1, 200))
    elif kind == 3:
        options["maxiter"], options["maxfev"] = int(rng.integers(1, 80)), int(rng.integers(1, 200))
    if rng.integers(3) == 0:  # a simplex of its own, partly outside the box
        options["initial_simplex"] = rng.uniform(
            problem.lower - 0.3 * span, problem.upper + 0.3 * span, (dim + 1, dim)
        )
    if rng.integers(2):
        options["xatol"], options["fatol"] = 10.0 ** rng.uniform(-8, -1, 2)
    return problem, x0, options


# The generator is scipy >= 1.13's loop; scipy 1.11 (checked) does not yet reflect an initial
# simplex that sticks out above the box into it (it only clips): there the cases where that
# reflection moves a vertex are left out.
REFLECTS = tuple(int(p) for p in scipy.__version__.split(".")[:2]) >= (1, 13)


def _sticks_out(problem, x0, options) -> bool:
    """Whether the initial simplex (before scipy's reflection) has a vertex above the box."""
    sim = options.get("initial_simplex")
    if sim is None:
        sim = np.tile(x0, (x0.size + 1, 1))
        sim[1:] = np.where(np.diag(x0) != 0, 1.05 * np.diag(x0), 0.00025)
        sim[1:] = np.where(np.eye(x0.size, dtype=bool), sim[1:], x0)
    return bool((sim > problem.upper).any())


def _check_nm(seed: int) -> bool:
    """Compare the generator with scipy on case ``seed``; False if left out (see REFLECTS)."""
    problem, x0, options = _random_nm_case(seed)
    if not REFLECTS and _sticks_out(problem, x0, options):
        return False
    res, expected = _scipy_nm(problem, x0, options)
    status, nit, points = _generator_nm(problem, x0, options)
    assert (status, nit) == (res.status, res.nit), seed
    assert len(points) == len(expected) == res.nfev, seed
    np.testing.assert_array_equal(np.array(points), np.array(expected), err_msg=str(seed))
    return True


def test_nelder_mead_generator_is_scipy_step_for_step():
    """300 random problems, starts and options: the same points as scipy, bit for bit."""
    compared = sum(_check_nm(seed) for seed in range(300))
    assert compared >= (300 if REFLECTS else 100)  # 120 of 300 on scipy 1.11.1


@settings(max_examples=60, deadline=None)
@given(st.integers(min_value=300, max_value=2**32 - 1))
def test_nelder_mead_generator_property(seed):
    _check_nm(seed)


@pytest.mark.parametrize(
    "params",
    [
        {},
        {"start": "random"},
        {"initial_step": 0.3, "adaptive": True},
        {"maxiter": 25},
        {"max_nfev": 47},
        {"maxiter": 30, "max_nfev": 45},
        {"xatol": 1e-3, "fatol": 1e-3},
    ],
    ids=str,
)
def test_nelder_mead_result_is_scipys(params):
    """The result: scipy's count, iterations and status; its best evaluated point."""
    problem = benchmark("rosenbrock", 4, 1)
    solver = NelderMead(**params)
    logged = Logged(problem)
    res = solver.solve(logged, rng=7)
    x0 = np.array(logged.rows[0])  # the start is the simplex's first vertex
    options = {"maxiter": solver.maxiter, "maxfev": solver.max_nfev, "adaptive": solver.adaptive}
    options.update(xatol=solver.xatol, fatol=solver.fatol)
    if solver.initial_step is not None:
        options["initial_simplex"] = solver._simplex(x0, problem.lower, problem.upper)
    ref, points = _scipy_nm(problem, x0, options)
    np.testing.assert_array_equal(np.array(logged.rows), np.array(points))
    values = [_finite(v) for v in problem.evaluate(np.array(points))]
    assert (res.nfev, res.nit, res.success) == (ref.nfev, ref.nit, ref.status == 0)
    # (scipy's own fun is its final simplex's best: a point evaluated in an iteration cut
    # by maxfev may be better and not in it)
    assert res.fun == min(values) <= ref.fun
    np.testing.assert_array_equal(res.x, points[int(np.argmin(values))])
    np.testing.assert_array_equal(res.initial_swarm, points[:1])  # the driver's first batch
    reason = {0: "Optimization terminated successfully.", 1: "evaluations", 2: "iterations"}
    assert reason[ref.status] in res.message


def test_nelder_mead_callback_and_target_at_scipys_iterations():
    """The callback is called where scipy calls its own (after each iteration), and a
    target stops the run after the iteration that reached it, as a scipy callback would."""
    problem = benchmark("sphere", 3, 1)
    x0 = problem.lower + 0.5 * (problem.upper - problem.lower)
    ours = []
    res = NelderMead(maxiter=40).solve(problem, rng=0, callback=ours.append)
    theirs = []
    ref, _ = _scipy_nm(problem, x0, {"maxiter": 40})
    from scipy.optimize import Bounds, minimize

    minimize(
        lambda x: _finite(problem.evaluate(x[None, :])[0]),
        x0,
        method="Nelder-Mead",
        bounds=Bounds(problem.lower, problem.upper),
        callback=lambda intermediate_result: theirs.append(intermediate_result.fun),
        options={"maxiter": 40},
    )
    assert len(ours) == len(theirs) == ref.nit - 1 == res.nit - 1
    assert [r.fun for r in ours] == theirs  # scipy's best vertex is the best so far
    assert [r.nit for r in ours] == list(range(2, res.nit + 1))

    target = theirs[10]
    hit = NelderMead(maxiter=40, target=target).solve(problem, rng=0)
    assert hit.success and hit.nit == 12 and hit.nfev == ours[10].nfev
    assert hit.message == f"target {target:g} reached"


# --------------------------------------------------------------------------- DE
def _scipy_de(solver: DifferentialEvolution, problem, seed: int, gens: int):
    """scipy's DE with the solver's options: (its result, the batches it evaluated)."""
    from scipy.optimize import differential_evolution

    batches = []

    def f(x):
        X = x.T if x.ndim == 2 else x[None, :]  # scipy < 1.15 polishes point by point
        batches.append(np.array(X))
        v = np.asarray(problem.evaluate(X), dtype=float)
        return np.where(np.isfinite(v), v, np.inf)

    res = differential_evolution(
        f,
        list(zip(problem.lower, problem.upper, strict=True)),
        strategy=solver.strategy,
        maxiter=gens,
        popsize=solver.popsize,
        tol=solver.tol,
        atol=solver.atol,
        mutation=solver.mutation,
        recombination=solver.recombination,
        polish=solver.polish,
        init=solver.init,
        updating="deferred",
        vectorized=True,
        **{_de_rng_keyword(): np.random.default_rng(seed)},
    )
    return res, batches


DE_CASES = [{"strategy": s} for s in DE_STRATEGIES]
DE_CASES += [{"init": i, "strategy": "rand1exp"} for i in DE_INITS]
DE_CASES += [
    {"mutation": 0.6},
    {"mutation": (0.2, 1.5), "recombination": 0.95},
    {"polish": True},
    {"polish": True, "maxiter": 4},
    {"max_nfev": 200},
    {"max_nfev": 20},  # one population of 15 only: no generation
    {"max_nfev": 20, "polish": True},  # and a polish of the 5 evaluations left
    {"tol": 0.2},
    {"tol": 0.0, "atol": 5.0},
]


@pytest.mark.filterwarnings("ignore:invalid value:RuntimeWarning")  # scipy's polish: inf - inf
@pytest.mark.parametrize("params", DE_CASES, ids=str)
def test_de_evaluates_scipys_batches(params):
    """Every strategy, init, fixed and dithered mutation, the polish, a cut by max_nfev,
    tol and atol: the batches scipy evaluates, scipy's generations and status."""
    solver = DifferentialEvolution(**{"popsize": 5, "maxiter": 25, **params})
    problem = Terraced(np.random.default_rng(len(str(params))), 3)
    logged = Logged(problem)
    res = solver.solve(logged, rng=11)
    gens = solver._generations(problem, solver.population(3))
    ref, batches = _scipy_de(solver, problem, 11, gens)
    np.testing.assert_array_equal(np.array(logged.rows), np.concatenate(batches))
    values = np.concatenate([_values(problem, b) for b in batches])
    assert res.nfev == values.size and res.fun == values.min()
    np.testing.assert_array_equal(res.x, np.concatenate(batches)[int(np.argmin(values))])
    members = solver.population(3)
    assert res.nit == sum(len(b) == members for b in batches) - 1 == ref.nit
    assert res.success == ref.success
    if ref.success:
        assert res.message == ref.message
    else:
        assert res.message.startswith("maximum number of")


def _values(problem, X):
    v = np.asarray(problem.evaluate(X), dtype=float)
    return np.where(np.isfinite(v), v, np.inf)


# --------------------------------------------------------------------------- stepping
def _by_hand(driven, problem):
    while not driven.finished:
        X = driven.ask()
        driven.tell(X, problem.evaluate(X))
    return driven.result()


@pytest.mark.parametrize(
    "params",
    [{}, {"polish": True, "maxiter": 6}, {"max_nfev": 330, "polish": True}, {"target": 5.0}],
    ids=str,
)
def test_de_stepped_by_hand_is_solve(params):
    problem = benchmark("rastrigin", 3, 1)
    solver = DifferentialEvolution(**{"popsize": 6, "maxiter": 30, **params})
    before = threading.active_count()
    run = solver.start(problem, rng=2)
    assert run.ask().shape == (18, 3)  # the initial population
    _same(_by_hand(run, problem), solver.solve(problem, rng=2))
    assert threading.active_count() == before  # the thread ended with the run


@pytest.mark.parametrize("params", [{}, {"start": "random", "max_nfev": 77}, {"target": 50.0}])
def test_nelder_mead_stepped_by_hand_is_solve(params):
    problem = benchmark("rastrigin", 4, 1)
    solver = NelderMead(**params)
    driven = solver.ask_tell(problem, rng=3)
    assert driven.ask().shape == (1, 4)
    _same(_by_hand(driven, problem), solver.solve(problem, rng=3))


def test_values_told_by_hand_drive_the_run():
    """The run follows the values told, not the problem it was started on: told another
    shifted sphere's values (the same box), a DE is that sphere's DE."""
    started, told = benchmark("sphere", 3, 1), benchmark("sphere", 3, 2)
    np.testing.assert_array_equal(started.lower, told.lower)
    solver = DifferentialEvolution(popsize=5, maxiter=12)
    run = solver.start(started, rng=4)
    by_hand = _by_hand(run, told)
    ref = solver.solve(told, rng=4)
    assert started.name != told.name and by_hand.problem == started.name
    assert (by_hand.fun, by_hand.nfev, by_hand.nit) == (ref.fun, ref.nfev, ref.nit)


@pytest.mark.parametrize("solver", [DifferentialEvolution(popsize=5, maxiter=15), NelderMead()])
def test_solve_many_is_solve_per_seed(solver):
    problem = benchmark("rosenbrock", 3, 1)
    seeds = [0, 1, 2]
    batch = solver.solve_many(problem, seeds, callback=lambda r: r.run == 1 and r.nit >= 4)
    _same(batch[0], solver.solve(problem, rng=0))
    _same(batch[2], solver.solve(problem, rng=2))
    assert batch[1].message == "stopped by callback" and batch[1].nit == 4


@pytest.mark.parametrize("solver", [DifferentialEvolution(popsize=5), NelderMead()])
@pytest.mark.parametrize("how", ["true", "stopiteration"])
def test_callback_stops_after_its_iteration(solver, how):
    problem = benchmark("rastrigin", 3, 1)

    def stop(r):
        if r.nit >= 6:
            if how == "true":
                return True
            raise StopIteration

    res = solver.solve(problem, rng=1, callback=stop)
    assert (res.nit, res.success, res.message) == (6, False, "stopped by callback")


# --------------------------------------------------------------------------- threads
def test_an_abandoned_run_stops_its_thread():
    problem = benchmark("sphere", 4, 1)
    before = threading.active_count()

    def abandon():
        run = DifferentialEvolution(popsize=5).start(problem, rng=0)
        run.tell(run.ask(), problem.evaluate(run.ask()))
        assert threading.active_count() == before + 1
        raise KeyboardInterrupt  # Ctrl-C in the caller's loop: the run is dropped

    with pytest.raises(KeyboardInterrupt):
        abandon()
    gc.collect()
    assert threading.active_count() == before


def test_a_run_stopped_by_its_callback_stops_its_thread():
    problem = benchmark("sphere", 4, 1)
    before = threading.active_count()
    run = DifferentialEvolution(popsize=5).start(problem, rng=0)
    run._callback = lambda r: r.nit >= 3  # (start() takes no callback: set as solve would)
    res = _by_hand(run, problem)
    assert res.nit == 3 and res.message == "stopped by callback"
    assert threading.active_count() == before


def test_bad_input_is_one_line_and_starts_no_thread():
    before = threading.active_count()
    cases = [
        (
            lambda: DifferentialEvolution(popsize=5, max_nfev=19).start(benchmark("sphere", 4)),
            r"^de: max_nfev: must be >= the population of 20 on sphere-4d, got 19$",
        ),
        (lambda: NelderMead(initial_step=-1), r"^nelder-mead: initial_step: must be > 0, got -1"),
        (lambda: NelderMead().solve(benchmark("sphere", 2), rng=-3), r"^rng must be a seed"),
        (lambda: DifferentialEvolution(strategy="best9bin"), r"^de: strategy: must be one of"),
    ]
    for build, message in cases:
        with pytest.raises(InputError, match=message) as error:
            build()
        assert "\n" not in str(error.value)
    assert threading.active_count() == before


@pytest.mark.parametrize("how", ["target", "callback"])
def test_a_de_run_stopped_early_is_not_polished(how):
    """The driver stops a run where its target or callback says (scipy would still
    polish after a callback's stop): no evaluation after that generation."""
    problem = benchmark("sphere", 3, 1)
    members = DifferentialEvolution(popsize=5).population(3)
    if how == "target":
        solver, callback = DifferentialEvolution(popsize=5, polish=True, target=50.0), None
    else:
        solver, callback = DifferentialEvolution(popsize=5, polish=True), lambda r: r.nit >= 5
    res = solver.solve(problem, rng=0, callback=callback)
    assert res.nfev == members * (res.nit + 1)  # whole generations: no polish point
    if how == "target":
        assert res.success and res.fun <= 50.0 and res.message == "target 50 reached"
    else:
        assert res.nit == 5 and res.message == "stopped by callback"
    unpolished = DifferentialEvolution(popsize=5, maxiter=res.nit, polish=False)
    np.testing.assert_array_equal(unpolished.solve(problem, rng=0).x, res.x)
