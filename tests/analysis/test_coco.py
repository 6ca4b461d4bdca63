"""The COCO-style suite numbers on synthetic truths: ERT in closed form and its bootstrap
against a slow loop, the ECDF and fixed-budget errors counted by hand, the ranking score,
and the continuous-target ECDF."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from analysis.evidence import (
    GROUPS,
    TARGETS,
    cell_rng,
    ecdf_table,
    errors_at,
    ert_table,
    fixed_budget_table,
    hitting_times,
    log_target_share,
    suite_ranking,
)

INF = np.inf


def _runs(rows: list[tuple]) -> pd.DataFrame:
    """(problem, solver, run, function_id, nfev, final error) -> a suite_data runs frame."""
    cols = ["problem", "solver", "run", "function_id", "nfev", "error"]
    df = pd.DataFrame(rows, columns=cols)
    by_id = {f: g for g, ids in GROUPS.items() for f in ids}
    return df.assign(
        suite="BBOB",
        function_name="F" + df["function_id"].astype(str),
        dim=2,
        instance=1,
        group=df["function_id"].map(by_id),
        budget=df["nfev"],
        nfev=df["nfev"].astype(float),
    )


def _hits(evals: list[list[float]], targets: list[float], nfev: float = 100.0) -> pd.DataFrame:
    """One function and solver: runs (rows) x targets (columns) of evaluations."""
    rows = [
        {"problem": "p", "solver": "s", "run": r, "target": t, "evaluations": e, "nfev": nfev}
        for r, row in enumerate(evals)
        for t, e in zip(targets, row, strict=True)
    ]
    return pd.DataFrame(rows).assign(function_id=1, function_name="F1", dim=2, group="separable")


def test_ert_closed_form_and_degenerate_interval():
    hits = _hits([[10, 5], [20, INF], [INF, INF], [INF, INF]], [1.0, 1e-3])
    ert = ert_table(hits, n_boot=400).set_index("target")
    assert ert.loc[1.0, "ert"] == (10 + 20 + 100 + 100) / 2
    assert ert.loc[1e-3, "ert"] == (5 + 300) / 1
    assert list(ert["successes"]) == [2, 1] and list(ert["runs"]) == [4, 4]
    assert ert.loc[1.0, "ert_low"] <= 115 <= ert.loc[1.0, "ert_high"]
    assert ert.loc[1e-3, "ert_high"] == INF  # a resample without the one success
    same = ert_table(_hits([[7], [7], [7]], [1.0]), n_boot=50)
    assert same[["ert", "ert_low", "ert_high"]].to_numpy().tolist() == [[7, 7, 7]]
    never = ert_table(_hits([[INF], [INF]], [1.0]), n_boot=50)
    assert never[["ert", "ert_low", "ert_high"]].to_numpy().tolist() == [[INF, INF, INF]]


def test_bootstrap_equals_a_slow_loop():
    rng = np.random.default_rng(3)
    evals = np.where(rng.random((9, 3)) < 0.6, rng.integers(1, 100, (9, 3)), INF)
    hits = _hits(evals.tolist(), [1.0, 0.1, 0.01], nfev=120.0)
    got = ert_table(hits, n_boot=300, seed=11).set_index("target")
    draw = cell_rng(11, (1, "F1", 2, "s")).integers(0, 9, size=(300, 9))
    for j, t in enumerate([1.0, 0.1, 0.01]):
        col = evals[:, j]
        samples = []
        for idx in draw:  # one resample at a time
            e = col[idx]
            k = np.isfinite(e).sum()
            samples.append(np.where(np.isfinite(e), e, 120.0).sum() / k if k else INF)
        samples = np.sort(samples)
        assert got.loc[t, "ert_low"] == np.quantile(samples, 0.025, method="lower")
        assert got.loc[t, "ert_high"] == np.quantile(samples, 0.975, method="higher")


def test_an_interval_depends_on_its_cell_alone():
    one = _hits([[10], [20], [INF], [40]], [1.0])
    other = one.assign(solver="t", evaluations=[5, INF, INF, 7])
    alone = ert_table(one, n_boot=200)
    both = ert_table(pd.concat([other, one]), n_boot=200)
    pd.testing.assert_frame_equal(
        alone.reset_index(drop=True), both[both["solver"] == "s"].reset_index(drop=True)
    )


def test_ecdf_counts_triples_per_group():
    a = _hits([[1, 10], [3, INF]], [1.0, 0.1])
    b = a.assign(function_id=20, group="multimodal, weak global structure", problem="q")
    b["evaluations"] = [INF, INF, 2, 2]
    table = ecdf_table(pd.concat([a, b]), [1, 2, 10, 100]).set_index(["group", "budget"])
    assert table.loc["all functions", "share"].tolist() == [1 / 8, 3 / 8, 5 / 8, 5 / 8]
    assert table.loc["separable", "share"].tolist() == [1 / 4, 1 / 4, 3 / 4, 3 / 4]
    weak = table.loc["multimodal, weak global structure"]
    assert weak["share"].tolist() == [0, 0.5, 0.5, 0.5] and (weak["triples"] == 4).all()


def _suite():
    runs = _runs(
        [
            ("p", "a", 0, 1, 100, 1e-9),  # reaches 1e-8 at 50
            ("p", "a", 1, 1, 100, 1e-12),  # reaches 1e-8 at 100
            ("p", "b", 0, 1, 100, 1e-3),
            ("p", "b", 1, 1, 80, 2.0),
        ]
    )
    hist = pd.DataFrame(
        [
            ("p", "a", 0, 1, 5.0), ("p", "a", 0, 50, 1e-9),
            ("p", "a", 1, 1, 3.0), ("p", "a", 1, 60, 1e-5), ("p", "a", 1, 100, 1e-12),
            ("p", "b", 0, 2, 1.0), ("p", "b", 0, 90, 1e-3),
            ("p", "b", 1, 1, 2.0),
        ],
        columns=["problem", "solver", "run", "nfev", "error"],
    )  # fmt: skip
    return runs, hist


def test_errors_at_budgets_and_fixed_budget_table():
    runs, hist = _suite()
    at = errors_at(runs, hist, [1, 2, 59, 60, 100]).set_index(["solver", "run", "at"]).sort_index()
    assert at.loc[("a", 1), "error_at"].tolist() == [3.0, 3.0, 3.0, 1e-5, 1e-12]
    assert at.loc[("b", 0), "error_at"].tolist() == [INF, 1.0, 1.0, 1.0, 1e-3]
    fixed = fixed_budget_table(runs, hist, [60, 100]).set_index(["solver", "budget"])
    assert fixed.loc[("a", 60), "error_median"] == pytest.approx((1e-9 + 1e-5) / 2, rel=1e-15)
    assert fixed.loc[("a", 100), "solved_share"] == 1.0
    assert fixed.loc[("b", 100), "error_median"] == pytest.approx((1e-3 + 2.0) / 2)


def test_ranking_score_and_hitting_times():
    runs, hist = _suite()
    hits = hitting_times(runs, hist, TARGETS).set_index(["solver", "run", "target"])
    assert hits.loc[("a", 1, 1e-5), "evaluations"] == 60
    assert hits.loc[("a", 0, TARGETS[-1]), "evaluations"] == 50
    assert hits.loc[("b", 1, 1.0), "evaluations"] == INF
    table = suite_ranking(runs, hist)
    scores = table.attrs["scores"].set_index(["solver", "run"])["score"]
    assert scores[("a", 0)] == pytest.approx(-8 - 1 + 0.5, abs=1e-12)
    assert scores[("a", 1)] == pytest.approx(-8.0, abs=1e-12)
    assert scores[("b", 0)] == pytest.approx(-3.0, abs=1e-12)
    assert scores[("b", 1)] == pytest.approx(np.log10(2.0), abs=1e-12)
    assert table["solver"].tolist() == ["a", "b"]


def test_log_target_share_closed_form():
    runs, hist = _suite()
    share = log_target_share(runs, hist, [2, 100]).set_index(["solver", "budget"])["share"]
    # b at 2 evaluations: errors 1 and 2 -> 1 - 8/10 and 1 - (8 + log10 2)/10.
    assert share[("b", 2)] == pytest.approx((0.2 + 0.2 - np.log10(2) / 10) / 2, abs=1e-15)
    assert share[("a", 100)] == 1.0  # both below 1e-8


def test_the_table_targets_are_on_the_grid_on_every_numpy_build():
    """The grid is the decimal 10^(2 - k/5), whatever ``10.0 ** x`` rounds to in this numpy
    build (2.4's gives 10^-5 one ulp low, which dropped it from the tables)."""
    from analysis.evidence import TABLE_TARGETS

    assert np.isin(TABLE_TARGETS, TARGETS).all()
    np.testing.assert_allclose(TARGETS, 10.0 ** np.linspace(2.0, -8.0, 51), rtol=1e-14)
    assert TARGETS[::5].tolist() == [float(f"1e{e}") for e in range(2, -9, -1)]  # decades exact
