"""Benchmark: the planners on the shipped scenes and the 20 shipped hard generated ones.

Scenes: ``paper``, ``single-disk``, ``corridor``, ``cluttered`` and ``hard-00`` .. ``hard-19``
(:func:`scenarios.generate_hard_scenario`, seeds 0-19: two walls with gaps of 0.03-0.17
between inflated disks, a second route within 0.05-2% of the best, 16-30 disks of mixed
radii), ``--seeds`` seeds each. Planners: ``vpso+ipopt`` (registered defaults), the same
with ``init_routes = 0.25``, ``graph+ipopt``, VPSO (100 iterations) with ``init_routes =
0.25`` and plain, and BIT* at 0.1 s and 1 s (polylines, measured exactly as they are).

Figures per planner: the certified-feasible share (exact clearance >= d_safe and inside the
map; for the polished planners the polish was also accepted), the median and worst gap to the
exact optimum L* over the feasible paths, the CPU time per plan (``time.process_time``
around one ``solve``; the NLP of each scene shape is built before any timing), and each as a
ratio to BIT* 0.1 s measured in the same run. Then, on ``cluttered`` with 20 seeds (issue 21,
item 6): how often VPSO (100 iterations) ends feasible, plain and with ``init_routes``, under
the paper's fitness and ``feasible-first``.

The machine is shared: read the medians, and the CPU time beside the wall time.

Measured (5 seeds, 24 scenes, the test suite running on the other core for part of the run;
CPU per plan, median, and its ratio to BIT* 0.1 s in the same run): ``vpso+ipopt`` 100%
certified, gap median 0.137%, worst 0.522% (hard-14), 0.207 s (1.90x; mean 0.284 s); with
pruning off (``vpso+ipopt-all``) median 0.119%, same worst, at 1.37 s; with adaptive segments
100%, 0.016%, worst 0.168% (hard-17), 0.309 s (1.49x the 5-segment time); ``graph+ipopt``
100%, 0.137%, 0.522%, 0.120 s (1.10x), adaptive 0.016% at 0.199 s; VPSO alone 61.7% feasible
(hybrid ``init_routes = 0.25``: 95.8%), 0.11 s; BIT* 0.1 s 93.3%, 0.687%, worst 37%, 0.109
s; BIT* at 0.3 CPU-s 95.8%, 0.489%; BIT* 1 s 95.8%, 0.335%, worst 1.30%, 1.02 s: it beats
the 5-spline planners' median on one scene (hard-14: 0.42% against 0.52%), the adaptive ones
on none; on hard-17 no BIT* run was feasible. Cluttered, 20 seeds: VPSO feasible 15/20
(feasible-first 13/20), hybrid 20/20 (20/20). ``classes_kept`` (the pruning bound's
premise): 131 of 136 certified polishes end in their start's class, 4 shorter than its bound.

Run: ``PYTHONPATH=. .venv/bin/python tests/benchmarks/bench_scenes.py [--seeds 5] [--scenes 24]``
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from planners import make_solver
from planners.paths import IpoptSettings
from planners.paths._nlp_shape import build_seconds
from scenarios import SCENARIO, SplinePathProblem, load_scenario
from scenarios._generate import GENERATED, hard_scenes

SHIPPED = ("paper", "single-disk", "corridor", "cluttered")
PLANNERS = {
    "vpso+ipopt": ("vpso+ipopt", {}),
    "vpso+ipopt-all": ("vpso+ipopt", {"prune": False}),
    "vpso+ipopt-adapt": ("vpso+ipopt", {"segments": "adaptive"}),
    "graph+ipopt": ("graph+ipopt", {}),
    "graph+ipopt-adapt": ("graph+ipopt", {"segments": "adaptive"}),
    "vpso-routes+ipopt": ("vpso+ipopt", {"init_routes": 0.25}),
    "vpso-routes": ("vpso", {"iterations": 100, "init_routes": 0.25}),
    "vpso": ("vpso", {"iterations": 100}),
    "bitstar-0.1s": ("ompl-bitstar", {"time_limit": 0.1}),
    "bitstar-0.3s-cpu": ("ompl-bitstar", {"time_limit": 0.3, "clock": "cpu"}),
    "bitstar-1s": ("ompl-bitstar", {"time_limit": 1.0}),
}
POLISHED = tuple(k for k, (name, _) in PLANNERS.items() if name.endswith("+ipopt"))


def problems(n: int) -> list[SplinePathProblem]:
    out = [SplinePathProblem(load_scenario(s)) for s in SHIPPED]
    for name in hard_scenes():
        out.append(GENERATED.build(GENERATED.parse({"generated": name}, "bench", None)))
    return out[:n]


def plan(problem: SplinePathProblem, label: str, solver, seed: int) -> dict:
    t0, w0 = time.process_time(), time.perf_counter()
    res = solver.solve(problem, rng=seed)
    cpu, wall = time.process_time() - t0, time.perf_counter() - w0
    m = SCENARIO.measure(problem, res)
    ok = bool(m["feasible"]) and (label not in POLISHED or bool(res.extra["polish_accepted"]))
    return {"certified": ok, "gap": m["optimality_gap"], "cpu": cpu, "wall": wall}


def summary(rows: list[dict]) -> dict:
    gaps = [100 * r["gap"] for r in rows if r["certified"]]
    nan = float("nan")
    return {
        "certified": sum(r["certified"] for r in rows) / len(rows),
        "median": statistics.median(gaps) if gaps else nan,
        "worst": max(gaps) if gaps else nan,
        "cpu": statistics.median(r["cpu"] for r in rows),
        "cpu_mean": statistics.fmean(r["cpu"] for r in rows),
        "wall": statistics.median(r["wall"] for r in rows),
    }


def show(label: str, s: dict, base: dict) -> str:
    return (
        f"{label:17s} certified {s['certified']:6.1%}  gap median {s['median']:.3f}% "
        f"(x{s['median'] / base['median']:.2f})  worst {s['worst']:.3f}% "
        f"(x{s['worst'] / base['worst']:.2f})  cpu/plan median {s['cpu']:.3f} s "
        f"(x{s['cpu'] / base['cpu']:.2f}) mean {s['cpu_mean']:.3f} s  wall {s['wall']:.3f} s"
    )


def classes_kept(scenes: list[SplinePathProblem], seeds: int) -> None:
    """Whether a certified polish ends in its start's route class (what the pruning bound,
    ``start_bounds``, assumes): from the graph's 4 routes and VPSO's best (``seeds`` seeds)
    of every scene, and whether its length is at least the start's bound."""
    settings = IpoptSettings()
    kept = certified = below = 0
    for p in scenes:
        X = list(p.route_starts(4))
        X += [make_solver("vpso", iterations=100).solve(p, rng=s).x for s in range(seeds)]
        bounds = p.start_bounds(settings, np.stack(X))
        for x0, bound in zip(X, bounds, strict=True):
            pol = p.polish(x0, settings)
            if pol.success:
                q = p if pol.problem is None else pol.problem  # retried on more splines
                certified += 1
                kept += q.route(pol.x) == p.route(x0)
                below += q.metrics(pol.x)["length"] < bound
    print(
        f"polish keeps its start's class: {kept} of {certified} certified polishes "
        f"({len(scenes)} scenes, 4 graph routes and {seeds} VPSO results each); "
        f"shorter than the start's bound: {below}"
    )


