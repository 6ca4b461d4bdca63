"""The one run loop: termination objects, the verdict, the driver over a scripted run."""

from __future__ import annotations

import ast
import pickle
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from analysis.cli import main
from analysis.harness import load_study, read_runs, run_study
from planners import Counted, InputError, Recorded, check_result, make_solver
from planners._driver import Driven, Run, drive
from planners._termination import (
    MaxEvaluations,
    MaxIterations,
    Stall,
    Stop,
    Target,
    Termination,
    Time,
    any_of,
    verdict,
)
from scenarios import benchmark


class Scripted(Run):
    """One run that asks ``n`` fixed points per step; the values come from the problem."""

    def __init__(self, problem, rng, n=3):
        self.nit, self.points = 0, rng.random((10_000, n, problem.dim))

    def ask(self):
        return self.points[self.nit][None]

    def tell(self, X, f):
        self.nit += 1


class Sequence1D:
    """A problem whose k-th evaluated row has value ``values[k]`` (whatever the row)."""

    name, dim = "seq", 1
    lower, upper = np.zeros(1), np.ones(1)

    def __init__(self, values):
        self.values, self.k = np.asarray(values, dtype=float), 0

    def evaluate(self, X):
        out = self.values[self.k : self.k + len(X)]
        self.k += len(X)
        return out


def _run(problem, term, n=3, callback=None, seed=0):
    driven = Driven("scripted", problem, lambda p, g: Scripted(p, g[0], n), [seed], term,
                    callback=callback)  # fmt: skip
    return drive(driven, problem)[0]


def test_criteria_compose_as_plain_data():
    t = Target(1.0) | MaxIterations(5) | Stall(3, 0.5)
    assert t == Termination((Target(1.0), MaxIterations(5), Stall(3, 0.5)))
    assert pickle.loads(pickle.dumps(t)) == t and hash(t) == hash(pickle.loads(pickle.dumps(t)))
    assert any_of(None, MaxEvaluations(9), t).criteria[0] == MaxEvaluations(9)
    assert t.ordered() == ((Target(1.0),), (Stall(3, 0.5),), (MaxIterations(5),))
    assert (t.target, t.longest_stall) == (1.0, 3)
    with pytest.raises(InputError, match="iterations"):
        Stall(0)
    with pytest.raises(TypeError):
        any_of("max_nfev")


@pytest.mark.parametrize(
    ("fun", "target", "stop", "expected"),
    [
        (0.5, 1.0, Stop("stall", "r", True), (True, "target 1 reached")),
        (np.inf, None, Stop("stall", "r", True), (False, "no finite objective value found")),
        (2.0, 1.0, Stop("callback", "stopped by callback"), (False, "stopped by callback")),
        (2.0, 1.0, Stop("iterations", "i"), (False, "target 1 not reached within the budget")),
        (2.0, 1.0, Stop("stall", "r", True), (False, "target 1 not reached: r")),
        (2.0, None, Stop("stall", "r", True), (True, "r")),
        (2.0, None, Stop("evaluations", "e"), (False, "e")),
    ],
)
def test_one_verdict(fun, target, stop, expected):
    assert verdict(fun, target, stop) == expected


def test_max_evaluations_stops_before_a_step_would_exceed_it():
    # Batches of 3: 10 evaluations allow 3 whole steps (9 evaluations).
    res = _run(benchmark("sphere", 2), MaxIterations(100) | MaxEvaluations(10))
    assert (res.nfev, res.nit, res.message) == (9, 3, "maximum number of evaluations reached")
    res = _run(benchmark("sphere", 2), MaxIterations(3) | MaxEvaluations(9))
    assert (res.nfev, res.nit, res.message) == (9, 3, "maximum number of iterations reached")


