"""Stepping the swarms: ask/tell is solve, a callback stops a run on a prefix, the stall rule."""

from __future__ import annotations

import numpy as np
import pytest

from planners import (
    PSO,
    STOPPED_BY_CALLBACK,
    VPSO,
    InputError,
    MaxEvaluations,
    MaxIterations,
    Stall,
    Target,
    Termination,
    capabilities,
    make_solver,
)
from scenarios import benchmark

SWARMS = [PSO, VPSO]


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


def _same(a, b):
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.history, b.history)
    np.testing.assert_array_equal(a.history_nfev, b.history_nfev)
    np.testing.assert_array_equal(a.population, b.population)
    np.testing.assert_array_equal(a.population_fun, b.population_fun)
    np.testing.assert_array_equal(a.initial_swarm, b.initial_swarm)
    assert (a.fun, a.nfev, a.nit, a.success, a.message, a.seed) == (
        b.fun,
        b.nfev,
        b.nit,
        b.success,
        b.message,
        b.seed,
    )


def _prefix(full, stopped, k):
    """``stopped`` is ``full`` cut after iteration ``k``."""
    n = full.nfev // (full.nit + 1)
    assert stopped.nit == k and stopped.nfev == n * (k + 1)
    history, axis = _cut(full, stopped.nfev)
    np.testing.assert_array_equal(stopped.history, history)
    np.testing.assert_array_equal(stopped.history_nfev, axis)
    np.testing.assert_array_equal(stopped.initial_swarm, full.initial_swarm)


@pytest.mark.parametrize("cls", SWARMS)
@pytest.mark.parametrize("boundary", ["reflect", "absorb", "clip"])
@pytest.mark.parametrize("target", [None, 5.0])
def test_ask_tell_is_solve_bit_for_bit(cls, boundary, target):
    f = benchmark("rastrigin", 6, 1)
    solver = cls(particles=9, iterations=60, boundary=boundary, target=target)
    run = solver.start(f, rng=4)
    asked = 0
    while not run.finished:
        X = run.ask()
        assert X.shape == (9, 6) and not X.flags.writeable
        run.tell(X, f.evaluate(X))
        asked += 1
    res = run.result()
    _same(res, solver.solve(f, rng=4))
    assert asked == res.nit + 1  # the initial swarm, then one batch per iteration


@pytest.mark.parametrize("cls", SWARMS)
def test_batched_ask_tell_is_solve_many(cls):
    f = benchmark("sphere", 4, 1)
    solver = cls(particles=7, iterations=40, target=1.0)
    seeds = [3, 4, 5]
    run = solver.start_many(f, seeds)
    while not run.finished:
        X = run.ask()
        assert X.shape == (3, 7, 4)
        run.tell(X.copy(), f.evaluate(X.reshape(-1, 4)).reshape(3, 7))  # a copy of X is fine
    for seed, res, again in zip(seeds, run.results(), solver.solve_many(f, seeds), strict=True):
        _same(res, again)
        _same(res, solver.solve(f, rng=seed))


def test_ask_tell_protocol_errors():
    f = benchmark("sphere", 3)
    run = PSO(particles=4, iterations=2).start(f, rng=0)
    with pytest.raises(RuntimeError, match="tell.*without ask"):
        run.tell(np.zeros((4, 3)), np.zeros(4))
    with pytest.raises(RuntimeError, match="no values told"):
        run.result()
    X = run.ask()
    assert run.ask() is X  # asking again gives the same positions
    with pytest.raises(ValueError, match="shape"):
        run.tell(X, np.zeros(5))
    with pytest.raises(ValueError, match="shape"):
        run.tell(np.zeros((5, 3)), np.zeros(5))
    run.tell(X, f.evaluate(X))
    mid = run.result()  # a run may be read before it ends
    assert mid.nit == 0 and not mid.success and "stopped by the caller" in mid.message
    while not run.finished:
        X = run.ask()
        run.tell(X, [np.nan] * 4)  # any sequence; non-finite values rank worst
    assert run.result().nit == 2 and run.result().fun == mid.fun
    with pytest.raises(RuntimeError, match="over"):
        run.ask()
    with pytest.raises(RuntimeError, match="results"):
        PSO().start_many(f, [1, 2]).result()
    with pytest.raises(InputError, match="seed"):
        PSO().start_many(f, [])


