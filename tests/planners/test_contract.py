"""The solver contract, for every registered solver and a user's own: a seed replays the
run, ``solve_many`` is ``solve`` per seed, ``nfev`` is what the problem evaluated and the
history's evaluation axis ends there; a solver that declares ``supports_callback`` calls it
after every iteration, and a callback that stops it at iteration k gives the prefix of the
full run; a result's ``fun`` is the value of its ``x`` (``check_fun``), for every shipped
solver on a function, a BBOB problem and a path, and a result that lies is refused."""

from __future__ import annotations

import dataclasses
import re
import time

import numpy as np
import pytest

import planners
from planners import (
    FUN_RTOL,
    STOPPED_BY_CALLBACK,
    Counted,
    InputError,
    OptimizeResult,
    capabilities,
    check_fun,
    check_problem,
    check_result,
    fun_tolerance,
    resolve_rng,
    solve_checked,
)
from planners.paths import IpoptSettings
from scenarios import SplinePathProblem, bbob_problem, benchmark, load_scenario


class UserSampler:
    """A user's solver: three batches of five uniform points (a name and solve, no more)."""

    name = "user-sampler"

    def solve(self, problem, *, rng=None):
        gen, seed = resolve_rng(rng)
        lower, upper = check_problem(problem)
        t0, best, x, history = time.perf_counter(), np.inf, lower, []
        for _ in range(3):
            X = lower + gen.random((5, lower.size)) * (upper - lower)
            f = np.asarray(problem.evaluate(X), dtype=float)
            if f.min() < best:
                best, x = float(f.min()), X[np.argmin(f)]
            history.append(best)
        return OptimizeResult(
            x=x, fun=best, nfev=15, nit=3, history=history, history_nfev=[5, 10, 15],
            wall_time_s=time.perf_counter() - t0, solver=self.name, problem=problem.name,
            success=False, message="three batches done", seed=seed,
        )  # fmt: skip


# Small budgets, by parameter name, so that every case takes well under a second.
SMALL = {
    "particles": 6,
    "iterations": 4,
    "maxiter": 4,
    "popsize": 3,
    "max_iter": 30,  # IPOPT's iterations
    "rounds": 1,
    "routes": 1,
    "k": 2,
}
USER = "user"
# PRM* plans in a thread of its own: not reproducible from a seed, by OMPL's design.
NAMES = [n for n in planners.solver_names() if n != "ompl-prmstar"]
PATH_ONLY = {n for n in NAMES if n.startswith(("graph", "ompl-"))}  # need a scene
CASES = [(n, "sphere") for n in [*NAMES, USER] if n not in PATH_ONLY]
CASES += [(n, "path") for n in NAMES if "+ipopt" in n or n in PATH_ONLY]


def _build(name: str):
    if name == USER:
        return UserSampler()
    small = {p.name: SMALL[p.name] for p in planners.solver_parameters(name) if p.name in SMALL}
    return planners.make_solver(name, **small)


@pytest.fixture(scope="module")
def problems():
    return {
        "sphere": benchmark("sphere", 4, 1),
        "path": SplinePathProblem(load_scenario("single-disk")),
    }


def _same(a: OptimizeResult, b: OptimizeResult) -> None:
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


def _axis_ok(res: OptimizeResult, problem) -> None:
    axis = res.history_nfev
    assert axis is not None and axis.shape == res.history.shape and axis.size >= 1
    assert np.all(np.diff(axis) >= 0) and axis[-1] == res.nfev
    assert axis[0] >= 1 or res.nfev == 0  # a sampling planner evaluates no fitness
    assert np.all(np.diff(res.history) <= 0)  # the best so far
    assert res.history[-1] == res.fun
    assert res.x.shape == (problem.dim,)
    assert np.all((res.x >= problem.lower) & (res.x <= problem.upper))


def test_every_baseline_is_registered():
    assert {"pso", "vpso", "pso+ipopt", "vpso+ipopt"} <= set(NAMES)
    assert {"random-search", "de", "cmaes", "nelder-mead"} <= set(NAMES)


