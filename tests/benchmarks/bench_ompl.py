"""OMPL's BIT* on the shipped and generated scenarios: feasibility, optimality gap, time.

Run: ``.venv/bin/python tests/benchmarks/bench_ompl.py [--seeds 5] [--budgets 0.1 1.0]``

Scenes: the 4 shipped scenarios and 5 generated ones (``generate_scenario(12, seed)`` for seeds
0..4). Every scene is planned with BIT* (exact segment-disk motion checks, path length
objective, no simplification) once per seed and time budget. Per scene and budget the table
gives the feasible rate (exact clearance, inside the map, start to goal), the median and worst
optimality gap against the exact optimum (feasible runs), the median wall-clock time, and how
often the path is in an optimal route class (its signature is that of a shortest class; the
two sides of ``single-disk`` tie).
"""

from __future__ import annotations

import argparse
import statistics

from planners.paths import ompl_plan
from scenarios import generate_scenario, list_scenarios, load_scenario, polyline_metrics
from scenarios._route_graph import k_shortest_routes


def scenes(n_generated: int) -> list:
    shipped = [load_scenario(name) for name in list_scenarios()]
    generated = [
        generate_scenario(12, seed, name=f"random-12-s{seed}") for seed in range(n_generated)
    ]
    return shipped + generated


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--generated", type=int, default=5)
    ap.add_argument("--budgets", type=float, nargs="+", default=[0.1, 1.0])
    ap.add_argument("--planner", default="bitstar")
    args = ap.parse_args()
    header = (
        f"{'scenario':<16} {'budget':>6} {'feasible':>8} {'med gap':>8} {'worst gap':>9} "
        f"{'med time':>8} {'opt class':>9}"
    )
    print(f"OMPL {args.planner}, {args.seeds} seeds per scene and budget")
    print(header)
    print("-" * len(header))
    totals: dict[float, list] = {b: [] for b in args.budgets}
    for scn in scenes(args.generated):
        best = k_shortest_routes(scn, 4)  # the optimal classes: ties (single-disk) count
        opt_sigs = {r.signature for r in best if r.length <= best[0].length * (1 + 1e-9)}
        for budget in args.budgets:
            rows = []
            for seed in range(args.seeds):
                res = ompl_plan(scn, args.planner, time_limit=budget, seed=seed)
                m = polyline_metrics(scn, res.points)
                rows.append((m["feasible"], m["optimality_gap"], res.time_s, m["signature"]))
            totals[budget] += rows
            print(line(scn.name, budget, rows, opt_sigs))
    print("-" * len(header))
    for budget in args.budgets:
        print(line("all", budget, totals[budget], None))


def line(name: str, budget: float, rows: list, opt_sigs: set[str] | None) -> str:
    feasible = [r for r in rows if r[0]]
    gaps = [r[1] for r in feasible]
    med = f"{100 * statistics.median(gaps):7.2f}%" if gaps else f"{'-':>8}"
    worst = f"{100 * max(gaps):8.2f}%" if gaps else f"{'-':>9}"
    t = statistics.median(r[2] for r in rows)
    if opt_sigs is None:
        cls = ""
    else:
        hits = sum(r[0] and r[3] in opt_sigs for r in rows)
        cls = f"{hits}/{len(rows)}"
    rate = f"{len(feasible)}/{len(rows)}"
    return f"{name:<16} {budget:>5.1f}s {rate:>8} {med} {worst} {t:>7.3f}s {cls:>9}"


if __name__ == "__main__":
    main()
