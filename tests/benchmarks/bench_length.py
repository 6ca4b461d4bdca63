"""Benchmark: the former and the new path length and kernels, speed and accuracy.

Run ``.venv/bin/python tests/benchmarks/bench_length.py [--splines N]``. It prints

- the time of one paper solve (VPSO, 20 particles x 100 iterations, the ``paper`` scenario)
  with the former switches (``LENGTH_METHOD = "gauss-legendre-32"``,
  ``BATCH_INDEPENDENT = False``), the new defaults, and the two mixed settings, measured in
  the same run, interleaved, as the best CPU time of several repeats (the machine is shared),
  with the ratio new / former;
- the largest relative error of the former and the new length, against the adaptive
  ``scipy.integrate.quad`` reference of ``tests/scenarios/test_spline.py``, on its random
  splines (1,000 by default: near-cusps, vanishing and nearly cancelling tangents, plain).
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from planners import make_solver  # noqa: E402
from scenarios import SplinePathProblem, _clearance, _spline, load_scenario  # noqa: E402

SETTINGS = {
    "former (GL-32, BLAS kernels)": ("gauss-legendre-32", False),
    "GL-32, batch-independent": ("gauss-legendre-32", True),
    "adaptive, BLAS kernels": ("adaptive", False),
    "new (adaptive, batch-independent)": ("adaptive", True),
}


def use(setting: tuple[str, bool]) -> None:
    _spline.LENGTH_METHOD, _clearance.BATCH_INDEPENDENT = setting


def solve_times(rounds: int = 5, repeat: int = 3) -> dict[str, float]:
    """Best CPU seconds of one paper solve per setting, the settings interleaved."""
    problem = SplinePathProblem(load_scenario("paper"))
    solver = make_solver("vpso", iterations=100)
    best = dict.fromkeys(SETTINGS, np.inf)
    for setting in SETTINGS.values():  # warm-up (caches, imports)
        use(setting)
        solver.solve(problem, rng=1)
    for _ in range(rounds):
        for name, setting in SETTINGS.items():
            use(setting)
            for _ in range(repeat):
                t = time.process_time()
                solver.solve(problem, rng=1)
                best[name] = min(best[name], time.process_time() - t)
    use(SETTINGS["new (adaptive, batch-independent)"])
    return best


def length_errors(n: int) -> dict[str, float]:
    spec = importlib.util.spec_from_file_location(
        "test_spline", ROOT / "tests" / "scenarios" / "test_spline.py"
    )
    test_spline = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(test_spline)
    splines = test_spline.random_splines(7, n)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = np.array([test_spline.quad_length(K, T) for K, T in splines])
    K, T = np.stack([k for k, _ in splines]), np.stack([t for _, t in splines])
    out = {}
    for method in ("gauss-legendre-32", "adaptive"):
        _spline.LENGTH_METHOD = method
        out[method] = float(np.max(np.abs(_spline.path_length(K, T) - ref) / ref))
    _spline.LENGTH_METHOD = "adaptive"
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--splines", type=int, default=1000)
    args = parser.parse_args()
    times = solve_times()
    former = times["former (GL-32, BLAS kernels)"]
    print("paper solve (VPSO 20 x 100, 5 splines, 7 point obstacles), best CPU time:")
    for name, t in times.items():
        print(f"  {name:36s} {t * 1e3:7.2f} ms   ratio to former {t / former:5.2f}")
    errors = length_errors(args.splines)
    print(f"\nmax relative length error on {args.splines} random splines (reference: quad):")
    for method, e in errors.items():
        print(f"  {method:36s} {e:.2e}")


if __name__ == "__main__":
    main()
