"""The registries: solvers by name, compositions, module:Name plugins, problem kinds."""

from __future__ import annotations

import dataclasses
import sys
import textwrap

import numpy as np
import pytest

from planners import (
    PSO,
    VPSO,
    InputError,
    OptimizeResult,
    Polished,
    make_solver,
    polisher,
    problem_kind,
    problem_kinds,
    register_problem_kind,
    register_solver,
    solver_description,
    solver_names,
    solver_parameters,
    unregister_solver,
)


class _Tiny:
    """A tiny solver: evaluates one random point."""

    name = "tiny"

    def __init__(self, scale: float = 1.0):
        self.scale = scale

    def solve(self, problem, *, rng=None):
        x = np.random.default_rng(rng).random(problem.dim) * self.scale
        f = float(problem.evaluate(x[None])[0])
        return OptimizeResult(x, f, 1, 0, np.array([f]), 0.0, self.name, problem.name, False, "")


@pytest.fixture
def tiny():
    register_solver("tiny", _Tiny, overwrite=True)
    yield
    unregister_solver("tiny")


def test_builtins_and_defaults():
    names = solver_names()
    assert {"pso", "vpso", "pso+ipopt", "vpso+ipopt"} <= set(names)
    assert isinstance(make_solver("pso"), PSO) and isinstance(make_solver("vpso"), VPSO)
    params = {p.name: p.default for p in solver_parameters("vpso")}
    assert params["particles"] == 20 and params["reset_range"] == (0.25, 0.75)
    # The registered compositions carry the paper's 100 iterations; a generic one does not.
    assert {p.name: p.default for p in solver_parameters("vpso+ipopt")}["iterations"] == 100
    generic = make_solver("vpso+ipopt", iterations=7)
    assert isinstance(generic, Polished) and generic.base.iterations == 7
    assert solver_description("pso").startswith("Standard particle swarm")


def test_registration_and_errors(tiny):
    assert "tiny" in solver_names()
    assert make_solver("tiny", scale=2.0).scale == 2.0
    with pytest.raises(InputError, match="solver 'tiny': unknown parameter 'bogus'"):
        make_solver("tiny", bogus=1)
    with pytest.raises(ValueError, match="already registered"):
        register_solver("tiny", _Tiny)
    with pytest.raises(InputError, match="unknown solver 'nope'"):
        make_solver("nope")
    with pytest.raises(InputError, match="unknown polish method 'nope'"):
        make_solver("pso+nope")
    with pytest.raises(InputError, match="unknown solver 'nope'"):
        make_solver("nope+ipopt")


def test_any_registered_solver_composes_with_the_polish(tiny):
    s = make_solver("tiny+ipopt", scale=0.5, max_iter=10)
    assert isinstance(s, Polished) and s.base.scale == 0.5 and s.settings.max_iter == 10
    assert s.name == "tiny+ipopt"
    parts = {p.name: p.part for p in solver_parameters("tiny+ipopt")}
    assert parts["scale"] == "base" and parts["max_iter"] == "ipopt"
    assert polisher("ipopt").method == "ipopt"


def test_module_name_plugins(tmp_path, monkeypatch):
    (tmp_path / "my_plugin.py").write_text(
        textwrap.dedent(
            '''
            """A plugin module."""
            from dataclasses import dataclass

            @dataclass(frozen=True)
            class Walker:
                """Walks nowhere."""
                steps: int = 3
                name = "walker"

                def solve(self, problem, *, rng=None):
                    raise NotImplementedError
            '''
        )
    )
    (tmp_path / "broken_plugin.py").write_text("raise RuntimeError('boom')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    s = make_solver("my_plugin:Walker", steps=5)
    assert s.steps == 5 and solver_description("my_plugin:Walker") == "Walks nowhere."
    assert [p.name for p in solver_parameters("my_plugin:Walker")] == ["steps"]
    with pytest.raises(InputError, match="unknown parameter 'legs'"):
        make_solver("my_plugin:Walker", legs=2)
    with pytest.raises(InputError, match="no module 'not_there'"):
        make_solver("not_there:X")
    with pytest.raises(InputError, match="has no 'Runner'"):
        make_solver("my_plugin:Runner")
    with pytest.raises(InputError, match="importing broken_plugin failed: RuntimeError: boom"):
        make_solver("broken_plugin:X")
    with pytest.raises(InputError, match="expected package.module:Name"):
        make_solver("my_plugin:")
    sys.modules.pop("my_plugin", None)


def test_problem_kinds_registry():
    kinds = problem_kinds()
    assert {"function", "scenario"} <= set(kinds)
    fn = problem_kind("function")
    assert fn.key == "function" and [m.name for m in fn.metrics] == ["error"]
    assert {m.name for m in problem_kind("scenario").metrics} >= {"length", "feasible"}
    with pytest.raises(InputError, match="unknown problem kind 'nope'"):
        problem_kind("nope")

    @dataclasses.dataclass(frozen=True)
    class Other:
        name: str = "function"

    with pytest.raises(ValueError, match="already registered"):
        register_problem_kind(Other())


def test_parameters_of_a_plain_function_factory(tiny):
    def factory(*, a: int = 1, b: str = "x"):
        return _Tiny()

    register_solver("fac", factory, description="a factory")
    try:
        params = solver_parameters("fac")
        assert [(p.name, p.default) for p in params] == [("a", 1), ("b", "x")]
        assert solver_description("fac") == "a factory"
        with pytest.raises(InputError, match="unknown parameter 'c'"):
            make_solver("fac", c=3)
    finally:
        unregister_solver("fac")
