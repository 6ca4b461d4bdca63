"""Overhead of the baseline adapters against calling each library directly.

Run: ``.venv/bin/python tests/benchmarks/bench_baselines.py [--repeats 5] [--budget 10000]``

For ``de``, ``cmaes``, ``nelder-mead`` and ``random-search`` on the shifted Rastrigin
function in 10-D (instance 1) with the same evaluation budget, the adapter
(``make_solver(name).solve``) is timed against the plainest direct use of the library
with the same generator, so both do the same run (checked: same best value). For random
search the "library" is the obvious numpy loop. Figures: median of ``--repeats``
interleaved repeats, each the total over a few seeds; the ratio adapter/direct is the
adapter's overhead (target: <= 1.10).
"""

from __future__ import annotations

import argparse
import statistics
import time

import cma
import numpy as np
from scipy.optimize import Bounds, differential_evolution, minimize

from planners import make_solver
from scenarios import benchmark


def direct_de(f, seed, budget):
    members = 15 * f.dim
    return differential_evolution(
        lambda x: f.evaluate(x.T),
        list(zip(f.lower, f.upper, strict=True)),
        maxiter=budget // members - 1,
        tol=0.0,
        polish=False,
        vectorized=True,
        updating="deferred",
        rng=np.random.default_rng(seed),
    ).fun


def direct_cmaes(f, seed, budget):
    g = np.random.default_rng(seed)
    span = f.upper - f.lower
    cma_seed = int(g.integers(1, 2**32 - 1))
    x0 = f.lower + g.random(f.dim) * span
    opts = {
        "bounds": [f.lower.tolist(), f.upper.tolist()],
        "CMA_stds": span.tolist(),
        "seed": cma_seed,
        "verbose": -9,
        "verb_log": 0,
        "verb_disp": 0,
    }
    es = cma.CMAEvolutionStrategy(x0, 0.3, opts)
    while not es.stop() and es.countevals + es.popsize <= budget:
        X = es.ask()
        es.tell(X, f.evaluate(np.asarray(X)))
    return es.best.f


def direct_nelder_mead(f, seed, budget):
    x0 = f.lower + 0.5 * (f.upper - f.lower)
    return minimize(
        lambda x: f.evaluate(x[None, :])[0],
        x0,
        method="Nelder-Mead",
        bounds=Bounds(f.lower, f.upper),
        options={"maxfev": budget, "xatol": 0.0, "fatol": 0.0},
    ).fun


def direct_random_search(f, seed, budget, n=20):
    g = np.random.default_rng(seed)
    span, best, x = f.upper - f.lower, np.inf, None
    history = []
    for _ in range(budget // n):
        X = f.lower + g.random((n, f.dim)) * span
        v = f.evaluate(X)
        i = int(np.argmin(v))
        if v[i] < best:
            best, x = v[i], X[i]
        history.append(best)
    return best if x is not None else None


CASES = {
    # name: (direct, adapter parameters, seeds per timing)
    "de": (direct_de, {"tol": 0.0}, 3),
    "cmaes": (direct_cmaes, {}, 2),
    "nelder-mead": (direct_nelder_mead, {"xatol": 0.0, "fatol": 0.0}, 1),
    "random-search": (direct_random_search, {}, 20),
}


def _time(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--budget", type=int, default=10_000)
    args = ap.parse_args()
    f, budget = benchmark("rastrigin", 10, 1), args.budget
    print(f"{f.name}, {budget} evaluations, median of {args.repeats} interleaved repeats")
    head = ["solver", "nfev", "direct ms", "adapter ms", "adapter/direct"]
    print(f"{head[0]:>14}" + "".join(f"{h:>15}" for h in head[1:]))
    for name, (direct, params, inner) in CASES.items():
        solver = make_solver(name, max_nfev=budget, **params)
        seeds = range(inner)
        # Same run both ways (the adapter adds counting, the history and the checks only).
        res = solver.solve(f, rng=0)
        assert res.nfev <= budget
        assert res.fun == direct(f, 0, budget), name
        ta, td = [], []
        for _ in range(args.repeats):
            td.append(_time(lambda: [direct(f, s, budget) for s in seeds]))
            ta.append(_time(lambda: [solver.solve(f, rng=s) for s in seeds]))
        a, d = statistics.median(ta) / inner, statistics.median(td) / inner
        row = [f"{res.nfev:15d}", f"{1e3 * d:15.2f}", f"{1e3 * a:15.2f}", f"{a / d:15.3f}"]
        print(f"{name:>14}" + "".join(row))


if __name__ == "__main__":
    main()