def test_stall_and_target_on_known_values():
    # Bests after each step of one point: 5, 4, 4, 4, 3.9 ...: Stall(2) first holds at
    # t = 4 (best 4 >= the best at t = 2, 4; at t = 3, 4 < 5; at t = 2 no best at t = 0).
    values = [5.0, 4.0, 4.0, 4.0, 3.9, 3.0, 1.0]
    res = _run(Sequence1D(values), Stall(2) | MaxIterations(7), n=1)
    assert (res.nit, res.fun, res.success) == (4, 4.0, True)
    assert res.message == "best value improved by <= 0 over the last 2 iterations"
    res = _run(Sequence1D(values), Target(3.5) | MaxIterations(7), n=1)
    assert (res.nit, res.fun, res.message) == (6, 3.0, "target 3.5 reached")
    res = _run(Sequence1D(values), Target(0.0) | MaxIterations(7), n=1)
    assert (res.nit, res.success) == (7, False)
    assert res.message == "target 0 not reached within the budget"


def test_history_is_the_recorders_and_the_callback_stops():
    f = benchmark("rastrigin", 3, 1)
    seen = []

    def cb(ir):
        seen.append((ir.nit, ir.nfev))
        return ir.nit == 4

    res = _run(f, MaxIterations(50), n=5, callback=cb, seed=3)
    assert seen == [(k, 5 * k) for k in range(1, 5)]
    assert (res.nit, res.nfev, res.success, res.message) == (4, 20, False, "stopped by callback")
    rec = Recorded(f)
    rec.evaluate(np.random.default_rng(3).random((10_000, 5, 3))[:4].reshape(20, 3))
    h, e = rec.history()
    np.testing.assert_array_equal(res.history, h)
    np.testing.assert_array_equal(res.history_nfev, e)
    assert (res.fun, res.last_fun) == (rec.best, rec.last)
    np.testing.assert_array_equal(res.x, rec.x)


def test_time_limit_and_stepping_by_hand():
    res = _run(benchmark("sphere", 2), Time(1e-9) | MaxIterations(10**6))
    assert (res.nit, res.message) == (1, "time limit of 1e-09 s reached")
    f = benchmark("sphere", 2)
    driven = Driven("scripted", f, lambda p, g: Scripted(p, g[0]), [1], MaxIterations(5),
                    single=True)  # fmt: skip
    X = driven.ask()
    assert X.shape == (3, 2) and driven.ask() is X
    with pytest.raises(ValueError, match="values of shape"):
        driven.tell(X, np.zeros(4))
    driven.tell(X, f.evaluate(X))
    mid = driven.result()
    assert (mid.nit, mid.success) == (1, False)
    assert mid.message == "stopped by the caller after 1 iterations"
    while not driven.finished:
        driven.tell(driven.ask(), f.evaluate(driven.ask()))
    assert driven.result().nit == 5
    with pytest.raises(RuntimeError, match="the run is over"):
        driven.ask()


# -- a new solver written as its step only (examples/ask_tell_solver.py) -----------------
ROOT = Path(__file__).resolve().parents[2]
STUDY = """
name = "walk"
seed = 3
runs = 3
max_nfev = 200
solver_path = [{root!r}]
[[problems]]
function = "sphere"
dim = 3
[[solvers]]
name = "examples.ask_tell_solver:GaussianWalk"
label = "walk"
"""


@pytest.fixture
def _forget_plugins():
    """The example is imported by its solver path: forget it (and the path) after. A
    module reloaded from elsewhere meanwhile is forgotten too: the Dask scheduler (in this
    process) reloads ``examples`` from the uploaded zip in its scratch folder."""
    path = list(sys.path)
    files = {name: getattr(m, "__file__", None) for name, m in sys.modules.items()}
    yield
    sys.path[:] = path
    new = [n for n in sys.modules if n not in files]
    moved = [
        n for n in files if n in sys.modules and files[n] != sys.modules[n].__dict__.get("__file__")
    ]
    for name in new + [n for n in sys.modules for m in moved if n == m or n.startswith(m + ".")]:
        sys.modules.pop(name, None)


