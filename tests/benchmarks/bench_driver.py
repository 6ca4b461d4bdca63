"""Speed of the solvers on the one run driver against the code before it, in the same run.

Run: ``.venv/bin/python tests/benchmarks/bench_driver.py [--before COMMIT] [--repeats 5]
[--only NAME]``

The planners package of ``COMMIT`` (default: the last commit before the driver) is
extracted with ``git archive`` into a temporary directory and imported as
``planners_before`` (its imports are relative), so both are timed in one process on the
same problem and seeds, alternately, by CPU time (``time.process_time``: the machine is
shared), the best of ``--repeats``. It prints each solver's ratio after / before (target:
<= 1.03) and checks that both give the same ``x``, ``fun``, ``nfev`` and history.

Every solver of the driver's part is timed: PSO, VPSO, random search, CMA-ES, ``Polished``
over PSO on a function (no polish: what the wrapper costs), and the ask/tell example
(``examples/ask_tell_solver.py``), which did not exist before: its "before" is the minimal
numpy loop of the same draws (no history, no count, no stopping rules: the floor), as is
random search's second row ``RS-loop``; those compare ``x`` and ``fun`` only.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace
from typing import ClassVar

import numpy as np
from _before import package_at

import planners
from scenarios import benchmark

ROOT = Path(__file__).resolve().parents[2]
BEFORE = "f258e04"  # main before issue 30's driver

CASES = [
    ("sphere", "PSO", {"particles": 20, "iterations": 2000}, "solve"),
    ("sphere", "VPSO", {"particles": 20, "iterations": 2000}, "solve"),
    ("sphere", "PSO", {"particles": 20, "iterations": 500}, "solve_many"),
    ("sphere", "VPSO", {"particles": 20, "iterations": 500}, "solve_many"),
    # 30 000 steps (~0.2 s): a case of a few ms is noise on a shared machine.
    ("sphere", "RandomSearch", {"particles": 20, "iterations": 30000}, "solve"),
    ("sphere", "RandomSearch", {"particles": 20, "iterations": 5000}, "solve_many"),
    ("sphere", "CMAES", {"iterations": 300}, "solve"),
    ("bbob20", "RandomSearch", {"particles": 20, "iterations": 300}, "solve"),
    ("path", "RandomSearch", {"particles": 20, "iterations": 300}, "solve"),
    ("path", "PSO", {"particles": 20, "iterations": 300}, "solve"),
    ("sphere", "Polished", {"particles": 20, "iterations": 2000}, "solve"),
    ("sphere", "RS-loop", {"particles": 20, "iterations": 30000}, "solve"),
    ("sphere", "GaussianWalk", {"points": 10, "iterations": 20000}, "solve"),
]


@dataclass(frozen=True)
class _NoPolish:
    """Settings of a polish no function offers: ``Polished`` returns the base's result."""

    method: ClassVar[str] = "none"


def _rs_loop(f, seed: int, particles: int, iterations: int) -> SimpleNamespace:
    """Random search as the minimal numpy loop: the same draws, the first best kept."""
    rng, lo, span = np.random.default_rng(seed), f.lower, f.upper - f.lower
    best, x = np.inf, None
    for _ in range(iterations):
        X = lo + rng.random((particles, lo.size)) * span
        v = f.evaluate(X)
        j = int(v.argmin())
        if x is None or v[j] < best:
            best, x = v[j], X[j].copy()
    return SimpleNamespace(x=x, fun=best)


def _walk_loop(f, seed: int, points: int, iterations: int, sigma: float = 0.1):
    """The ask/tell example (GaussianWalk) as the minimal numpy loop."""
    rng, lo, hi = np.random.default_rng(seed), f.lower, f.upper
    best, x = np.inf, None
    for _ in range(iterations):
        if x is None:
            X = lo + rng.random((points, lo.size)) * (hi - lo)
        else:
            X = np.clip(x + sigma * (hi - lo) * rng.standard_normal((points, lo.size)), lo, hi)
        v = f.evaluate(X)
        j = int(v.argmin())
        if x is None or v[j] < best:
            best, x = v[j], X[j].copy()
    return SimpleNamespace(x=x, fun=best)


