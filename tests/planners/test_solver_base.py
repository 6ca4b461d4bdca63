"""The one generic solve (planners/_solver.py:DrivenSolver), declared capabilities and the one
Budget: a solver writes ``begin`` and ``termination``; its configuration, fields and store
hashes are those of before the base (pinned from the commit before it)."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import pickle

import numpy as np
import pytest

from examples.ask_tell_solver import GaussianWalk
from planners import (
    CMAES,
    PSO,
    VPSO,
    Budget,
    DifferentialEvolution,
    DrivenSolver,
    InputError,
    MaxEvaluations,
    MaxIterations,
    NelderMead,
    PolishBudget,
    Polished,
    RandomSearch,
    Recorded,
    Stall,
    Target,
    Termination,
    capabilities,
    compose,
    rules,
    solver_description,
)
from planners._contract import known_optimum
from planners._problem import name_of
from planners._registry import Composite
from scenarios import IpoptSettings, benchmark

DRIVEN = (PSO, VPSO, RandomSearch, CMAES, GaussianWalk)


def _digest(params: dict) -> str:
    return hashlib.sha256(json.dumps(params, sort_keys=True, default=str).encode()).hexdigest()


# sha256 of the sorted-JSON params() of each configuration, computed at the commit before the
# base (292f9a6): what a store keys a configuration by must not move.
PINNED = [
    (PSO(), "a683990fde1571ef"),
    (VPSO(reset_range=(0.5, 1.0)), "148c89109171ce68"),
    (PSO(stall_iterations=5, init_routes=0.5), "8fe1e4e1f85c0146"),
    (RandomSearch(max_nfev=100), "13d40e6aeddeb87f"),
    (CMAES(start="center", popsize=8), "26778e11850bc30d"),
    (Polished(PSO(max_nfev=900), IpoptSettings()), "ee98e9a8951a815a"),
]


@pytest.mark.parametrize(("solver", "digest"), PINNED, ids=lambda v: repr(v)[:24])
def test_configurations_keep_their_params_hash_and_pickle(solver, digest):
    assert _digest(solver.params())[:16] == digest
    again = pickle.loads(pickle.dumps(solver))
    assert again == solver and hash(again) == hash(solver)


def test_the_fields_are_those_of_before():
    def names(cls):
        return [f.name for f in dataclasses.fields(cls)]

    assert names(CMAES) == ["sigma0", "popsize", "iterations", "max_nfev", "target", "start"]
    assert names(RandomSearch) == ["particles", "iterations", "max_nfev", "target"]
    assert names(VPSO) == [*names(PSO), "reset_range"] and len(names(PSO)) == 12
    assert CMAES().start == "random"  # the field, not the base's method


@pytest.mark.parametrize("cls", DRIVEN, ids=lambda c: c.__name__)
def test_a_driven_solver_writes_no_loop_of_its_own(cls):
    assert issubclass(cls, DrivenSolver)
    own = vars(cls)
    assert not {"solve", "solve_many", "ask_tell", "start_many"} & set(own)
    assert cls.begin is not DrivenSolver.begin  # its own (or AskTellSolver's, PSO's)
    assert cls.termination is not DrivenSolver.termination


def test_cmaes_steps_by_ask_tell_bit_for_bit():
    f = benchmark("rastrigin", 4, 1)
    solver = CMAES(iterations=25, max_nfev=400)
    run = solver.ask_tell(f, rng=5)
    while not run.finished:
        X = run.ask()
        run.tell(X.copy(), f.evaluate(X))
    got, want = run.result(), solver.solve(f, rng=5)
    assert np.array_equal(got.x, want.x) and got.fun == want.fun
    assert (got.nfev, got.nit, got.message) == (want.nfev, want.nit, want.message)
    assert np.array_equal(got.history, want.history)
    assert np.array_equal(got.history_nfev, want.history_nfev)


def test_cmaes_solve_many_is_one_solve_per_seed_and_tells_each_run_its_index():
    f = benchmark("sphere", 3, 1)
    solver = CMAES(iterations=15)
    seen = []
    many = solver.solve_many(f, [1, 2], callback=lambda r: seen.append(r.run) or r.run == 1)
    assert [r.fun for r in many][0] == solver.solve(f, rng=1).fun
    assert many[1].nit == 1 and "stopped by callback" in many[1].message
    assert set(seen) == {0, 1}


def test_cmaes_puts_numpy_s_global_state_back_after_an_error():
    class Failing:
        name, dim, lower, upper = "failing", 2, np.zeros(2), np.ones(2)
        calls = 0

        def evaluate(self, X):
            Failing.calls += 1
            if Failing.calls == 3:
                raise ZeroDivisionError("third call")
            return X.sum(axis=1)

    np.random.seed(11)  # noqa: NPY002
    before = np.random.get_state()[1].copy()  # noqa: NPY002
    with pytest.raises(ZeroDivisionError):
        CMAES(iterations=10).solve(Failing(), rng=0)
    assert np.array_equal(np.random.get_state()[1], before)  # noqa: NPY002


def test_start_many_is_for_a_vectorised_solver():
    f = benchmark("sphere", 2)
    assert len(RandomSearch(iterations=3).start_many(f, [1, 2]).ask()) == 2
    with pytest.raises(InputError, match="start_many needs a vectorised solver"):
        GaussianWalk().start_many(f, [1, 2])
    assert GaussianWalk().solve_many(f, []) == [] == PSO().solve_many(f, [])


def test_rules_and_the_termination_as_text():
    t = rules(target=0.5, iterations=10, max_nfev=300, stall=(4, 0.1))
    assert t.criteria == (Target(0.5), Stall(4, 0.1), MaxIterations(10), MaxEvaluations(300))
    assert rules() == Termination()
    assert str(rules(iterations=7)) == "MaxIterations(n=7)"
    assert (MaxEvaluations(500) | MaxEvaluations(200)).max_evaluations == 200
    assert rules(iterations=3).max_evaluations is None


def test_the_budget_is_what_the_declared_termination_leaves():
    assert Budget.after_run(rules(iterations=5, max_nfev=500), 420) == Budget(80, 500)
    assert not Budget.after_run(rules(iterations=5), 420).bounded
    assert not Budget.after_run(None, 420).bounded
    assert PolishBudget is Budget
    polished = Polished(PSO(particles=10, max_nfev=600), IpoptSettings())
    assert Budget.after_run(polished.termination(), 590) == Budget(10, 600)
    for base in (DifferentialEvolution(max_nfev=300), NelderMead(max_nfev=300)):
        assert Budget.after_run(Polished(base, IpoptSettings()).termination(), 250) == Budget(
            50, 300
        )


def test_capabilities_are_declared():
    class Plain:  # declares nothing
        name = "plain"

        def solve(self, problem, *, rng=None): ...

    class OnlyRules(Plain):
        def termination(self):
            return rules(iterations=4)

    assert capabilities(Plain()) == capabilities(object()) == type(capabilities(Plain()))()
    only = capabilities(OnlyRules())
    assert not only.callback and not only.ask_tell and only.termination == rules(iterations=4)
    caps = capabilities(CMAES(target=1.0))
    assert caps.callback and caps.ask_tell and caps.termination == Termination((Target(1.0),))


def test_the_optional_optimum_and_name_are_read_in_one_place():
    f = benchmark("sphere", 2, 1)
    assert known_optimum(Recorded(f)) == f.f_opt  # through the recorder's forwarding
    assert known_optimum(object()) is None
    assert name_of(f) == f.name and name_of(3.5) == "float"


def test_a_composite_is_a_declared_factory():
    factory = compose("cmaes", "ipopt")
    assert factory == Composite("cmaes", "ipopt") and isinstance(factory, Composite)
    assert solver_description("cmaes+ipopt") == factory.description
    assert factory.description == "cmaes, then the ipopt polish (scipy's acceptance rule)."
    with pytest.raises(InputError, match="already ends in a polish"):
        solver_description("pso+ipopt+ipopt")