def test_the_example_solver_is_twelve_lines_of_code():
    tree = ast.parse((ROOT / "examples" / "ask_tell_solver.py").read_text())
    (cls,) = [n for n in tree.body if isinstance(n, ast.ClassDef)]
    lines = {n.lineno for n in ast.walk(cls) if isinstance(n, ast.stmt) and not _docstring(n)} | {
        d.lineno for d in cls.decorator_list
    }
    assert len(lines) <= 12


def _docstring(node):
    return isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant)


@pytest.mark.usefixtures("_forget_plugins")
def test_the_example_solver_solves_and_batches_through_the_driver():
    solver = make_solver("examples.ask_tell_solver:GaussianWalk", iterations=50, max_nfev=305)
    f = benchmark("sphere", 4, 1)
    counted = Counted(f)
    res = solver.solve(counted, rng=9)
    check_result(res, counted.seen, problem=f)
    # 10 points a step: 305 evaluations allow 30 whole steps.
    assert (res.nfev, res.nit, res.message) == (300, 30, "maximum number of evaluations reached")
    rec = Recorded(f)
    gen, walk = np.random.default_rng(9), solver  # the same draws, by hand, from the seed
    best = None
    for _ in range(30):
        X = walk.ask(f, gen, best)
        rec.evaluate(X)
        best = rec.x
    assert (res.fun, res.last_fun) == (rec.best, rec.last)
    np.testing.assert_array_equal(res.history, rec.history()[0])
    many = solver.solve_many(f, [9, 10])
    assert many[0].fun == res.fun and many[1].fun != res.fun
    assert many[1].fun == solver.solve(f, rng=10).fun


