"""Speed of DE and Nelder-Mead on the one driver against the code before it, in the same run.

Run: ``.venv/bin/python tests/benchmarks/bench_scipy_steps.py [--before COMMIT] [--repeats 5]``

The planners package of ``COMMIT`` (default 292f9a6: DE and Nelder-Mead inside scipy's own
loop) is extracted with ``git archive`` and imported as ``planners_before``, so both are
timed in one process on the same problem and seed, alternately, by CPU time
(``time.process_time``: the machine is shared), the best of ``--repeats``. Beside them,
scipy called directly on the bare problem (its ``differential_evolution`` vectorised,
``minimize(method="Nelder-Mead")``): the floor any adapter pays on top of. It prints each
ratio after / before (target: <= 1.03) and checks that both give the same ``x``, ``fun``,
``nfev`` and ``nit``. The ratio is the median of the ratios of back-to-back pairs (the
ratio of the best times beside it), with the wall times. ``--handover`` also times what a
helper thread's hand-over costs (DE stepped by hand; scipy's own Nelder-Mead loop in a
thread, the option not taken).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from _before import package_at

import planners
from scenarios import bbob_problem, benchmark

ROOT = Path(__file__).resolve().parents[2]
BEFORE = "292f9a6"  # DE and Nelder-Mead before they stepped

CASES = [
    ("sphere5", "DifferentialEvolution", {"popsize": 15}),
    ("sphere20", "DifferentialEvolution", {"popsize": 15, "maxiter": 150}),
    ("bbob-f3-10", "DifferentialEvolution", {"popsize": 15, "maxiter": 150}),
    ("sphere5", "NelderMead", {"max_nfev": 2000, "xatol": 0.0, "fatol": 0.0}),
    ("sphere20", "NelderMead", {"max_nfev": 20000, "xatol": 0.0, "fatol": 0.0}),
    ("bbob-f3-10", "NelderMead", {"max_nfev": 5000, "start": "random"}),
]


def _problems() -> dict:
    """Sphere in 5-D and 20-D (an evaluation of a few us: the adapter's own cost shows) and
    BBOB f3 (separable Rastrigin) in 10-D."""
    return {
        "sphere5": benchmark("sphere", 5, 1),
        "sphere20": benchmark("sphere", 20, 1),
        "bbob-f3-10": bbob_problem(3, 10, 1),
    }


def _before(commit: str, where: Path):
    """The planners package of ``commit``, imported as ``planners_before``."""
    package_at(commit, "planners", where)
    import planners_before

    return planners_before


def _direct(cls: str, params: dict, problem) -> None:
    """scipy on the bare problem, no adapter (the same options and seed)."""
    from scipy.optimize import Bounds, differential_evolution, minimize

    lower, upper = problem.lower, problem.upper
    if cls == "DifferentialEvolution":
        differential_evolution(
            lambda x: problem.evaluate(x.T),
            list(zip(lower, upper, strict=True)),
            popsize=params["popsize"],
            maxiter=params.get("maxiter", 1000),
            polish=False,
            updating="deferred",
            vectorized=True,
            rng=np.random.default_rng(0),
        )
        return
    x0 = lower + 0.5 * (upper - lower)
    if params.get("start") == "random":
        x0 = lower + np.random.default_rng(0).random(lower.size) * (upper - lower)
    options = {"maxfev": params["max_nfev"]}
    options.update({k: params[k] for k in ("xatol", "fatol") if k in params})
    minimize(
        lambda x: float(problem.evaluate(x[None, :])[0]),
        x0,
        method="Nelder-Mead",
        bounds=Bounds(lower, upper),
        options=options,
    )


def _by_hand(driven, problem) -> None:
    while not driven.finished:
        X = driven.ask()
        driven.tell(X, problem.evaluate(X))


def _nm_threaded(params: dict, problem) -> None:
    """Option (b), not taken: scipy's own Nelder-Mead loop in a helper thread, each point
    handed over (:class:`~planners._loop_run.LoopRun`), stepped by the driver."""
    from scipy.optimize import Bounds, minimize

    from planners._driver import Driven, drive
    from planners._loop_run import LoopRun
    from planners._termination import MaxEvaluations

    lower, upper = problem.lower, problem.upper
    options = {"maxfev": params["max_nfev"], "xatol": 0.0, "fatol": 0.0}

    def loop(objective):
        return minimize(
            lambda x: float(objective(x[None, :])[0]),
            lower + 0.5 * (upper - lower),
            method="Nelder-Mead",
            bounds=Bounds(lower, upper),
            options=options,
        )

    class Points(LoopRun):
        def told(self, f):
            self.nit += 1

    driven = Driven(
        "nm-thread",
        problem,
        lambda p, gens: Points(loop, threaded=True),
        [0],
        MaxEvaluations(params["max_nfev"]),
    )
    try:
        drive(driven, problem)
    finally:
        driven.run.close()


def _handover(problems: dict, repeats: int) -> None:
    """What a thread hand-over costs: DE stepped by hand (scipy's loop in a helper thread,
    one round trip per generation) and option (b) for Nelder-Mead, against ``solve``."""
    head = f"{'hand-over (a thread round trip per call)':<42} {'solve s':>9} {'thread s':>9}"
    print(f"\n{head} {'ratio':>9}")
    for key, cls, params in CASES:
        f = problems[key]
        if cls == "DifferentialEvolution":
            solver = planners.DifferentialEvolution(**params)
            threaded = lambda: _by_hand(solver.start(f, rng=0), f)  # noqa: E731
        elif "start" not in params:
            solver = planners.NelderMead(**params)
            threaded = lambda: _nm_threaded(params, f)  # noqa: E731
        else:
            continue
        inline = threaded_s = np.inf
        for _ in range(repeats):
            inline = min(inline, _cpu(lambda: solver.solve(f, rng=0), 1))
            threaded_s = min(threaded_s, _cpu(threaded, 1))
        name = f"{cls} {key}"[:42]
        print(f"{name:<42} {inline:9.3f} {threaded_s:9.3f} {threaded_s / inline:9.3f}")


def _cpu(fn, repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        t = time.process_time()
        fn()
        best = min(best, time.process_time() - t)
    return best


def _both(fn) -> tuple[float, float]:
    """``(cpu, wall)`` seconds of one call."""
    c, w = time.process_time(), time.perf_counter()
    fn()
    return time.process_time() - c, time.perf_counter() - w


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", default=BEFORE)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--only", default="", help="run the cases whose name contains this")
    parser.add_argument("--handover", action="store_true", help="also time the thread hand-over")
    args = parser.parse_args(argv)
    problems = _problems()
    worst = 0.0
    with tempfile.TemporaryDirectory() as tmp:
        old = _before(args.before, Path(tmp))
        print(f"{'case':<42} {'before s':>9} {'after s':>9} {'scipy s':>9} {'after/before':>13}")
        for key, cls, params in [c for c in CASES if args.only in f"{c[1]} {c[0]}"]:
            f = problems[key]
            new_s, old_s = getattr(planners, cls)(**params), getattr(old, cls)(**params)
            a, b = new_s.solve(f, rng=0), old_s.solve(f, rng=0)
            same = (a.fun, a.nfev, a.nit) == (b.fun, b.nfev, b.nit) and np.array_equal(a.x, b.x)
            before = after = direct = wall_before = wall_after = np.inf
            pairs = []
            for _ in range(args.repeats):  # alternate, so a busy spell hits both
                c0, w = _both(lambda: old_s.solve(f, rng=0))
                before, wall_before = min(before, c0), min(wall_before, w)
                c1, w = _both(lambda: new_s.solve(f, rng=0))
                after, wall_after = min(after, c1), min(wall_after, w)
                pairs.append(c1 / c0)
                direct = min(direct, _cpu(lambda: _direct(cls, params, f), 1))
            # The median of the back-to-back pairs' ratios: steadier than the ratio of the
            # best times when the machine is busy (both are printed).
            ratio = float(np.median(pairs))
            worst = max(worst, ratio)
            name = f"{cls} {key} {params}"[:42]
            flag = "" if same else "  DIFFERENT RESULT"
            print(
                f"{name:<42} {before:9.3f} {after:9.3f} {direct:9.3f} {ratio:13.3f}"
                f"   (best {after / before:.3f}, paired median {np.median(pairs):.3f};"
                f" wall {wall_before:.3f} -> {wall_after:.3f}){flag}"
            )
    print(f"worst ratio {worst:.3f} (target <= 1.03)")
    if args.handover:
        _handover(problems, args.repeats)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