@pytest.mark.parametrize("name, kind", CASES, ids=[f"{n}-{k}" for n, k in CASES])
def test_contract(name, kind, problems):
    solver, problem = _build(name), problems[kind]

    counted = Counted(problem)
    first = solver.solve(counted, rng=5)
    check_result(first, counted.seen, where=name)
    _axis_ok(first, problem)
    assert first.seed == 5 and first.problem == problem.name
    assert first.solver == solver.name

    _same(solver.solve(problem, rng=5), first)  # same seed, same run

    if hasattr(solver, "solve_many"):
        seeds = [5, 6, 7]
        counted = Counted(problem)
        batch = solver.solve_many(counted, seeds)
        own = sum(int(r.extra.get("polish_nfev", 0)) for r in batch)
        assert counted.seen == sum(r.nfev for r in batch) - own
        for seed, res in zip(seeds, batch, strict=True):
            check_result(res, where=name)
            _same(res, solver.solve(problem, rng=seed))


def test_the_built_in_solvers_declare_a_callback():
    stepped = {n for n in NAMES if capabilities(_build(n)).callback}
    assert {"pso", "vpso", "random-search", "de", "cmaes", "nelder-mead"} <= stepped
    assert {"pso+ipopt", "vpso+ipopt"} <= stepped  # the composite passes it to its base
    assert {n for n in NAMES if capabilities(_build(n)).ask_tell} >= {"pso", "vpso"}
    assert not capabilities(UserSampler()).callback  # declares nothing: supports nothing


def _best_at(res, nfev):
    """The run's best value so far after ``nfev`` evaluations (its history's step function)."""
    i = np.searchsorted(res.history_nfev, nfev, side="right") - 1
    return res.history[np.asarray(i)]


def _cut(res, nfev):
    """The run's history points up to ``nfev`` evaluations, with a last point at ``nfev``
    (what a run stopped there records)."""
    keep = res.history_nfev <= nfev
    h, e = res.history[keep], res.history_nfev[keep]
    if e[-1] < nfev:
        h, e = np.append(h, h[-1]), np.append(e, nfev)
    return h, e


def _base_part(res: OptimizeResult, nfev: int) -> np.ndarray:
    """The history points of the base solver up to ``nfev`` evaluations (a composite's
    polish adds a point after them)."""
    return res.history_nfev <= nfev


@pytest.mark.parametrize("name, kind", CASES, ids=[f"{n}-{k}" for n, k in CASES])
def test_callback_sees_each_iteration_and_stops_on_a_prefix(name, kind, problems):
    solver, problem = _build(name), problems[kind]
    if not capabilities(solver).callback:
        pytest.skip(f"{name} declares no callback")
    seen = []
    full = solver.solve(problem, rng=5, callback=seen.append)
    _same(full, solver.solve(problem, rng=5))  # a callback that never stops changes nothing
    assert len(seen) >= 2
    assert np.all(np.diff([r.nit for r in seen]) > 0) and seen[0].nit >= 1
    assert np.all(np.diff([r.nfev for r in seen]) > 0)
    assert np.all(np.diff([r.fun for r in seen]) <= 0)  # the best so far
    for r in seen:
        assert r.x.shape == (problem.dim,) and r.run == 0
        assert r.fun == _best_at(full, r.nfev)  # the run's best so far there

    k = seen[1]
    stopped = solver.solve(problem, rng=5, callback=lambda r: r.nit >= k.nit)
    assert STOPPED_BY_CALLBACK in stopped.message and not stopped.success
    assert stopped.nit == k.nit
    assert stopped.extra.get("base_fun", stopped.fun) == k.fun
    part = _base_part(stopped, k.nfev)
    history, axis = _cut(full, k.nfev)
    np.testing.assert_array_equal(stopped.history[part], history)
    np.testing.assert_array_equal(stopped.history_nfev[part], axis)
    if "base_fun" not in stopped.extra:
        assert part.all() and stopped.fun == k.fun
        np.testing.assert_array_equal(stopped.x, k.x)

    if hasattr(solver, "solve_many"):  # the callback stops one run of a batch
        batch = solver.solve_many(problem, [5, 6], callback=lambda r: r.run == 1 and r.nit >= 1)
        _same(batch[0], full)
        # (stopped at its first callback: nit 2 for Nelder-Mead, whose initial simplex is
        # scipy's iteration 1)
        assert STOPPED_BY_CALLBACK in batch[1].message and batch[1].nit == seen[0].nit


def test_user_solver_through_the_polish(problems):
    problem = problems["path"]
    solver = planners.Polished(UserSampler(), IpoptSettings(max_iter=30, rounds=1))
    assert solver.name == "user-sampler+ipopt"
    counted = Counted(problem)
    res = solver.solve(counted, rng=3)
    check_result(res, counted.seen, where=solver.name)
    _axis_ok(res, problem)
    assert res.extra["polish_nfev"] > 0 and res.history.size == 4  # three batches + polish
    assert res.fun <= res.extra["base_fun"]
    _same(solver.solve(problem, rng=3), res)
    batch = solver.solve_many(problem, [3, 4])  # the base has no solve_many: one run each
    _same(batch[0], res)
    _same(batch[1], solver.solve(problem, rng=4))