@pytest.mark.parametrize("cls", SWARMS)
@pytest.mark.parametrize("k", [1, 7, 30])
def test_callback_stop_at_k_is_the_prefix(cls, k):
    f = benchmark("rastrigin", 5, 2)
    solver = cls(particles=8, iterations=30)
    seen = []
    full = solver.solve(f, rng=9, callback=lambda r: seen.append(r) and False)
    assert [r.nit for r in seen] == list(range(1, 31))
    for r in seen:  # the intermediate results are the run's own bests
        assert r.fun == _best_at(full, r.nfev) and r.nfev == 8 * (r.nit + 1)
        assert r.run == 0 and r.x.shape == (5,)
    stopped = solver.solve(f, rng=9, callback=lambda r: r.nit == k)
    _prefix(full, stopped, k)
    np.testing.assert_array_equal(stopped.x, seen[k - 1].x)
    assert stopped.fun == seen[k - 1].fun
    if k < 30:
        assert not stopped.success and stopped.message == STOPPED_BY_CALLBACK


def test_callback_stop_iteration_and_truthy_values_stop():
    f = benchmark("sphere", 3)

    def stop(r):
        if r.nit == 4:
            raise StopIteration

    assert PSO(iterations=20).solve(f, rng=1, callback=stop).nit == 4
    assert PSO(iterations=20).solve(f, rng=1, callback=lambda r: np.bool_(r.nit == 5)).nit == 5
    assert PSO(iterations=20).solve(f, rng=1, callback=lambda r: None).nit == 20


def test_callback_in_a_batch_stops_one_run():
    f = benchmark("sphere", 4, 1)
    solver = VPSO(particles=6, iterations=25)
    calls = []

    def cb(r):
        calls.append((r.run, r.nit))
        return r.run == 1 and r.nit == 10

    batch = solver.solve_many(f, [1, 2, 3], callback=cb)
    _prefix(solver.solve(f, rng=2), batch[1], 10)
    assert batch[1].message == STOPPED_BY_CALLBACK
    _same(batch[0], solver.solve(f, rng=1))
    _same(batch[2], solver.solve(f, rng=3))
    assert calls[:3] == [(0, 1), (1, 1), (2, 1)]  # each run still going, in order
    assert (1, 11) not in calls and (0, 25) in calls


def test_callback_after_target_sees_the_last_iteration():
    f = benchmark("sphere", 3)
    seen = []
    res = PSO(particles=10, iterations=200, target=1.0).solve(f, rng=2, callback=seen.append)
    assert res.success and seen[-1].nit == res.nit and seen[-1].fun == res.fun


def _stall_stop(history, N, tol):
    """The first iteration the stall rule stops at, read from a full run's history."""
    for t in range(N, history.size):
        if history[t] >= history[t - N] - tol:
            return t
    return None


@pytest.mark.parametrize("cls", SWARMS)
@pytest.mark.parametrize(("N", "tol"), [(3, 0.0), (10, 1e-3), (5, 1.0)])
def test_stall_rule_stops_where_the_history_says(cls, N, tol):
    f = benchmark("rastrigin", 4, 1)
    full = cls(particles=6, iterations=300).solve(f, rng=5)
    k = _stall_stop(_best_at(full, 6 * np.arange(1, full.nit + 2)), N, tol)
    assert k is not None
    res = cls(particles=6, iterations=300, stall_iterations=N, stall_tol=tol).solve(f, rng=5)
    _prefix(full, res, k)
    assert res.success and f"over the last {N} iterations" in res.message


