"""Benchmark: VPSO then IPOPT refinement (``vpso+ipopt``) on shipped and generated scenarios.

For every scenario (the four shipped ones and 20 from ``generate_scenario(k, rng)``) and 10
seeds: VPSO with the paper's 100 iterations, then the certified IPOPT refinement. Printed:

- the fraction of VPSO routes that were feasible before refinement, the fraction of final
  paths that are feasible (exact clearance), and the fraction of refinements accepted and
  certified (clearance strictly above ``d_safe``) among the feasible VPSO routes;
- the median and worst optimality gap against the exact shortest path
  (``scenario_optimum``), before and after refinement, over the feasible final paths;
- the median refinement time per path, the time to build the NLP (once per scenario,
  reported apart), and the refinement time as a ratio to VPSO's time on the same run (the
  machine is shared: ratios are steadier than seconds).

Targets: 100 % certified wherever the VPSO route is feasible; median gap <= 1 %; refinement
<= 0.3 s per path on ``paper``. The gap is against the global optimum: a VPSO route in a
longer homotopy class stays in it, since the refinement is local.

Run: ``cd /work/main && .venv/bin/python tests/benchmarks/bench_refine.py [--quick]``
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from planners import make_solver  # noqa: E402
from planners.paths import path_nlp  # noqa: E402
from scenarios import SplinePathProblem, generate_scenario, list_scenarios, load_scenario  # noqa: E402


def scenarios(n_generated: int, seed: int = 2024) -> list:
    rng = np.random.default_rng(seed)
    out = [load_scenario(name) for name in list_scenarios()]
    for i, k in enumerate(rng.integers(3, 16, n_generated)):
        out.append(generate_scenario(int(k), rng, name=f"gen{i:02d}-{k}"))
    return out


def run_scenario(scn, seeds: list[int], solver) -> dict:
    problem = SplinePathProblem(scn)
    t = time.perf_counter()
    path_nlp(problem, solver.settings)  # build once, timed apart from the solves
    build = time.perf_counter() - t
    rows = []
    bases = solver.base.solve_many(problem, seeds)  # the same swarm runs as inside the solver
    for base, run in zip(bases, solver.solve_many(problem, seeds), strict=True):
        mb, mr, e = problem.metrics(base.x), problem.for_path(run.x).metrics(run.x), run.extra
        rows.append(
            {
                "seed_feasible": mb["feasible"],
                "seed_length": mb["length"],
                "feasible": mr["feasible"],
                "length": mr["length"],
                "optimality_gap": mr["optimality_gap"],
                "refine_accepted": e["polish_accepted"],
                "refine_reason": e["polish_reason"],
                "refine_time_s": e["polish_time_s"],
                "swarm_time_s": e["base_time_s"],
            }
        )
    return {"name": scn.name, "obstacles": scn.n_obstacles, "build_s": build, "rows": rows}


def _pct(x: float, digits: int = 1) -> str:
    return f"{100 * x:6.{digits}f}%"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="5 generated scenarios and 4 seeds")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--generated", type=int, default=20)
    args = ap.parse_args()
    n_seeds, n_gen = (4, 5) if args.quick else (args.seeds, args.generated)
    seeds = list(range(n_seeds))
    solver = make_solver("vpso+ipopt")
    swarm = solver.base
    print(
        f"vpso+ipopt, {swarm.particles} particles, {swarm.iterations} iterations, {n_seeds} seeds"
    )
    head = ["scenario", "O", "seed ok", "final ok", "cert|ok", "gap0 med", "gap med", "gap max"]
    head += ["refine s", "build s", "ref/swarm"]
    widths = [14, 4, 8, 9, 8, 9, 9, 9, 9, 8, 10]
    print("".join(f"{h:>{w}}" for h, w in zip(head, widths, strict=True)))
    everything = []
    for scn in scenarios(n_gen):
        res = run_scenario(scn, seeds, solver)
        rows = res["rows"]
        everything.append(res)
        seed_ok = [r["seed_feasible"] for r in rows]
        final_ok = [r["feasible"] for r in rows]
        cert = [r["refine_accepted"] for r, ok in zip(rows, seed_ok, strict=True) if ok]
        # Gap of the VPSO route: the optimum is length / (1 + gap) of the final path.
        gap0 = [
            r["seed_length"] / r["length"] * (1 + r["optimality_gap"]) - 1
            for r in rows
            if r["seed_feasible"]
        ]
        gaps = [r["optimality_gap"] for r in rows if r["feasible"]]
        t_ref = statistics.median(r["refine_time_s"] for r in rows)
        ratio = statistics.median(r["refine_time_s"] / r["swarm_time_s"] for r in rows)
        cells = [scn.name[:14], str(scn.n_obstacles), _pct(np.mean(seed_ok))]
        cells += [_pct(np.mean(final_ok)), _pct(np.mean(cert)) if cert else "-"]
        cells += [_pct(statistics.median(gap0), 2) if gap0 else "-"]
        cells += [_pct(statistics.median(gaps), 2) if gaps else "-"]
        cells += [_pct(max(gaps), 2) if gaps else "-"]
        cells += [f"{t_ref:.3f}", f"{res['build_s']:.3f}", f"{ratio:.1f}"]
        print("".join(f"{c:>{w}}" for c, w in zip(cells, widths, strict=True)), flush=True)

    rows = [r for res in everything for r in res["rows"]]
    ok = [r for r in rows if r["seed_feasible"]]
    gaps = [r["optimality_gap"] for r in rows if r["feasible"]]
    print()
    print(f"paths: {len(rows)}; VPSO route feasible: {_pct(len(ok) / len(rows))}")
    print(f"final path feasible (exact): {_pct(np.mean([r['feasible'] for r in rows]))}")
    cert = np.mean([r["refine_accepted"] for r in ok])
    print(f"refined and certified where the VPSO route was feasible: {_pct(cert)} (target 100%)")
    fixed = [r["refine_accepted"] for r in rows if not r["seed_feasible"]]
    if fixed:
        print(f"infeasible VPSO routes repaired by the refinement: {_pct(np.mean(fixed))}")
    gap0 = [r["seed_length"] / r["length"] * (1 + r["optimality_gap"]) - 1 for r in ok]
    print(
        f"optimality gap of feasible final paths: median {_pct(statistics.median(gaps), 3)}, "
        f"90th percentile {_pct(float(np.percentile(gaps, 90)), 2)}, worst {_pct(max(gaps), 2)}"
        f" (target median <= 1%); VPSO routes before refinement: median "
        f"{_pct(statistics.median(gap0), 2)}"
    )
    reasons: dict[str, int] = {}
    for r in ok:
        if not r["refine_accepted"]:
            key = r["refine_reason"].split("(")[0].strip()
            reasons[key] = reasons.get(key, 0) + 1
    for key, n in sorted(reasons.items(), key=lambda kv: -kv[1]):
        print(f"  rejected on a feasible route: {n} x {key}")
    paper = next(res for res in everything if res["name"] == "paper")
    t = [r["refine_time_s"] for r in paper["rows"]]
    print(
        f"paper: refinement median {statistics.median(t):.3f} s, max {max(t):.3f} s per path "
        f"(target <= 0.3 s); NLP build {paper['build_s']:.3f} s once"
    )
    print(f"all: median refinement {statistics.median(r['refine_time_s'] for r in rows):.3f} s")


if __name__ == "__main__":
    main()