@pytest.mark.usefixtures("_forget_plugins")
def test_the_example_solver_runs_in_optimize(monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    argv = ["--solver-path", ".", "optimize", "--function", "sphere", "--dim", "3"]
    argv += ["--solver", "examples.ask_tell_solver:GaussianWalk", "--seed", "1"]
    assert main(argv) == 0
    expected = make_solver("examples.ask_tell_solver:GaussianWalk").solve(
        benchmark("sphere", 3), rng=1
    )
    out = capsys.readouterr().out
    assert out.startswith("gaussian-walk on sphere-3d") and f"{expected.fun:.6g}" in out


@pytest.mark.usefixtures("_forget_plugins")
def test_the_example_solver_runs_in_a_study_serial_and_on_dask(tmp_path):
    distributed = pytest.importorskip("distributed")
    study = tmp_path / "walk.toml"
    study.write_text(STUDY.format(root=str(ROOT)))
    cfg = load_study(study)
    serial = run_study(cfg, tmp_path / "serial.db", workers=1, progress=False)
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        dask = run_study(cfg, tmp_path / "dask.db", scheduler=cluster.scheduler_address,
                         progress=False)  # fmt: skip
    assert serial.failed == dask.failed == 0 and serial.ran == dask.ran == 3
    cols = ["run", "seed", "fun", "nfev", "message"]
    a, b = (read_runs(tmp_path / f)[cols].sort_values("run") for f in ("serial.db", "dask.db"))
    pd.testing.assert_frame_equal(a.reset_index(drop=True), b.reset_index(drop=True))
    assert (a["nfev"] == 200).all()


def test_random_search_stepped_by_hand_is_solve():
    from planners import RandomSearch

    f, solver = benchmark("rastrigin", 3, 1), RandomSearch(particles=6, iterations=40, target=15.0)
    run = solver.start(f, rng=4)
    while not run.finished:
        X = run.ask()
        run.tell(X.copy(), f.evaluate(X))
    a, b = run.result(), solver.solve(f, rng=4)
    np.testing.assert_array_equal(a.x, b.x)
    np.testing.assert_array_equal(a.history, b.history)
    assert (a.fun, a.nfev, a.nit, a.message) == (b.fun, b.nfev, b.nit, b.message)
    assert b.message == "target 15 reached" and b.fun <= 15.0 and b.nfev == 6 * b.nit
    many = solver.solve_many(f, [4, 5, 6])
    assert [r.nfev for r in many] == [solver.solve(f, rng=s).nfev for s in (4, 5, 6)]


class _Holes:
    """Sphere with NaN where x0 < 0.3 and -inf where x0 > 0.9: both rank worst."""

    name, dim = "holes", 2
    lower, upper = np.zeros(2), np.ones(2)

    def evaluate(self, X):
        f = np.sum(X**2, axis=1)
        return np.where(X[:, 0] < 0.3, np.nan, np.where(X[:, 0] > 0.9, -np.inf, f))


@pytest.mark.parametrize("seeds", [[2], [2, 3, 4]])
def test_non_finite_values_rank_worst_one_run_or_a_batch(seeds):
    from planners import RandomSearch

    res = RandomSearch(particles=8, iterations=30).solve_many(_Holes(), seeds)
    for r, s in zip(res, seeds, strict=True):
        X = np.random.default_rng(s).random((30, 8, 2)).reshape(-1, 2)
        f = _Holes().evaluate(X)
        ok = np.isfinite(f)
        assert r.fun == f[ok].min() and np.array_equal(r.x, X[ok][np.argmin(f[ok])])
        assert r.history[-1] == r.fun and not np.isnan(r.history).any()


class _Awkward:
    """Values that test the one-run loop of ``drive``: all +inf for the first two steps (the
    first best is the first point, not a later one), NaN and -inf rows, a list in step 3
    and a (1, n) array in step 4 (other shapes the driver accepts)."""

    name, dim = "awkward", 2
    lower, upper = np.zeros(2), np.ones(2)

    def __init__(self):
        self.calls = 0

    def evaluate(self, X):
        self.calls += 1
        f = np.sum(X**2, axis=1)
        if self.calls <= 2:
            return np.full(len(X), np.inf)
        f = np.where(X[:, 0] < 0.2, np.nan, np.where(X[:, 0] > 0.95, -np.inf, f))
        if self.calls == 3:
            return f.tolist()
        return f[None] if self.calls == 4 else f


@pytest.mark.parametrize("budget", [{"iterations": 25}, {"iterations": 40, "max_nfev": 90}])
def test_the_one_run_loop_of_drive_is_the_step_by_hand(budget):
    from planners import RandomSearch

    solver = RandomSearch(particles=4, **budget)
    driven = solver.driven(_Awkward(), [9])
    assert driven.lean  # solve takes the one-run loop
    a = drive(driven, _Awkward())[0]
    by_hand, f = solver.start(_Awkward(), rng=9), _Awkward()
    while not by_hand.finished:
        X = by_hand.ask()
        by_hand.tell(X, f.evaluate(X))
    b = by_hand.result()
    for key in ("x", "history", "history_nfev", "initial_swarm"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key))
    keys = ("fun", "nfev", "nit", "message", "last_fun")
    assert [getattr(a, k) for k in keys] == [getattr(b, k) for k in keys]
    X = np.random.default_rng(9).random((a.nit, 4, 2))
    v, rows = _values(X[2:]), X[2:].reshape(-1, 2)  # the first two steps are all +inf
    assert np.array_equal(a.x, rows[np.argmin(np.where(np.isfinite(v), v, np.inf))])
    cap = min(budget["iterations"], budget.get("max_nfev", 10**9) // 4)
    assert a.nfev == 4 * a.nit and a.nit == cap


def _values(X):
    rows = X.reshape(-1, 2)
    f = np.sum(rows**2, axis=1)
    return np.where(rows[:, 0] < 0.2, np.nan, np.where(rows[:, 0] > 0.95, -np.inf, f))


def test_the_first_of_all_infinite_steps_is_the_best_point():
    from planners import RandomSearch

    class Flat:
        name, dim = "flat", 2
        lower, upper = np.zeros(2), np.ones(2)

        def evaluate(self, X):
            return np.full(len(X), np.inf)

    res = RandomSearch(particles=3, iterations=5).solve(Flat(), rng=1)
    first = np.random.default_rng(1).random((3, 2))[0]
    assert res.fun == np.inf and np.array_equal(res.x, first)
    assert res.message == "no finite objective value found"
