"""The paper report: run the shipped paper studies and write ``DIR/README.md``.

The report only reads the study stores (experiment and analysis are separate): it
runs ``paper-functions`` and ``paper-paths`` through the study harness into stores
inside ``DIR`` (so an interrupted report resumes), then builds tables (CSV beside the
Markdown), figures (PNG) and the claims section from those stores. Everything it shows
was computed by a study stage and stored: the runs, their histories, the initial swarm
of run 0 (Figure 3) and the tracking stage's flights (the tracking table, Figure 3).
"""

from __future__ import annotations

import logging
import math
import platform
import shlex
import sys
import time
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from planners import InputError

from ._plots import convergence_plot, default_targets, ecdf_plot
from ._store import read_history, read_meta, read_runs, read_tracking
from ._study import run_study
from ._studyfile import StudyConfig, load_study
from ._tables import comparison_table, summary_table, to_csv, to_markdown

__all__ = ["build_report", "QUICK", "Claim", "ReportOutcome"]

log = logging.getLogger(__name__)

#: --quick: runs per (problem, solver) and iterations for each study.
QUICK = {"paper-functions": (5, 200), "paper-paths": (5, 40)}

_MULTIMODAL = ("rastrigin", "griewank")
_CHECKPOINTS = (0.1, 0.25, 0.5, 1.0)


@dataclass(frozen=True)
class Claim:
    """One claim of the paper with the measured evidence and a verdict."""

    claim: str
    evidence: str
    verdict: str  # "supported", "not supported" or "mixed"


@dataclass(frozen=True)
class ReportOutcome:
    """What :func:`build_report` wrote, and what each study computed or found stored."""

    readme: Path
    claims: tuple[Claim, ...]
    studies: tuple[tuple[str, int, int], ...]  # (study name, runs computed, runs already stored)


def _save(fig: Figure, path: Path) -> str:
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=110)
    return path.name


