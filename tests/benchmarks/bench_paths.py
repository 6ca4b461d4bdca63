"""A paper-configuration path solve: exact clearance against sampled clearance.

Run: ``.venv/bin/python tests/benchmarks/bench_paths.py [--repeats 7] [--seeds 30]``

The paper's configuration: 20 particles, 100 iterations, 5 splines, 7 point obstacles
(scenario ``paper``). The baseline, in the same process, is the same solve with the
clearance sampled at 50 points per segment. Target: <= 30 ms per exact solve. Also
prints the feasibility rate of PSO and VPSO over ``--seeds`` seeds (exact check).
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from planners import PSO, VPSO
from scenarios import SplinePathProblem, load_scenario, path_length, sampled_clearance


class SampledPathProblem(SplinePathProblem):
    """The same problem with the clearance sampled at 50 points per segment."""

    def length_and_clearance(self, K, T):
        scn = self.scenario
        clear = sampled_clearance(K, T, scn.centers, scn.radii, samples_per_segment=50)
        return path_length(K, T), clear


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--seeds", type=int, default=30)
    args = ap.parse_args()
    scn = load_scenario("paper")
    exact, sampled = SplinePathProblem(scn), SampledPathProblem(scn)
    solver = VPSO(particles=20, iterations=100)
    te, ts = [], []
    for k in range(args.repeats):  # interleaved, so noise hits both alike
        t = time.perf_counter()
        solver.solve(exact, rng=k)
        te.append(time.perf_counter() - t)
        t = time.perf_counter()
        solver.solve(sampled, rng=k)
        ts.append(time.perf_counter() - t)
    me, ms = statistics.median(te), statistics.median(ts)
    print("paper, VPSO, 20 particles x 100 iterations, 5 splines, 7 obstacles")
    print(f"  exact clearance   {1e3 * me:7.1f} ms per solve")
    print(f"  sampled (50/seg)  {1e3 * ms:7.1f} ms per solve")
    print(f"  exact / sampled   {me / ms:7.2f}")
    seeds = list(range(30))
    t = time.perf_counter()
    solver.solve_many(exact, seeds)
    batch = (time.perf_counter() - t) / len(seeds)
    t = time.perf_counter()
    solver.solve_many(sampled, seeds)
    sbatch = (time.perf_counter() - t) / len(seeds)
    print(
        f"  per run in a 30-seed solve_many: exact {1e3 * batch:.1f} ms, "
        f"sampled {1e3 * sbatch:.1f} ms"
    )
    print(f"feasibility over {args.seeds} seeds (exact clearance >= d_safe):")
    for cls in (PSO, VPSO):
        res = cls(particles=20, iterations=100).solve_many(exact, list(range(args.seeds)))
        feas = [exact.metrics(r.x)["feasible"] for r in res]
        gaps = [exact.metrics(r.x)["optimality_gap"] for r in res]
        print(
            f"  {cls.name:<5} {100 * np.mean(feas):5.1f}% feasible, "
            f"median gap {100 * np.median(gaps):.2f}%"
        )


if __name__ == "__main__":
    main()
