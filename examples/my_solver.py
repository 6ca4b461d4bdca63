"""A complete user solver in about 20 lines: (1+1) evolution strategy with a 1/5th rule.

Use it from a study file or the command line by its import name, no registration needed::

    swarmpath study examples/my-study.toml --db my.db
    swarmpath optimize --function sphere --dim 10 --solver examples.my_solver:MySolver --seed 1
    swarmpath plan paper --solver examples.my_solver:MySolver+ipopt --seed 1

A solver is a frozen dataclass (its parameters) with ``solve(problem, *, rng)``; it reports
every evaluation in ``nfev`` and the evaluations at each history point in
``history_nfev``, which the study harness checks.
"""

from dataclasses import dataclass

import numpy as np

from planners import OptimizeResult, resolve_rng


@dataclass(frozen=True)
class MySolver:
    """(1+1)-ES: one Gaussian child per step, step size by the 1/5th success rule."""

    iterations: int = 2000
    sigma: float = 0.2  # initial step, as a fraction of the box
    name = "my-solver"

    def solve(self, problem, *, rng=None):
        gen, seed = resolve_rng(rng)
        lo, hi = np.asarray(problem.lower), np.asarray(problem.upper)
        x = lo + gen.random(lo.size) * (hi - lo)
        fx, step = float(problem.evaluate(x[None])[0]), self.sigma * (hi - lo)
        history = [fx]
        for _ in range(self.iterations):
            y = np.clip(x + step * gen.standard_normal(x.size), lo, hi)
            fy = float(problem.evaluate(y[None])[0])
            step = step * (1.5 if fy < fx else 1.5**-0.25)
            if fy < fx:
                x, fx = y, fy
            history.append(fx)
        n = self.iterations + 1
        return OptimizeResult(
            x=x,
            fun=fx,
            nfev=n,
            nit=self.iterations,
            history=np.array(history),
            history_nfev=np.arange(1, n + 1),
            wall_time_s=0.0,
            solver=self.name,
            problem=problem.name,
            success=False,
            message="iteration budget used",
            seed=seed,
        )