# ----------------------------------------------------------------------------- check_fun
SPHERE = benchmark("sphere", 4, 1)  # f_opt = 0 at its shifted x_opt


def _claim(x, fun, **more) -> OptimizeResult:
    """A result claiming ``fun`` at ``x`` (one evaluation, as a plugin might return)."""
    return OptimizeResult(
        x=x, fun=fun, nfev=1, nit=1, history=[fun], history_nfev=[1], wall_time_s=0.0,
        solver="claim", problem=SPHERE.name, success=True, message="", **more,
    )  # fmt: skip


def _value(x) -> float:
    return float(SPHERE.evaluate(np.asarray(x, dtype=float)[None])[0])


X1 = SPHERE.x_opt + 1.0  # sphere = 4 there
LIES = {
    # The adversarial run's case: -1e300 where the sphere is 0, stored as ok before.
    "-1e300 at the optimum": (SPHERE.x_opt, -1e300, "reports fun = -1.0000000000000001e+300"),
    "half the value": (X1, 2.0, "but its x evaluates to 4 "),
    "2 tolerances below": (X1, 4.0 - 2 * FUN_RTOL * 4.0, "evaluates to 4 "),
    "2 tolerances above": (X1, 4.0 + 2 * FUN_RTOL * 4.0, "evaluates to 4 "),
    "inf at a finite point": (X1, np.inf, "reports fun = inf but"),
    "-inf": (X1, -np.inf, "reports fun = -inf but"),
    "1e-8 below 0 at the optimum": (SPHERE.x_opt, -1e-8, "evaluates to 0 "),
    "NaN in x": (np.array([0.0, np.nan, 0.0, 0.0]), 0.0, "x[1] = nan is not a finite"),
    "x too long": (np.zeros(5), 0.0, "x has 5 numbers but the points of 'sphere-4d-i1' have 4"),
    "x of one number": (np.zeros(1), 0.0, "x has 1 numbers"),
    "x a matrix": (np.zeros((2, 4)), 0.0, "x must be one point (shape (dim,)), got shape (2, 4)"),
    "x outside the box": (
        np.array([0.0, 0.0, 100.5, 0.0]),
        0.0,
        "x[2] = 100.5 lies outside the bounds [-100, 100]",
    ),
}


@pytest.mark.parametrize("case", sorted(LIES))
def test_check_fun_refuses_a_fun_that_is_not_the_value_of_x(case):
    x, fun, says = LIES[case]
    with pytest.raises(InputError, match=re.escape(says)) as err:
        check_fun(_claim(x, fun), SPHERE, where="solver 'claim'")
    assert "\n" not in str(err.value) and str(err.value).startswith("solver 'claim': ")


def test_check_fun_accepts_within_the_tolerance_and_records_the_value():
    assert fun_tolerance(4.0) == 4e-9 and fun_tolerance(1e-30) == 1e-9 == FUN_RTOL
    assert fun_tolerance(-1e6) == 1e-3 and fun_tolerance(np.inf) == 0.0
    for fun in (4.0, 4.0 + 0.9 * FUN_RTOL * 4.0, 4.0 - 0.9 * FUN_RTOL * 4.0):
        res = check_fun(_claim(X1, fun), SPHERE)
        assert res.extra["fun_check"] == _value(X1) == 4.0  # one evaluation, recorded
        assert res.fun == fun and res.nfev == 1  # the run's own figures are kept
    at_opt = check_fun(_claim(SPHERE.x_opt, 5e-10), SPHERE)  # the absolute floor near 0
    assert at_opt.extra["fun_check"] == 0.0


def test_check_fun_counts_its_one_evaluation_outside_the_run():
    counted = Counted(SPHERE)
    res = check_fun(_claim(X1, 4.0), counted)  # through the problem, once
    assert counted.seen == 1 and res.nfev == 1


@dataclasses.dataclass(frozen=True)
class _Odd:
    """A sphere that is NaN in the half-space x0 > 0, with an optional false ``f_opt``."""

    f_opt: float | None = None
    name: str = "odd"
    dim: int = 2
    lower: np.ndarray = dataclasses.field(default_factory=lambda: np.full(2, -1.0))
    upper: np.ndarray = dataclasses.field(default_factory=lambda: np.full(2, 1.0))

    def evaluate(self, X):
        X = np.asarray(X, dtype=float)
        return np.where(X[:, 0] > 0, np.nan, (X**2).sum(axis=1))


