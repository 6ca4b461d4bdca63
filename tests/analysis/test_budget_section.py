"""The anytime claim over budgets: the ECDF area per run's own budget, the verdict per budget."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from analysis.report import budget_table, budget_values

PROBLEMS = [f"f{k}" for k in range(6)]
RUNS = 10


def _store(fast_at: dict[int, str]) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Synthetic runs: on every problem the error falls from 1 to 1e-9; at each budget the
    solver named in ``fast_at`` gets there after a tenth of its budget, the other after
    nine tenths (both start at 20 evaluations with error 1)."""
    runs, hist = [], []
    for budget, fast in fast_at.items():
        for solver in ("vpso", "pso"):
            end = budget // 10 if solver == fast else 9 * budget // 10
            for p in PROBLEMS:
                for r in range(RUNS):
                    label = f"{solver}-b{budget}"
                    jitter = 1 + r  # distinct times, so ranks are untied within a solver
                    nfev = np.array([20, end + jitter, budget])
                    best = np.array([1.0, 1e-9, 1e-9])
                    runs.append((p, label, r, "ok", 0.0, 1e-9))
                    hist += [(p, label, r, n, b) for n, b in zip(nfev, best, strict=True)]
    runs = pd.DataFrame(runs, columns=["problem", "solver", "run", "status", "f_opt", "error"])
    hist = pd.DataFrame(hist, columns=["problem", "solver", "run", "nfev", "best"])
    return runs, hist


def test_the_area_is_measured_up_to_each_runs_own_budget():
    runs, hist = _store({1000: "vpso", 100000: "pso"})
    v = budget_values(runs, hist)
    assert set(v["budget"]) == {1000, 100000} and set(v["solver"]) == {"vpso", "pso"}
    # The first of the 21 targets (the median initial error, 1) is met by the initial swarm
    # (score 1); the other 20 at e, each scoring log(B / e) / log(B / 20) for the run's B.
    for budget, solver, e in ((1000, "vpso", 101), (100000, "vpso", 90001)):
        row = v[(v["budget"] == budget) & (v["solver"] == solver) & (v["run"] == 0)].iloc[0]
        want = (1 + 20 * np.log(budget / e) / np.log(budget / 20)) / 21
        assert row.value == pytest.approx(want, rel=1e-12)


def test_the_verdict_follows_the_budget():
    """Faster at the small budget and slower at the large one: supported, then contradicted."""
    runs, hist = _store({1000: "vpso", 100000: "pso"})
    table = budget_table(budget_values(runs, hist), "vpso", dim=10, n_boot=200)
    by = table.set_index("budget")
    assert by.loc[1000, "verdict"] == "supported" and by.loc[1000, "a12"] == 1.0
    assert by.loc[100000, "verdict"] == "contradicted" and by.loc[100000, "a12"] == 0.0
    assert list(table["per_dim"]) == [100, 10000] and set(table["control"]) == {"pso"}
    assert (table["lo"] <= table["a12"]).all() and (table["a12"] <= table["hi"]).all()


def test_the_label_parser_example_holds():
    import doctest

    import analysis.report._budget_section as mod

    failures, tried = doctest.testmod(mod)
    assert tried > 0 and failures == 0


def test_anytime_points_use_each_runs_cpu_and_only_feasible_gaps():
    from analysis.evidence import anytime_figure
    from analysis.report import anytime_points

    rows = []
    for label, cpu, nfev in (("vpso+ipopt-it10", 0.2, 500), ("bitstar-cpu0.1", 0.1, 0)):
        for r, (gap, ok) in enumerate(((0.01, True), (0.02, True), (0.5, False))):
            extra = {"cpu_time_s": cpu * (1 + r)}
            rows.append(("paper", label, r, "ok", gap, ok, nfev + r * (nfev > 0), extra))
    runs = pd.DataFrame(
        rows,
        columns=[
            "problem",
            "solver",
            "run",
            "status",
            "optimality_gap",
            "feasible",
            "nfev",
            "extra",
        ],
    )
    pts = anytime_points(runs).set_index("label")
    assert pts.loc["vpso+ipopt-it10", "planner"] == "vpso+ipopt"
    assert pts.loc["vpso+ipopt-it10", "budget"] == 10 and pts.loc["bitstar-cpu0.1", "budget"] == 0.1
    assert pts.loc["vpso+ipopt-it10", "cpu_s"] == pytest.approx(0.4)  # median of 0.2, 0.4, 0.6
    assert pts.loc["bitstar-cpu0.1", "gap_pct"] == pytest.approx(1.5)  # 1 and 2 %, not 50
    assert pts.loc["bitstar-cpu0.1", "feasible"] == pytest.approx(2 / 3)
    fig = anytime_figure(pts.reset_index())
    cpu_ax, eval_ax = fig.axes[:2]
    assert cpu_ax.get_xscale() == cpu_ax.get_yscale() == eval_ax.get_xscale() == "log"
    assert len(cpu_ax.get_legend().get_texts()) == 2
    assert eval_ax.get_legend_handles_labels()[1] == ["vpso+ipopt"]  # BIT* has no evaluations
