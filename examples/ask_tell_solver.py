"""A new solver in a few lines: it writes its step, the driver writes the rest.

``GaussianWalk`` only says where to look next; the loop, the seed, the evaluation count and
history, the callback, the budgets (``iterations``, ``max_nfev``, ``target``) and the result
are :class:`planners.AskTellSolver`'s::

    swarmpath --solver-path . optimize --function sphere --dim 5 \
        --solver examples.ask_tell_solver:GaussianWalk --seed 1
"""

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from planners import AskTellSolver


@dataclass(frozen=True)
class GaussianWalk(AskTellSolver):
    """Uniform points first, then Gaussian steps around the best point so far."""

    name: ClassVar[str] = "gaussian-walk"
    sigma: float = 0.1  # the step, a fraction of each dimension's range
    points: int = 10  # points per step

    def ask(self, problem, rng, best):
        lo, hi = problem.lower, problem.upper
        if best is None:
            return lo + rng.random((self.points, lo.size)) * (hi - lo)
        step = self.sigma * (hi - lo) * rng.standard_normal((self.points, lo.size))
        return np.clip(best + step, lo, hi)