def _versions() -> dict[str, str]:
    out = {"python": platform.python_version()}
    for pkg in ("swarmpath", "numpy", "scipy", "pandas", "matplotlib", "casadi"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def _run(
    cfg: StudyConfig,
    out: Path,
    quick: bool,
    workers: int | None,
    scheduler: str | None,
    progress: bool,
) -> tuple[StudyConfig, Path, Any]:
    if quick:
        runs, iterations = QUICK[cfg.name]
        cfg = cfg.with_overrides(runs=runs, iterations=iterations)
    db = out / f"{cfg.name}{'-quick' if quick else ''}.db"
    res = run_study(cfg, db, workers=workers, scheduler=scheduler, progress=progress)
    log.info("%s: %d runs computed, %d already stored", cfg.name, res.ran, res.skipped)
    return cfg, db, res


# -------------------------------------------------------------------------- functions
def _checkpoint_values(history: pd.DataFrame, frac: float) -> pd.DataFrame:
    """Best-so-far of every run after ``frac`` of its iterations, as a runs-like frame.

    A swarm run's history starts at ``n0`` evaluations (the initial swarm) and grows by
    ``n0`` per iteration, so iteration ``floor(frac * iterations)`` is at
    ``n0 * (floor(frac * iterations) + 1)`` evaluations; its best is the last stored
    point at or before that count (the history keeps the points where the best improved).
    """
    keys = ["problem", "solver", "run"]
    g = history.groupby(keys)["nfev"]
    n0, last = g.transform("min"), g.transform("max")
    at = n0 * (np.floor(frac * (last / n0 - 1)) + 1)
    before = history[history["nfev"] <= at]  # in study order, nfev increasing per run
    final = before.groupby(keys, sort=False).tail(1)
    out = final.rename(columns={"best": "fun"})[[*keys, "fun"]].assign(status="ok")
    return out.reset_index(drop=True)


def _function_claims(runs: pd.DataFrame, history: pd.DataFrame) -> list[Claim]:
    cells = []
    for frac in _CHECKPOINTS:
        table = comparison_table(_checkpoint_values(history, frac))
        table["checkpoint"] = frac
        cells.append(table)
    cmp = pd.concat(cells, ignore_index=True)
    cmp = cmp[(cmp["solver_a"] == "pso") & (cmp["solver_b"] == "vpso")]
    # verdict is PSO's; VPSO is better where PSO is "worse".
    vpso_better = (cmp["verdict"] == "worse").sum()
    vpso_worse = (cmp["verdict"] == "better").sum()
    n = len(cmp)
    evidence = (
        f"PSO against VPSO on {cmp['problem'].nunique()} function problems (30-D, textbook and "
        f"shifted), best-so-far compared at {', '.join(f'{int(100 * c)}%' for c in _CHECKPOINTS)} "
        f"of the budget with Mann-Whitney U and Holm correction: VPSO significantly better in "
        f"{vpso_better} of {n} comparisons, worse in {vpso_worse}, no significant difference "
        f"in {n - vpso_better - vpso_worse}."
    )
    if vpso_better >= 0.75 * n and vpso_worse == 0:
        verdict = "supported"
    elif vpso_better <= 0.25 * n or vpso_worse > vpso_better:
        verdict = "not supported"
    else:
        verdict = "mixed"
    c1 = Claim("VPSO converges faster than PSO.", evidence, verdict)

    final = cmp[cmp["checkpoint"] == 1.0].copy()
    final["multimodal"] = final["problem"].str.split("-").str[0].isin(_MULTIMODAL)
    # A12(pso, vpso) = P(PSO's value > VPSO's): the probability that VPSO ends lower.
    final["p_vpso_better"] = final["a12"]
    multi = final[final["multimodal"]]
    uni = final[~final["multimodal"]]
    mb = (multi["verdict"] == "worse").sum()
    e_multi, e_uni = multi["p_vpso_better"].mean(), uni["p_vpso_better"].mean()
    evidence2 = (
        f"On the multimodal functions (Rastrigin, Griewank: many local minima) VPSO's final "
        f"value is significantly better in {mb} of {len(multi)} problems; the probability that "
        f"a VPSO run ends below a PSO run (A12 of PSO against VPSO) averages {e_multi:.2f} there "
        f"against {e_uni:.2f} on the unimodal ones (Sphere, Rosenbrock)."
    )
    # "Especially": VPSO's advantage must be larger on the multimodal functions.
    if mb == 0 or e_multi <= max(e_uni, 0.5):
        v2 = "not supported"
    elif 2 * mb >= len(multi):
        v2 = "supported"
    else:
        v2 = "mixed"
    c2 = Claim('VPSO is better "especially for a local minimum".', evidence2, v2)
    return [c1, c2], cmp


def _convergence_figure(history: pd.DataFrame, runs: pd.DataFrame, out: Path) -> str:
    problems = list(dict.fromkeys(runs["problem"]))
    cols = 4
    rows = math.ceil(len(problems) / cols)
    fig = Figure(figsize=(4.2 * cols, 3.3 * rows), layout="constrained")
    axes = np.atleast_2d(fig.subplots(rows, cols, squeeze=False))
    f_opt = runs.groupby("problem")["f_opt"].first()
    for ax, problem in zip(axes.flat, problems, strict=False):
        convergence_plot(history, problem, ax=ax, f_opt=float(f_opt[problem]))
        ax.set_title(problem, fontsize="medium")
    for ax in list(axes.flat)[len(problems) :]:
        ax.set_visible(False)
    return _save(fig, out / "figure1_convergence.png")


def _ecdf_figure(history: pd.DataFrame, runs: pd.DataFrame, out: Path) -> str:
    problems = list(dict.fromkeys(runs["problem"]))
    cols = 4
    rows = math.ceil(len(problems) / cols)
    fig = Figure(figsize=(4.2 * cols, 3.1 * rows), layout="constrained")
    axes = fig.subplots(rows, cols, squeeze=False)
    for ax, problem in zip(axes.flat, problems, strict=False):
        targets = default_targets(runs, history, problem)
        ecdf_plot(history, problem, targets, ax=ax)
        ax.set_title(problem, fontsize="medium")
    for ax in list(axes.flat)[len(problems) :]:
        ax.set_visible(False)
    return _save(fig, out / "ecdf.png")


# -------------------------------------------------------------------------- paths
def _figure3(cfg: StudyConfig, runs: pd.DataFrame, tracking: pd.DataFrame, out: Path) -> str:
    """The paper's Figure 3 on ``paper``: initial swarm, best path, robots' paths, all read
    from the store (run 0 of ``vpso`` and ``vpso+ipopt``, the tracking stage's flight)."""
    from ._pathplots import plan_plot, tracking_plot

    spec = next(p for p in cfg.problems if p.name == "paper")
    problem = spec.build()

    def stored(solver: str) -> Any:
        sel = runs[(runs["problem"] == "paper") & (runs["solver"] == solver) & (runs["run"] == 0)]
        row = sel.iloc[0]
        return SimpleNamespace(
            x=row["x"], initial_swarm=row["initial"], nit=int(row["nit"]), solver=solver
        )

    fig = Figure(figsize=(14, 4.8), layout="constrained")
    a1, a2, a3 = fig.subplots(1, 3)
    plan_plot(problem, stored("vpso"), ax=a1)
    a1.set_title("initial swarm and best VPSO path", fontsize="medium")
    plan_plot(problem, stored("vpso+ipopt"), ax=a2, initial=False)
    a2.set_title("refined by IPOPT (certified clearance)", fontsize="medium")
    flight = tracking[(tracking["problem"] == "paper") & tracking["trajectory"].notna()]
    row = flight.iloc[0]
    traj = row["trajectory"]
    track = SimpleNamespace(
        positions=np.asarray(traj["positions"]),
        metrics=SimpleNamespace(
            min_clearance=row["min_clearance"], min_pair_distance=row["min_pair_distance"]
        ),
    )
    tracking_plot(problem.scenario, np.asarray(traj["path"]), track, ax=a3)
    a3.set_title(
        f"{row['robots']} robots under PD control with attraction/repulsion", fontsize="medium"
    )
    return _save(fig, out / "figure3_paths.png")


def _tracking_table(tracking: pd.DataFrame) -> pd.DataFrame:
    """The tracking stage's first flight (spawn seed 0 of the first tracked run) per
    scenario, in the columns of the report's table."""
    if tracking.empty:
        return pd.DataFrame()
    first = (
        tracking[tracking["spawn"] == 0].sort_values("run").groupby("problem", sort=False).head(1)
    )
    table = pd.DataFrame(
        {
            "scenario": first["problem"],
            "path_feasible": first["path_feasible"].astype(bool),
            "path_clearance": first["path_clearance"],
            "d_safe": first["d_safe"],
            "robots": first["robots"],
            "centre_rms_error": first["centre_rms_error"],
            "centre_max_error": first["centre_max_error"],
            "min_pair_distance": first["min_pair_distance"],
            "min_robot_clearance": first["min_clearance"],
            "max_swarm_radius": first["max_swarm_radius"],
            "goal_time_s": first["goal_time"],
            "collision_free": first["collision_free"].astype(bool),
            "robots_separated": first["robots_separated"].astype(bool),
        }
    )
    return table.reset_index(drop=True)


def _path_claims(paths: pd.DataFrame, tracking: pd.DataFrame) -> list[Claim]:
    p = paths[paths["problem"] == "paper"].groupby("solver")["feasible"].mean()
    rate = float(p.get("vpso", np.nan))
    ref = float(p.get("vpso+ipopt", np.nan))
    overall = paths.groupby("solver")["feasible"].mean()
    ev = (
        f"On `paper` (7 point obstacles, 100 iterations) VPSO's best path is collision-free "
        f"(exact clearance >= d_safe) in {100 * rate:.0f}% of runs, after IPOPT refinement in "
        f"{100 * ref:.0f}%; over all shipped scenarios: "
        + ", ".join(f"{s} {100 * v:.0f}%" for s, v in overall.items())
        + "."
    )
    v = "supported" if rate >= 0.9 else ("mixed" if rate >= 0.5 else "not supported")
    c3 = Claim("A collision-free path is found among the obstacles.", ev, v)
    if tracking.empty:
        c4 = Claim("The PD-controlled swarm tracks the path.", "no refined path to track", "mixed")
        return [c3, c4]
    ok = tracking["collision_free"] & tracking["robots_separated"]
    good = ok & (tracking["centre_rms_error"] < 0.25 * tracking["d_safe"])
    ev4 = (
        f"Six robots tracking the refined path on {len(tracking)} scenarios: swarm-centre RMS "
        f"error {tracking['centre_rms_error'].min():.3f}-{tracking['centre_rms_error'].max():.3f}, "
        f"collision-free and keeping apart on {int(ok.sum())} of {len(tracking)}, minimum robot "
        f"clearance {tracking['min_robot_clearance'].min():.3f}."
    )
    v4 = "supported" if good.all() else ("mixed" if good.any() else "not supported")
    return [c3, Claim("The PD-controlled swarm tracks the planned path.", ev4, v4)]


# -------------------------------------------------------------------------- report
def build_report(
    out: str | Path = "reports/paper",
    *,
    quick: bool = False,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = True,
    command: str | None = None,
) -> ReportOutcome:
    """Run the paper studies (resuming what is stored in ``out``) and write the report.

    Returns the path of ``out/README.md``, the claims and what each study computed.
    """
    t0 = time.perf_counter()
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"--out {out}: cannot create ({exc.strerror})") from None
    fcfg, fdb, fres = _run(load_study("paper-functions"), out, quick, workers, scheduler, progress)
    pcfg, pdb, pres = _run(load_study("paper-paths"), out, quick, workers, scheduler, progress)

    fruns, fhist = read_runs(fdb), read_history(fdb)
    fsummary = summary_table(fruns, fhist)
    if (fsummary["success_rate"] == 0).all():  # no run reached f* + 1e-8: columns say nothing
        fsummary = fsummary.drop(columns=["target", "success_rate", "ert"])
    fcompare = comparison_table(fruns)
    to_csv(fsummary, out / "functions_summary.csv")
    to_csv(fcompare, out / "functions_comparison.csv")
    fig1 = _convergence_figure(fhist, fruns, out)
    ecdf = _ecdf_figure(fhist, fruns, out)
    claims, checkpoints = _function_claims(fruns, fhist)
    to_csv(checkpoints, out / "functions_checkpoints.csv")

    pruns = read_runs(pdb)
    psummary = _path_summary(pruns)
    pcompare = comparison_table(pruns, metric="length")
    to_csv(psummary, out / "paths_summary.csv")
    to_csv(pcompare, out / "paths_comparison.csv")
    flights = read_tracking(pdb)
    tracking = _tracking_table(flights)
    fig3 = _figure3(pcfg, pruns, flights, out)
    to_csv(tracking, out / "tracking.csv")
    claims += _path_claims(pruns, tracking)

    text = _markdown(
        quick=quick,
        command=command or shlex.join(["swarmpath", *sys.argv[1:]]),
        configs=[(fcfg, fdb, fres.wall_time_s), (pcfg, pdb, pres.wall_time_s)],
        fsummary=fsummary,
        fcompare=fcompare,
        psummary=psummary,
        pcompare=pcompare,
        tracking=tracking,
        claims=claims,
        figures={"fig1": fig1, "ecdf": ecdf, "fig3": fig3},
        wall=time.perf_counter() - t0,
    )
    readme = out / "README.md"
    readme.write_text(text)
    studies = tuple((c.name, r.ran, r.skipped) for c, r in ((fcfg, fres), (pcfg, pres)))
    return ReportOutcome(readme, tuple(claims), studies)