def cluttered(runs: int) -> None:
    """VPSO's feasible share on cluttered: plain and hybrid, paper and feasible-first."""
    for fitness in ("paper", "feasible-first"):
        p = SplinePathProblem(load_scenario("cluttered"), fitness=fitness)
        for share in (0.0, 0.25):
            res = make_solver("vpso", iterations=100, init_routes=share).solve_many(
                p, list(range(runs))
            )
            k = sum(bool(p.metrics(r.x)["feasible"]) for r in res)
            print(f"cluttered {fitness:14s} init_routes={share:4.2f}: feasible {k}/{runs}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--scenes", type=int, default=24)
    ap.add_argument("--planners", nargs="+", default=list(PLANNERS), choices=list(PLANNERS))
    ap.add_argument("--no-cluttered", action="store_true", help="skip the 20-seed cluttered part")
    ap.add_argument("--no-classes", action="store_true", help="skip the class-kept check")
    args = ap.parse_args()
    if not args.no_cluttered:
        cluttered(20)
    scenes = problems(args.scenes)
    solvers = {k: make_solver(n, **kw) for k, (n, kw) in PLANNERS.items() if k in args.planners}
    t_build = time.process_time()
    for p in scenes:  # the one-off builds (NLP shapes, route graphs), outside the timing
        for label in ("graph+ipopt", "vpso+ipopt-adapt"):
            if label in solvers:
                solvers[label].solve(p, rng=10_000)
    print(
        f"warm-up (NLP shapes, graphs): {time.process_time() - t_build:.2f} CPU-s for "
        f"{len(scenes)} scenes; NLP shapes built in {build_seconds():.2f} s"
    )
    rows: dict[str, list[dict]] = {k: [] for k in solvers}
    for p in scenes:
        for label, solver in solvers.items():
            rows[label] += [plan(p, label, solver, seed) for seed in range(args.seeds)]
        last = {k: summary(v[-args.seeds :]) for k, v in rows.items()}
        line = ", ".join(
            f"{k} {s['median']:.2f}% ({round(s['certified'] * args.seeds)}/{args.seeds})"
            for k, s in last.items()
        )
        print(f"{p.name:12s} median gap (certified): {line}", flush=True)
    sums = {k: summary(v) for k, v in rows.items()}
    base = sums.get("bitstar-0.1s", next(iter(sums.values())))
    print(f"\n{len(scenes)} scenes x {args.seeds} seeds; ratios to bitstar-0.1s in this run")
    for label, s in sums.items():
        print(show(label, s, base))
    print("\ngap against CPU (medians; + beats bitstar-0.1s on gap, = at no more CPU):")
    for label, s in sorted(sums.items(), key=lambda kv: kv[1]["cpu"]):
        wins = "+" if s["median"] < base["median"] else " "
        wins += "=" if s["cpu"] <= base["cpu"] else " "
        print(f"  {wins} {label:17s} {s['cpu']:7.3f} CPU-s  {s['median']:.3f}%")
    if not args.no_classes:
        classes_kept(scenes, 2)


if __name__ == "__main__":
    main()
