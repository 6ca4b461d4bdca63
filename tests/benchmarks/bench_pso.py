"""Speed of PSO and VPSO against a minimal plain-numpy PSO loop, and of solve_many.

Run: ``.venv/bin/python tests/benchmarks/bench_pso.py [--repeats 7]``

Figures are printed as ratios to baselines measured in the same process (this
machine is shared and noisy):

1. one run (30-D, 20 particles, 1000 iterations) of ``PSO.solve`` and
   ``VPSO.solve`` against the floor: the loop below, which does only what a
   PSO must (target: ratio <= 1.15);
2. ``solve_many`` over 30 seeds against 30 separate ``solve`` calls
   (target: throughput ratio >= 5).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from planners import PSO, VPSO
from scenarios import benchmark


def floor_pso(
    problem,
    rng,
    n=20,
    iters=1000,
    w0=0.9,
    w1=0.4,
    c1=2.0,
    c2=2.0,
    vfrac=0.2,
    reset=False,
    boundary="reflect",
):
    """The minimal numpy PSO: clamp (or, ``reset=True``, VPSO-reset) velocity, then the
    positions brought back into the box (``clip``, or ``reflect``: mirrored at the bound
    with that velocity component reversed, as the solvers' default does)."""
    lo, hi = problem.lower, problem.upper
    d = lo.size
    vmax = vfrac * (hi - lo)
    X = lo + rng.random((n, d)) * (hi - lo)
    V = (2 * rng.random((n, d)) - 1) * vmax
    f = problem.evaluate(X)
    P, Pf = X.copy(), f.copy()
    g = np.argmin(Pf)
    for w in np.linspace(w0, w1, iters):
        r1, r2 = rng.random((n, d)), rng.random((n, d))
        V = w * V + c1 * r1 * (P - X) + c2 * r2 * (P[g] - X)
        if reset:
            V = np.where(
                np.abs(V) > vmax, np.copysign((0.25 + 0.5 * rng.random((n, d))) * vmax, V), V
            )
        else:
            V = np.clip(V, -vmax, vmax)
        X = X + V
        if boundary == "reflect":
            below, above = X < lo, X > hi
            X = np.where(below, 2 * lo - X, np.where(above, 2 * hi - X, X))
            V = np.where(below | above, -V, V)
        X = np.clip(X, lo, hi)
        f = problem.evaluate(X)
        better = f < Pf
        P[better], Pf[better] = X[better], f[better]
        g = np.argmin(Pf)
    return Pf[g]


def _median_time(fn, repeats):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    print("one run, 30-D, 20 particles, 1000 iterations (median of --repeats, interleaved)")
    head = ["problem", "boundary", "floor ms", "PSO ms", "PSO/floor", "vfloor ms", "VPSO ms"]
    head.append("VPSO/vfloor")
    print("".join(f"{h:>12}" for h in head))
    for name in ("sphere", "rastrigin"):
        for mode in ("reflect", "clip"):
            f = benchmark(name, 30)
            # Interleave the four so that machine noise hits each alike.
            floor, pso, vfloor, vpso = [], [], [], []
            for k in range(args.repeats):
                floor.append(
                    _median_time(
                        lambda k=k: floor_pso(f, np.random.default_rng(k), boundary=mode), 1
                    )
                )
                pso.append(_median_time(lambda k=k: PSO(boundary=mode).solve(f, rng=k), 1))
                vfloor.append(
                    _median_time(
                        lambda k=k: floor_pso(
                            f, np.random.default_rng(k), reset=True, boundary=mode
                        ),
                        1,
                    )
                )
                vpso.append(_median_time(lambda k=k: VPSO(boundary=mode).solve(f, rng=k), 1))
            tf, tp, tvf, tv = (statistics.median(x) for x in (floor, pso, vfloor, vpso))
            cells = [f.name, mode, f"{tf * 1e3:.1f}", f"{tp * 1e3:.1f}", f"{tp / tf:.2f}"]
            cells += [f"{tvf * 1e3:.1f}", f"{tv * 1e3:.1f}", f"{tv / tvf:.2f}"]
            print("".join(f"{c:>12}" for c in cells))

    print()
    print("30 seeds: 30 separate solve() calls against one solve_many() (median of 3)")
    print(f"{'solver/problem':<24}{'30 x solve s':>14}{'solve_many s':>14}{'throughput x':>14}")
    seeds = list(range(30))
    for cls in (PSO, VPSO):
        for name in ("sphere", "rastrigin"):
            f = benchmark(name, 30)
            solver = cls()
            sep = _median_time(lambda: [solver.solve(f, rng=s) for s in seeds], 3)
            many = _median_time(lambda: solver.solve_many(f, seeds), 3)
            print(f"{cls.name + '/' + name:<24}{sep:>14.3f}{many:>14.3f}{sep / many:>14.1f}")


if __name__ == "__main__":
    main()
