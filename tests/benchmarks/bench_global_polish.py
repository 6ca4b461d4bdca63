"""Benchmark: the global polish of ``vpso+ipopt`` (``IpoptSettings.graph_routes``).

``vpso+ipopt`` (VPSO, 100 iterations, ``routes=2``) polishes from the swarm's 2 best route
classes; with ``graph_routes = g`` the visibility graph's ``g`` shortest routes of distinct
classes, fitted to splines, join the starts (a class a swarm start covers only when that
start's polish failed). Every ``g`` runs the same VPSO runs (same seeds), so the comparison is
paired. Scenes: ``paper``, ``cluttered``, ``single-disk``, ``corridor`` and 4 generated ones
(``generate_scenario(n, 100 + i)`` with ``n`` in 8, 12, 16, 20), or with ``--hard`` 4 scenes
of 24-30 larger disks (``HARD``); ``--seeds`` seeds each.

Figures per ``g``: the certified share (the polish was accepted and the path is feasible), the
median and worst optimality gap against the exact optimum over the feasible final paths, how
often the final path is in an optimal route class, and the CPU time per plan
(``time.process_time`` around one ``solve``; the NLP is built before any timing). The machine
is shared: read the medians.

Run: ``cd /work/main && .venv/bin/python tests/benchmarks/bench_global_polish.py [--seeds 5]``
"""

from __future__ import annotations

import argparse
import statistics
import time

from planners import make_solver
from planners.paths import IpoptSettings, path_nlp
from scenarios import SplinePathProblem, generate_scenario, load_scenario
from scenarios._route_graph import optimal_routes

SHIPPED = ("paper", "cluttered", "single-disk", "corridor")
GENERATED = (8, 12, 16, 20)
#: Harder generated scenes (``--hard``): more and larger disks, so near-tied routes compete.
HARD = ((24, (0.3, 1.0)), (28, (0.2, 1.2)), (30, (0.4, 0.9)), (30, (0.1, 1.4)))


def scenes(hard: bool = False) -> list[SplinePathProblem]:
    if hard:
        return [
            SplinePathProblem(generate_scenario(n, 200 + i, radius_range=r, name=f"hard-{i}"))
            for i, (n, r) in enumerate(HARD)
        ]
    out = [SplinePathProblem(load_scenario(name)) for name in SHIPPED]
    for i, n in enumerate(GENERATED):
        out.append(SplinePathProblem(generate_scenario(n, 100 + i, name=f"gen-{n}")))
    return out


def plan(problem: SplinePathProblem, g: int, seed: int) -> dict:
    solver = make_solver("vpso+ipopt", graph_routes=g)
    t0 = time.process_time()
    run = solver.solve(problem, rng=seed)
    cpu = time.process_time() - t0
    m = problem.for_path(run.x).metrics(run.x)
    return {
        "certified": bool(run.extra["polish_accepted"] and m["feasible"]),
        "feasible": m["feasible"],
        "gap": m["optimality_gap"],
        "optimal_class": problem.for_path(run.x).route(run.x) in optimal_routes(problem),
        "swarm_optimal": run.extra.get("swarm_route_optimal"),
        "start": run.extra.get("polish_start"),
        "cpu": cpu,
    }


def summary(rows: list[dict]) -> str:
    gaps = [r["gap"] for r in rows if r["feasible"]]
    n = len(rows)
    cert = sum(r["certified"] for r in rows) / n
    opt = sum(r["optimal_class"] for r in rows) / n
    med = statistics.median(gaps) * 100 if gaps else float("nan")
    worst = max(gaps) * 100 if gaps else float("nan")
    cpu = statistics.median(r["cpu"] for r in rows)
    return (
        f"certified {cert:6.1%}  optimal class {opt:6.1%}  gap median {med:.3f}% "
        f"worst {worst:.3f}%  cpu/plan median {cpu:.2f} s, max {max(r['cpu'] for r in rows):.2f} s"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--graph-routes", type=int, nargs="+", default=[0, 1, 2, 4])
    ap.add_argument("--hard", action="store_true", help="the harder generated scenes instead")
    args = ap.parse_args()
    problems = scenes(args.hard)
    for p in problems:
        path_nlp(p, IpoptSettings())  # the one-off build, outside the timing
        optimal_routes(p)
    rows: dict[int, list[dict]] = {g: [] for g in args.graph_routes}
    for p in problems:
        for g in args.graph_routes:
            got = [plan(p, g, seed) for seed in range(args.seeds)]
            rows[g] += got
            print(f"{p.name:12s} g={g}: {summary(got)}", flush=True)
    swarm = [r["swarm_optimal"] for r in rows[args.graph_routes[0]]]
    print(f"\nVPSO's best in an optimal class: {sum(swarm) / len(swarm):.1%} of runs")
    for g in args.graph_routes:
        print(f"all scenes  g={g}: {summary(rows[g])}")


if __name__ == "__main__":
    main()