def _pair(old_pkg, name: str, kw: dict, f):
    """``(before, after, compare)``: the two calls of ``solve(f, rng=1)`` and the check."""
    if name == "RS-loop":
        new = planners.RandomSearch(**kw)
        return (lambda: _rs_loop(f, 1, **kw)), (lambda: new.solve(f, rng=1)), _same_point
    if name == "GaussianWalk":
        sys.path.insert(0, str(ROOT))
        from examples.ask_tell_solver import GaussianWalk

        new = GaussianWalk(**kw)
        return (lambda: _walk_loop(f, 1, **kw)), (lambda: new.solve(f, rng=1)), _same_point
    if name == "Polished":
        old = old_pkg.Polished(old_pkg.PSO(**kw), _NoPolish())
        new = planners.Polished(planners.PSO(**kw), _NoPolish())
    else:
        old, new = getattr(old_pkg, name)(**kw), getattr(planners, name)(**kw)
    return (lambda: old.solve(f, rng=1)), (lambda: new.solve(f, rng=1)), _same


def _same_point(a, b) -> bool:
    return np.array_equal(a.x, b.x) and a.fun == b.fun


def _problems() -> dict:
    """Sphere-5 (an evaluation of ~5 us: the driver's own cost shows), BBOB f3 in 20-D, and
    the single-disk spline path (an evaluation of ~0.3 ms)."""
    from scenarios import SplinePathProblem, bbob_problem, load_scenario

    return {
        "sphere": benchmark("sphere", 5, 1),
        "bbob20": bbob_problem(3, 20, 1),
        "path": SplinePathProblem(load_scenario("single-disk")),
    }


def _before(commit: str, where: Path):
    """The planners package of ``commit``, imported as ``planners_before``."""
    package_at(commit, "planners", where)
    import planners_before

    return planners_before


def _cpu(fn, repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        t = time.process_time()
        fn()
        best = min(best, time.process_time() - t)
    return best


def _same(a, b) -> bool:
    return (
        np.array_equal(a.x, b.x)
        and a.fun == b.fun
        and a.nfev == b.nfev
        and np.array_equal(a.history, b.history)
        and np.array_equal(a.history_nfev, b.history_nfev)
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--before", default=BEFORE)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--only", default="", help="run the cases whose solver has this name")
    args = ap.parse_args()
    problems = _problems()
    seeds = list(range(20))
    with tempfile.TemporaryDirectory() as tmp:
        old_pkg = _before(args.before, Path(tmp))
        print(f"{'problem':<8}{'solver':<14}{'call':<12}{'before s':>10}{'after s':>10}", end="")
        print(f"{'ratio':>8}  same")
        for pname, name, kw, call in CASES:
            if args.only and name != args.only:
                continue
            f = problems[pname]
            if call == "solve":
                run_old, run_new, check = _pair(old_pkg, name, kw, f)
                same = check(run_old(), run_new())
            else:
                old, new = getattr(old_pkg, name)(**kw), getattr(planners, name)(**kw)
                run_old = lambda s=old: s.solve_many(f, seeds)  # noqa: E731
                run_new = lambda s=new: s.solve_many(f, seeds)  # noqa: E731
                same = all(map(_same, run_old(), run_new()))
            a, b = [], []
            for _ in range(args.repeats):  # alternate, so load changes hit both alike
                a.append(_cpu(run_old, 1))
                b.append(_cpu(run_new, 1))
            ta, tb = min(a), min(b)
            print(f"{pname:<8}{name:<14}{call:<12}{ta:>10.4f}{tb:>10.4f}{tb / ta:>8.3f}  {same}")


if __name__ == "__main__":
    main()
