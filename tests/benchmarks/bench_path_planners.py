"""Speed of the path planners in ``planners.paths`` against the code before the move, in the
same run.

Run: ``.venv/bin/python tests/benchmarks/bench_path_planners.py [--before 292f9a6] [--repeats 7]``

The ``scenarios`` package of ``COMMIT`` (default: the last commit before the path planners
moved) is extracted with ``git archive`` and imported as ``scenarios_before`` with an empty
``__init__`` (nothing registered twice; its modules import each other relatively and the
current ``planners``). Both are timed in one process, alternately, by CPU time
(``time.process_time``: the machine is shared), the best of ``--repeats``; each case also
checks that both give the same ``x``, ``fun``, ``nfev`` and ``message``. Target: a ratio
after / before <= 1.03.

- ``graph``: ``GraphRoutes.solve`` on the driver against the old one (its own result) on
  the same problem (a problem made once: its routes are cached, so the planner's own cost
  shows), on a small scene and on the cluttered one;
- ``graph+ipopt``: the whole polished plan, old problem and settings against new (the
  polish now handed from the problem to ``IpoptSettings``).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from _before import package_at

from planners import Polished
from planners.paths import GraphRoutes, IpoptSettings
from scenarios import SplinePathProblem, load_scenario

ROOT = Path(__file__).resolve().parents[2]
BEFORE = "292f9a6"  # the branch point of issue 30's path planners move


def _before(commit: str, where: Path):
    """The scenarios package of ``commit``, imported as ``scenarios_before``."""
    pkg = package_at(commit, "scenarios", where)
    (pkg / "__init__.py").write_text("")
    import scenarios_before._path_problem as problem
    import scenarios_before._path_solvers as solvers
    import scenarios_before._scenario as scenario

    return problem, solvers, scenario


def _cpu(fn) -> float:
    t = time.process_time()
    fn()
    return time.process_time() - t


def _same(a, b) -> bool:
    return (
        np.array_equal(a.x, b.x) and a.fun == b.fun and a.nfev == b.nfev
        and a.message == b.message
    )  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--before", default=BEFORE)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--calls", type=int, default=200, help="graph solves per timing")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        old_problem, old_solvers, old_scenario = _before(args.before, Path(tmp))
        print(f"{'case':<24}{'before s':>10}{'after s':>10}{'ratio':>8}  same")
        for scene in ("single-disk", "cluttered"):
            p = SplinePathProblem(load_scenario(scene))
            old, new = old_solvers.GraphRoutes(), GraphRoutes()
            same = _same(old.solve(p, rng=1), new.solve(p, rng=1))
            _report(f"graph {scene}", args, same,
                    lambda: [old.solve(p, rng=1) for _ in range(args.calls)],
                    lambda: [new.solve(p, rng=1) for _ in range(args.calls)])  # fmt: skip
        for scene in ("paper", "cluttered"):
            text = (ROOT / "scenarios" / "library" / f"{scene}.toml").read_text()
            po = old_problem.SplinePathProblem(old_scenario.scenario_from_toml(text))
            pn = SplinePathProblem(load_scenario(scene))
            so = Polished(old_solvers.GraphRoutes(), old_problem.IpoptSettings(routes=4))
            sn = Polished(GraphRoutes(), IpoptSettings(routes=4))
            same = _same(so.solve(po, rng=1), sn.solve(pn, rng=1))
            _report(f"graph+ipopt {scene}", args, same,
                    lambda so=so, po=po: so.solve(po, rng=1),
                    lambda sn=sn, pn=pn: sn.solve(pn, rng=1))  # fmt: skip


def _report(case: str, args, same: bool, run_old, run_new) -> None:
    a, b = [], []
    for _ in range(args.repeats):  # alternate, so load changes hit both alike
        a.append(_cpu(run_old))
        b.append(_cpu(run_new))
    ta, tb = min(a), min(b)
    print(f"{case:<24}{ta:>10.4f}{tb:>10.4f}{tb / ta:>8.3f}  {same}", flush=True)


if __name__ == "__main__":
    main()
