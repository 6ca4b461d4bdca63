"""The verdict rules of issue 23 on synthetic truths: the matched control, verdicts per
function, intervals over problems, TOST and the paired probability of superiority."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from analysis.evidence import hierarchical_means, paired_superiority, tost, wilcoxon
from analysis.report import (
    ClaimSpec,
    StudyData,
    calibrate,
    compare,
    function_claim,
    judge,
    paired_table,
    parse_claims,
)
from planners import InputError

FUNCTIONS = ("sphere", "rosenbrock", "rastrigin", "griewank")
DIMS = (10, 30)
INSTANCES = (1, 2, 3, 4, 5)
RUNS = 15


def _name(fn: str, dim: int, inst: int) -> str:
    return f"{fn}-{dim}d-i{inst}"


def _identity() -> dict[str, dict]:
    return {
        _name(f, d, i): {"function": f, "dim": d, "instance": i}
        for f in FUNCTIONS
        for d in DIMS
        for i in INSTANCES
    }


def _values(shifts: dict[str, dict[str, float]], *, problem_sd: float = 0.0, seed: int = 0):
    """Final errors (lower is better), paired by run: solver s on a problem of function f
    ends at ``base + shifts[s][f] + u_problem + noise``, with ``u_problem ~ N(0,
    problem_sd)`` for the treatment only (problem-level variance of the effect)."""
    rng = np.random.default_rng(seed)
    rows = []
    for p, ident in _identity().items():
        base = rng.normal(10.0, 1.0, RUNS)  # the shared initial swarm of each run
        u = rng.normal(0.0, problem_sd) if problem_sd else 0.0
        for solver, by_fn in shifts.items():
            shift = by_fn.get(ident["function"], 0.0) + (u if solver == "vpso" else 0.0)
            noise = rng.normal(0.0, 0.3, RUNS)
            rows += [(p, solver, r, base[r] + shift + noise[r]) for r in range(RUNS)]
    return pd.DataFrame(rows, columns=["problem", "solver", "run", "value"])


def _cmp(values, t="vpso", c="pso", family=None, **kw):
    fam = family or list(_identity())
    return compare(values, t, c, fam, higher_is_better=False, n_boot=200, identity=_identity(),
                   clusters=("function", "dim"), **kw)  # fmt: skip


def test_paired_superiority_is_the_hand_count():
    t = np.array([1.0, 5.0, 3.0, 2.0, 2.0, 7.0])
    c = np.array([0.0, 6.0, 3.0, 1.0, 4.0, 7.0])
    # t > c at 0 and 3, ties at 2 and 5: (2 + 0.5 * 2) / 6
    assert paired_superiority(t, c) == pytest.approx(3 / 6)
    assert paired_superiority(np.stack([t, c]), np.stack([c, t])).tolist() == [0.5, 0.5]
    # In a claim's direction (lower is better) the table counts the pairs the other way.
    v = pd.DataFrame({"problem": "p", "solver": ["a"] * 6 + ["b"] * 6, "run": [*range(6)] * 2,
                      "value": [*t, *c]})  # fmt: skip
    row = paired_table(v, "a", "b", higher_is_better=False).iloc[0]
    assert row["ps"] == pytest.approx((2 + 0.5 * 2) / 6)  # a lower at 1 and 4


def test_tost_against_closed_forms_and_statsmodels():
    assert tost(0.5, 0.03, 0.44, 0.56) == pytest.approx(stats.norm.cdf(-2.0), rel=1e-12)
    assert tost(0.58, 0.01, 0.44, 0.56) == pytest.approx(stats.norm.cdf(2.0), rel=1e-12)
    # Duality: equivalent at 5% exactly when the 90% normal interval lies in the margin.
    for est, se in ((0.52, 0.02), (0.53, 0.02), (0.47, 0.01), (0.5, 0.04)):
        inside = 0.44 < est - 1.6448536 * se and est + 1.6448536 * se < 0.56
        assert (tost(est, se, 0.44, 0.56) < 0.05) == inside
    weightstats = pytest.importorskip("statsmodels.stats.weightstats")
    x = np.random.default_rng(1).normal(0.51, 0.05, 40)
    se = x.std(ddof=1) / np.sqrt(x.size)
    ref = weightstats.ztost(x, 0.44, 0.56)[0]
    assert tost(x.mean(), se, 0.44, 0.56) == pytest.approx(ref, rel=1e-9)


def test_hierarchical_means_closed_form_and_strata():
    # Runs carry no noise (each problem's bank is constant): resampling the 40 problems as
    # clusters of one gives the bootstrap of a mean, sd close to sigma / sqrt(n).
    point = np.random.default_rng(2).normal(0.6, 0.1, 40)
    bank = np.repeat(point[:, None], 50, axis=1)
    boot = hierarchical_means(bank, list(range(40)), n_boot=4000, rng=3)
    assert boot.mean() == pytest.approx(point.mean(), abs=0.003)
    assert boot.std() == pytest.approx(point.std() / np.sqrt(40), rel=0.06)
    # Clusters kept and one problem each: nothing left to resample.
    fixed = hierarchical_means(bank, list(range(40)), n_boot=50, rng=3, resample_clusters=False)
    np.testing.assert_allclose(fixed, point.mean(), rtol=1e-12)


def test_problem_level_variance_widens_the_interval_over_problems():
    # The effect differs from problem to problem (sd 1.5 against run noise 0.3): the
    # interval over problems is much wider than the one over runs.
    v = _values({"pso": {}, "vpso": {f: -0.5 for f in FUNCTIONS}}, problem_sd=1.5, seed=4)
    c = _cmp(v)
    width, width_runs = c.ci[1] - c.ci[0], c.ci_runs[1] - c.ci_runs[0]
    assert width > 2 * width_runs, (c.ci, c.ci_runs)
    assert c.ci[0] <= c.effect <= c.ci[1] and c.ci_runs[0] <= c.effect <= c.ci_runs[1]
    # Without problem-level variance the two agree far better.
    c0 = _cmp(_values({"pso": {}, "vpso": {f: -0.5 for f in FUNCTIONS}}, seed=4))
    assert c0.ci[1] - c0.ci[0] < 1.6 * (c0.ci_runs[1] - c0.ci_runs[0])


def test_a_loss_on_one_function_inside_a_pooled_null_is_contradicted_there():
    # Better on sphere, worse on rastrigin by as much, no effect elsewhere: pooled null.
    v = _values({"pso": {}, "vpso": {"sphere": -0.4, "rastrigin": 0.4}}, seed=5)
    c = _cmp(v)
    assert c.ci[0] < 0.5 < c.ci[1]
    assert c.verdict == "contradicted on rastrigin", c.verdict
    assert c.contradicted_on == ("rastrigin",) and "worse on rastrigin: A12" in c.worse_text()
    rows = c.functions.set_index(["function", "dim"])
    assert rows.loc[("rastrigin", "all"), "hi"] < 0.5 and rows.loc[("sphere", "all"), "lo"] > 0.5
    assert not rows.loc[("sphere", "all"), "worse"] and rows.loc[("rastrigin", "all"), "worse"]
    assert rows.loc[("rastrigin", 30), "problems"] == 5
    j = judge({"reflect": c}, default="reflect")
    assert j.verdict == "contradicted on rastrigin"


def test_worse_nowhere_counts_raw_losses_wins_count_after_holm():
    # Four problems clearly better, three without effect, one worse at raw p < 0.05 but
    # not after Holm over the 8 (its p, 0.018, the 5th smallest, is multiplied by 4).
    rng = np.random.default_rng(6)
    rows = []
    worse = np.array([0.9, 1.1, 0.7, 1.3, 0.8, 1.2, -0.6, 1.0, 0.95, -0.4, 1.05, -0.85, -0.7,
                      0.75, -0.15])  # fmt: skip
    for k in range(8):
        base = rng.normal(10, 1, RUNS)
        d = worse if k == 0 else rng.normal(-2.0, 0.3, RUNS) if k < 5 else np.zeros(RUNS)
        rows += [(f"p{k}", "pso", r, base[r]) for r in range(RUNS)]
        rows += [(f"p{k}", "vpso", r, base[r] + d[r]) for r in range(RUNS)]
    v = pd.DataFrame(rows, columns=["problem", "solver", "run", "value"])
    p0 = wilcoxon(worse, np.zeros(RUNS)).pvalue
    c = compare(v, "vpso", "pso", [f"p{k}" for k in range(8)], higher_is_better=False, n_boot=200)
    q = c.table.set_index("problem")["p_holm"]
    assert p0 < 0.05 < q["p0"]  # the test's premise
    assert c.ci[0] > 0.5 and c.wins == 4 and c.losses == 0 and c.raw_losses == 1
    assert c.verdict == "not supported"


def _calibration_data(factors: dict[str, float], seed: int = 7):
    """A tuning store: VPSO and a PSO Vmax grid under ``reflect``; final error of solver s
    is ``base * factors[s] * noise`` (factor 1: VPSO's own distribution)."""
    rng = np.random.default_rng(seed)
    runs, cells = [], []
    labels = {"vpso-reflect": ("vpso", 0.2, 1.0)}
    labels |= {f"pso-v{v:g}-reflect": ("pso", v, f) for v, f in factors.items()}
    for p, ident in _identity().items():
        base = rng.lognormal(0.0, 1.0, 10)
        for label, (name, vmax, f) in labels.items():
            params = {"boundary": "reflect", "vmax": vmax}
            config = {"problem": {"kind": "function", **ident},
                      "solver": {"name": name, "params": params}}  # fmt: skip
            cells.append({"problem": p, "solver": label, "config": config})
            err = base * f * rng.lognormal(0.0, 0.2, 10)
            runs += [{"problem": p, "solver": label, "run": r, "status": "ok", "error": e}
                     for r, e in enumerate(err)]  # fmt: skip
    return StudyData(runs=pd.DataFrame(runs), history=pd.DataFrame(), cells=pd.DataFrame(cells))


CAL = ClaimSpec(
    id="m", text="t", measure="equivalence", treatment="vpso", control="pso",
    boundaries=("reflect",), measures=("final",), clusters=("function", "dim"),
)  # fmt: skip


def test_calibration_picks_the_equivalent_vmax_or_says_none_is():
    data = _calibration_data({0.05: 0.3, 0.1: 1.0, 0.15: 3.0})
    cal = calibrate(CAL, data, n_boot=300)
    assert cal.vmax == {"reflect": 0.1} and cal.equivalent == {"reflect": True}
    t = cal.table.set_index("vmax")
    assert t.loc[0.1, "p_tost"] < 0.05 and t.loc[0.1, "lo"] < 0.5 < t.loc[0.1, "hi"]
    assert t.loc[0.05, "a12"] < 0.3 and t.loc[0.15, "a12"] > 0.7  # the grid is VPSO-better A12
    assert not t.loc[0.05, "equivalent"] and cal.verdict == "supported"
    # No grid value moves like VPSO: the closest is matched, and said not to be equivalent.
    cal = calibrate(CAL, _calibration_data({0.05: 0.3, 0.1: 0.7, 0.15: 3.0}), n_boot=300)
    assert cal.vmax == {"reflect": 0.1} and cal.equivalent == {"reflect": False}
    assert cal.verdict == "not supported" and "no Vmax" in cal.row("d").evidence


def _judged(matched_shift: float, equivalent: bool, other_shift: float = 0.0):
    """VPSO 0.5 better than plain PSO everywhere; the matched control at ``matched_shift``
    and a smaller-Vmax control at ``other_shift`` (negative: better)."""
    v = _values({"pso": {}, "vpso": dict.fromkeys(FUNCTIONS, -0.5),
                 "pso-matched": dict.fromkeys(FUNCTIONS, matched_shift),
                 "pso-small": dict.fromkeys(FUNCTIONS, other_shift)}, seed=8)  # fmt: skip
    fam = [p for p, i in _identity().items() if i["function"] in ("sphere", "rastrigin")]
    primary = {"reflect": _cmp(v, family=fam)}
    controls = {c: {"reflect": _cmp(v, c=c, family=fam)} for c in ("pso-matched", "pso-small")}
    return judge(primary, controls, default="reflect", control="plain PSO",
                 matched="pso-matched", equivalent={"reflect": equivalent})  # fmt: skip


def test_the_matched_control_decides_the_step_size_verdict():
    # The effect vanishes against a control the calibration found equivalent.
    j = _judged(matched_shift=-0.5, equivalent=True)
    assert j.verdict == "explained by step size", j.reason
    # A better control that is not equivalent does not explain it.
    j = _judged(matched_shift=-0.8, equivalent=False)
    assert j.verdict == "step size not excluded", j.reason
    # Beating the equivalent control, a loss to a smaller-Vmax PSO alone is not enough.
    j = _judged(matched_shift=0.0, equivalent=True, other_shift=-0.8)
    assert j.verdict == "supported", j.reason
    assert "pso-small" in j.reason and j.controls["pso-small"] == "contradicted"


def _store(shifts: dict[str, dict[str, float]], seed: int = 9):
    """runs and cells of a functions store with the solvers of ``shifts`` (final error)."""
    v = _values(shifts, seed=seed)
    runs = v.rename(columns={"value": "error"}).assign(status="ok")
    runs["error"] = np.exp(runs["error"] / 3)  # positive errors, order kept
    cells = [{"problem": p, "solver": s, "config": {"problem": {"kind": "function", **i}}}
             for p, i in _identity().items() for s in shifts]  # fmt: skip
    return runs, pd.DataFrame(), pd.DataFrame(cells)


def test_especially_names_the_functions_that_carry_it():
    better = {"rastrigin": -1.0, "griewank": -0.2, "sphere": -0.2, "rosenbrock": -0.2}
    spec = ClaimSpec(id="e", text="t", measure="final", family=(("functions", ("rastrigin",
                     "griewank")),), contrast=(("functions", ("sphere", "rosenbrock")),),
                     clusters=("function", "dim"))  # fmt: skip
    fc = function_claim(spec, *_store({"pso": {}, "vpso": better}))
    # Rastrigin alone carries the difference: over function x dimension clusters the
    # family's difference is not significant (half its clusters have none), Rastrigin's is.
    d, lo, hi = fc.contrast["-"]
    assert d > 0.05 and lo < 0 < hi and fc.carriers["-"] == ("rastrigin",)
    assert "carried by rastrigin" in fc.row("final error").effect
    assert fc.verdict == "not supported"


@pytest.mark.parametrize(
    ("extra", "needle"),
    [
        ({"margin": [0.6, 0.7]}, "claims[0].margin: must be [low, high] with low < 0.5 < high"),
        ({"matched": "pso-x"}, "claims[0].matched: must be one of the claim's controls"),
        ({"measures": ["speed"]}, "claims[0].measures[0]: must be one of"),
        ({"clusters": []}, "claims[0].clusters: must name at least one identity key"),
    ],
)
def test_calibration_keys_are_validated_in_one_line(extra, needle):
    entry = {"id": "m", "text": "t", "measure": "equivalence", "controls": ["pso-m"]} | extra
    with pytest.raises(InputError) as err:
        parse_claims([entry], "s.toml")
    assert needle in str(err.value) and "\n" not in str(err.value)
    spec = parse_claims([{"id": "m", "text": "t", "measure": "equivalence",
                          "measures": ["auc", "final"]}], "s.toml")[0]  # fmt: skip
    assert spec.margin == (0.44, 0.56) and spec.clusters == ("function",)


def test_a_controls_verdicts_name_their_boundary_mode_when_they_differ() -> None:
    from analysis.report._claims import _joined

    ctrl = {"m": {"reflect": "mixed", "absorb": "supported"}, "n": {"reflect": "supported"}}
    assert _joined(ctrl) == {"m": "reflect: mixed, absorb: supported", "n": "supported"}