def test_non_finite_values_count_as_inf_and_f_opt_is_a_floor():
    # NaN at x ranks worst, as planners.Recorded ranks it: a run that saw only NaN has inf.
    nan_point = np.array([0.5, 0.0])
    assert check_fun(_claim(nan_point, np.inf), _Odd()).extra["fun_check"] == np.inf
    with pytest.raises(InputError, match="reports fun = 0.25 but its x evaluates to inf"):
        check_fun(_claim(nan_point, 0.25), _Odd())
    # The value is the problem's, but below the optimum the problem says it knows.
    with pytest.raises(InputError, match="below the problem's known optimum f_opt = 1"):
        check_fun(_claim(np.array([-0.5, 0.0]), 0.25), _Odd(f_opt=1.0))
    assert check_fun(_claim(np.array([-0.5, 0.0]), 0.25), _Odd(f_opt=0.25 + 0.9e-9)).fun == 0.25


class _Broken(_Odd):
    def evaluate(self, X):
        raise ZeroDivisionError("inside the problem")


def test_a_problem_that_fails_at_the_check_and_a_fun_that_is_no_number_are_one_line():
    with pytest.raises(InputError, match="^c: evaluating its x failed: ZeroDivisionError: inside"):
        check_fun(_claim(np.zeros(2), 0.0), _Broken(), where="c")
    with pytest.raises(InputError, match="^c: fun must be a real number, got str"):
        check_fun(_claim(X1, "4"), SPHERE, where="c")


def test_an_answer_in_another_representation_is_checked_against_f_opt_only():
    polyline = np.array([[0.0, 0.0], [1.0, 1.0]])
    res = check_fun(_claim(X1, 1.5, solution=polyline), SPHERE)  # 1.5: the polyline's value
    assert res.extra["fun_check"] is None and "solution" in res.extra["fun_check_skipped"]
    with pytest.raises(InputError, match="below the problem's known optimum f_opt = 0"):
        check_fun(_claim(X1, -1e300, solution=polyline), SPHERE)
    with pytest.raises(InputError, match="x has 5 numbers"):  # x is still a point
        check_fun(_claim(np.zeros(5), 1.5, solution=polyline), SPHERE)
    accepted = _claim(X1, 1.5, solution=polyline, extra={"polish_accepted": True})
    with pytest.raises(InputError, match="evaluates to 4"):  # a polish's x is the answer
        check_fun(accepted, SPHERE)


def _shipped_cases() -> list[tuple[str, str]]:
    path_only = {n for n in planners.solver_names() if n.startswith(("graph", "ompl-"))}
    cases = [(n, k) for n in planners.solver_names() if n not in path_only for k in ("f", "bbob")]
    cases += [(n, "path") for n in planners.solver_names() if "+ipopt" in n or n in path_only]
    return cases + [("vpso+ipopt", "refined"), ("graph+ipopt", "refined")]


@pytest.mark.parametrize("name, kind", _shipped_cases(), ids=lambda v: str(v))
def test_no_shipped_solver_is_refused_by_the_fun_check(name, kind):
    """Every registered solver's result passes :func:`check_fun` on a function, a BBOB
    problem and a path; a refined polish's ``x`` (more splines) is checked on its finer
    problem; a sampling planner's polyline answer is recorded as not checkable."""
    problem = {
        "f": benchmark("rastrigin", 3, 2),
        "bbob": bbob_problem(8, 2, 1),  # Rosenbrock: f_opt is the instance's, not 0
        "path": SplinePathProblem(load_scenario("single-disk")),
        "refined": SplinePathProblem(load_scenario("single-disk")),
    }[kind]
    small = {p.name: SMALL[p.name] for p in planners.solver_parameters(name) if p.name in SMALL}
    if kind == "refined":
        small["segments"] = 10
    if name.startswith("ompl-"):  # a time budget (PRM* takes no iteration count)
        small = {"time_limit": 0.05}
    res = solve_checked(planners.make_solver(name, **small), problem, rng=4)
    check = res.extra["fun_check"]
    if res.solution is not None and res.extra.get("polish_accepted") is not True:
        assert check is None and res.extra["fun_check_skipped"]
    else:
        assert check == res.fun  # bit for bit: the value is the problem's, row by row
    if kind == "refined":  # checked on the problem of 10 splines its x belongs to
        assert res.extra["polish_accepted"] is True and res.x.size == 40 == 2 * problem.dim