def test_stall_rule_on_a_flat_problem():
    class Flat:
        name, dim = "flat", 2
        lower, upper = np.zeros(2), np.ones(2)

        def evaluate(self, X):
            return np.ones(len(X))

    res = PSO(particles=5, iterations=100, stall_iterations=8).solve(Flat(), rng=0)
    assert res.nit == 8 and res.success and res.nfev == 5 * 9
    res = PSO(particles=5, iterations=100, stall_iterations=8, target=0.5).solve(Flat(), rng=0)
    assert res.nit == 8 and not res.success and res.message.startswith("target 0.5 not reached")


def test_stall_rule_is_data_and_validated():
    plain = PSO().params()
    assert "stall_iterations" not in plain and "stall_tol" not in plain  # old hashes kept
    rule = make_solver("vpso", stall_iterations=20, stall_tol=1e-6)
    assert rule.params()["stall_iterations"] == 20 and rule.params()["stall_tol"] == 1e-6
    assert make_solver("vpso", **rule.params()) == rule
    with pytest.raises(InputError, match="stall_iterations"):
        PSO(stall_iterations=0)
    with pytest.raises(InputError, match="stall_tol"):
        PSO(stall_tol=-1.0)


def test_swarms_declare_what_they_support():
    for cls in SWARMS:
        caps = capabilities(cls(particles=4))
        assert caps.callback and caps.ask_tell
        assert caps.termination == Termination((MaxIterations(1000),))
        ruled = cls(particles=4, target=0.5, stall_iterations=7, stall_tol=0.1, max_nfev=100)
        assert capabilities(ruled).termination.criteria == (
            Target(0.5),
            Stall(7, 0.1),
            MaxIterations(1000),
            MaxEvaluations(100),
        )


def test_the_polish_passes_the_callback_to_its_base():
    from planners import DifferentialEvolution, Polished
    from planners.paths import IpoptSettings

    f = benchmark("sphere", 3, 1)
    de = DifferentialEvolution(popsize=4, maxiter=10)
    solver = Polished(de, IpoptSettings(max_iter=10, rounds=1))
    assert capabilities(solver).callback and not capabilities(solver).ask_tell
    assert capabilities(solver).termination == capabilities(de).termination
    budgeted = Polished(PSO(max_nfev=500), IpoptSettings())
    assert capabilities(budgeted).termination.max_evaluations == 500
    # de has no solve_many: one solve per seed, each callback told its run's index
    runs = solver.solve_many(f, [1, 2], callback=lambda r: r.run == 1 and r.nit == 3)
    assert runs[0].nit == de.solve(f, rng=1).nit and STOPPED_BY_CALLBACK not in runs[0].message
    assert runs[1].nit == 3 and STOPPED_BY_CALLBACK in runs[1].message

    class Plain:
        name = "plain"

        def solve(self, problem, *, rng=None):
            return de.solve(problem, rng=rng)

    with pytest.raises(InputError, match="takes no callback"):
        Polished(Plain(), IpoptSettings()).solve(f, rng=1, callback=print)


def test_the_readme_example_runs(capsys):
    from pathlib import Path

    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    section = readme[readme.index("### Stepping a solver") :]
    code = section[section.index("```python\n") + 10 : section.index("```\n", 20)]
    exec(compile(code, "README.md", "exec"), {})
    callback, stall = capsys.readouterr().out.splitlines()
    assert callback.endswith("stopped by callback") and float(callback.split()[1]) < 50.0
    assert " True best value improved by <= 1e-08 over the last 50 iterations" in stall


@pytest.mark.parametrize("cls", SWARMS)
def test_stall_rule_in_a_batch_is_the_single_run(cls):
    f = benchmark("griewank", 5, 1)
    solver = cls(particles=6, iterations=200, stall_iterations=6, stall_tol=1e-3, target=0.05)
    seeds = [0, 1, 2, 3]
    batch = solver.solve_many(f, seeds)
    assert len({r.nit for r in batch}) > 1  # the runs stop at different iterations
    for seed, res in zip(seeds, batch, strict=True):
        _same(res, solver.solve(f, rng=seed))


def test_stepping_docstring_examples():
    import doctest

    import planners._solver

    failures, tried = doctest.testmod(planners._solver)
    assert tried > 0 and failures == 0
