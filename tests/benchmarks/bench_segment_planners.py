"""Benchmark: the planners with the IPOPT setting ``segments = "adaptive"`` against the same
planners at 5 segments (the registered default), in the same run.

Per scene (the 4 shipped ones and the first generated ``hard-NN`` scenes, built through the
problem kinds ``scenario`` and ``generated`` as a study builds them) and seed: ``vpso+ipopt``
and ``graph+ipopt`` (deterministic: seed 0 only), each plain and with ``segments="adaptive"``.
The figures are those a study stores (``SCENARIO.measure``: the refined ``x`` measured on its
own finer problem): the gap to the exact optimum, feasibility, the splines of the result,
and the CPU seconds of the plan (``time.process_time``, the least of ``--repeat`` plans; wall
beside it), as a ratio to the 5-segment plan of the same scene and seed.

A warm-up plan of each planner and mode on ``paper`` builds the NLP shapes first, and each
scene's cached routes (``problem_routes``, ``optimal_routes``) are computed before its plans
(not timed), so the first mode timed does not pay what the second reuses.
The machine is shared: read the ratios, measured in the same run.

Target (issue 21): median gap <= 0.05 % with adaptive segments at <= 2x the 5-segment time.

Run: ``.venv/bin/python tests/benchmarks/bench_segment_planners.py [--hard N] [--seeds K]``
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from planners import make_solver, problem_kind
from scenarios import SCENARIO
from scenarios._route_graph import optimal_routes, problem_routes

SHIPPED = ("paper", "cluttered", "single-disk", "corridor")
PLANNERS = ("vpso+ipopt", "graph+ipopt")
MODES = (5, "adaptive")


def scenes(hard: int) -> list:
    out = []
    for name in SHIPPED:
        kind = problem_kind("scenario")
        out.append(kind.build(kind.parse({"scenario": name}, "bench", Path("."))))
    for i in range(hard):
        kind = problem_kind("generated")
        out.append(kind.build(kind.parse({"generated": f"hard-{i:02d}"}, "bench", Path("."))))
    return out


def plan(problem, planner: str, mode, seed: int, repeat: int = 1) -> dict:
    """One plan's stored figures, its CPU and wall seconds the least of ``repeat`` plans."""
    solver = make_solver(planner, segments=mode)
    cpu = wall = float("inf")
    for _ in range(repeat):
        c, w = time.process_time(), time.perf_counter()
        result = solver.solve(problem, rng=seed)
        cpu, wall = min(cpu, time.process_time() - c), min(wall, time.perf_counter() - w)
    m = SCENARIO.measure(problem, result)
    gap = 100 * m["optimality_gap"] if m["feasible"] else float("nan")
    return {"gap": gap, "feasible": bool(m["feasible"]), "S": len(result.x) // 4,
            "cpu": cpu, "wall": wall}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hard", type=int, default=8, help="generated hard-NN scenes (default 8)")
    ap.add_argument("--seeds", type=int, default=2, help="vpso+ipopt seeds per scene")
    ap.add_argument("--repeat", type=int, default=2, help="timed plans each (the least kept)")
    args = ap.parse_args()
    warm = scenes(0)[0]
    for planner in PLANNERS:
        for mode in MODES:
            plan(warm, planner, mode, 0)
    rows = []
    print(f"{'scene':<13}{'planner':<13}{'seed':>4}{'gap 5':>9}{'gap ad':>9}{'S':>4}"
          f"{'cpu 5':>8}{'cpu ad':>8}{'x cpu':>7}{'wall ad':>8}")  # fmt: skip
    for problem in scenes(args.hard):
        problem_routes(problem, 4), optimal_routes(problem)
        for planner in PLANNERS:
            for seed in range(args.seeds if planner.startswith("vpso") else 1):
                a, b = (plan(problem, planner, mode, seed, args.repeat) for mode in MODES)
                rows.append({"planner": planner, "a": a, "b": b})
                print(
                    f"{problem.name:<13}{planner:<13}{seed:>4}{a['gap']:>8.4f}%{b['gap']:>8.4f}%"
                    f"{b['S']:>4}{a['cpu']:>8.3f}{b['cpu']:>8.3f}{b['cpu'] / a['cpu']:>7.2f}"
                    f"{b['wall']:>8.3f}",
                    flush=True,
                )
    print("\nper planner (gap % of feasible plans; CPU ratio adaptive / 5 segments, same plan):")
    for planner in PLANNERS:
        mine = [r for r in rows if r["planner"] == planner]
        for key, label in (("a", "5 segments"), ("b", "adaptive")):
            gaps = [r[key]["gap"] for r in mine if r[key]["feasible"]]
            feas = sum(r[key]["feasible"] for r in mine)
            print(
                f"  {planner:<12} {label:<11}: feasible {feas}/{len(mine)}, gap median "
                f"{statistics.median(gaps):.4f}%, worst {max(gaps):.4f}%, CPU median "
                f"{statistics.median(r[key]['cpu'] for r in mine):.3f} s"
            )
        ratios = [r["b"]["cpu"] / r["a"]["cpu"] for r in mine]
        total = sum(r["b"]["cpu"] for r in mine) / sum(r["a"]["cpu"] for r in mine)
        print(
            f"  {planner:<12} CPU ratio: median {statistics.median(ratios):.2f}, worst "
            f"{max(ratios):.2f}, total {total:.2f}"
        )


if __name__ == "__main__":
    main()