def _path_summary(runs: pd.DataFrame) -> pd.DataFrame:
    ok = runs[runs["status"] == "ok"]
    g = ok.groupby(["problem", "solver"], sort=False)
    table = pd.DataFrame(
        {
            "n_runs": g.size(),
            "feasible_rate": g["feasible"].mean(),
            "length_median": g["length"].median(),
            "length_best": g["length"].min(),
            "gap_median_pct": 100 * g["optimality_gap"].median(),
            "gap_worst_pct": 100 * g["optimality_gap"].max(),
            "clearance_min": g["clearance"].min(),
            "time_median_s": g["wall_time_s"].median(),
        }
    ).reset_index()
    return table


def _instance_note(fcompare: pd.DataFrame) -> str:
    """One sentence: the final-value verdicts on textbook against shifted instances."""
    rows = fcompare[(fcompare["solver_a"] == "pso") & (fcompare["solver_b"] == "vpso")]
    shifted = rows["problem"].str.contains(r"-i\d+$")
    parts = []
    for label, sel in (("textbook", rows[~shifted]), ("shifted", rows[shifted])):
        better = int((sel["verdict"] == "worse").sum())  # PSO worse = VPSO better
        worse = int((sel["verdict"] == "better").sum())
        parts.append(
            f"on the {label} instances VPSO ends significantly lower on {better} of "
            f"{len(sel)} functions and higher on {worse}"
        )
    return "Final values: " + "; ".join(parts) + "."


def _markdown(**k: Any) -> str:
    quick, claims = k["quick"], k["claims"]
    (fcfg, _, _), (pcfg, _, _) = k["configs"]
    fsolver = dict(fcfg.solvers[0].params)
    psolver = dict(pcfg.solvers[0].params)
    lines = [
        "# Reproducing *Path Planning and Tracking for Multi-Robot System Based on Improved PSO*",
        "",
        (
            "**Quick report** (few runs and iterations: a smoke test, not evidence). "
            if quick
            else ""
        )
        + f"Made by `{k['command']}` in {k['wall']:.0f} s. Everything below is read from the "
        "study stores in this folder; tables are also saved as CSV beside this file.",
        "",
        "## Claims",
        "",
        "| claim | verdict | evidence |",
        "| --- | --- | --- |",
    ]
    lines += [f"| {c.claim} | **{c.verdict}** | {c.evidence} |" for c in claims]
    lines += [
        "",
        "## Benchmark functions: PSO against VPSO",
        "",
        f"{fcfg.runs} runs per function and solver, {fsolver.get('particles', 20)} particles, "
        f"{fsolver.get('iterations')} iterations, inertia 0.9 -> 0.4, c1 = c2 = 2, Vmax = 0.2 of "
        "the range; PSO and VPSO run r start from the same swarm. Instance 0 is the textbook "
        "function (optimum at the centre for Sphere, Rastrigin, Griewank), instance 1 moves the "
        "optimum to a seeded random point (`-i1`).",
        "",
        f"![Figure 1]({k['figures']['fig1']})",
        "",
        "*Figure 1 (the paper's Figure 1): median best-so-far minus f* over the runs against "
        "function evaluations, with the interquartile band, log scale.*",
        "",
        "Final best values per function and solver (`functions_summary.csv`): runs, mean, "
        "standard deviation, median, interquartile range, best and worst over the runs.",
        "",
        to_markdown(k["fsummary"]),
        "",
        "Pairwise comparison of the final values (`functions_comparison.csv`): two-sided "
        "Mann-Whitney U, Holm correction over the table, Vargha-Delaney A12 (below 0.5: the "
        "first solver tends to lower values); the verdict is the first solver's.",
        "",
        to_markdown(k["fcompare"]),
        "",
        _instance_note(k["fcompare"]),
        "",
        f"![ECDF]({k['figures']['ecdf']})",
        "",
        "*ECDF (COCO style): share of (run, target) pairs reached against evaluations, 21 "
        "targets log-spaced from the initial swarm's median down to f* + 1e-8.*",
        "",
        "## Path planning",
        "",
        f"{pcfg.runs} runs per scenario and solver, {psolver.get('particles', 20)} particles, "
        f"{psolver.get('iterations')} iterations, 5 splines, the paper's fitness f1 * f2. "
        "Feasible means exact clearance >= d_safe; the gap is length / exact optimum - 1 "
        "(tangent visibility graph); time is per run.",
        "",
        to_markdown(k["psummary"]),
        "",
        "Path length comparison (`paths_comparison.csv`):",
        "",
        to_markdown(k["pcompare"]),
        "",
        f"![Figure 3]({k['figures']['fig3']})",
        "",
        "*Figure 3 (the paper's Figure 3) on `paper`, run 0: left, the initial swarm's paths "
        "(thin) and VPSO's best path after the iterations (dotted: the exact optimum; dashed "
        "rings: d_safe); middle, the same route refined by IPOPT; right, six robots tracking it.*",
        "",
        "## Tracking",
        "",
        "Six robots, point masses, PD control (k_p = 9, k_d = 6) with Gazi-Passino "
        "attraction/repulsion, RK4 at dt = 0.02, reference moving along the refined path (run 0 "
        "of `vpso+ipopt`) at speed 1 (`tracking.csv`):",
        "",
        to_markdown(k["tracking"]),
        "",
        "## Reproducibility",
        "",
        f"- command: `{k['command']}`",
        "- versions: " + ", ".join(f"{a} {b}" for a, b in _versions().items()),
        f"- machine: {platform.platform()}",
    ]
    for cfg, db, wall in k["configs"]:
        meta = read_meta(db)
        hashes = ", ".join(f"`{h}`" for h in meta["cells"]["hash"].head(3))
        lines.append(
            f"- study `{cfg.name}`: master seed {cfg.seed}, {len(meta['cells'])} cells (hashes "
            f"{hashes}, ...), store `{db.name}` (not committed), run time {wall:.1f} s"
        )
    lines.append(f"- total wall time: {k['wall']:.1f} s")
    lines.append("")
    return "\n".join(lines)
