"""The verdict logic on synthetic data whose truth is known."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from analysis.evidence import holm
from analysis.report import better_a12, compare, ecdf_area, judge, paired_table

PROBLEMS = [f"p{k}" for k in range(8)]
RUNS = 15
MODES = ("reflect", "absorb", "clip")


def _values(effects: dict[str, float], seed: int = 0) -> pd.DataFrame:
    """Final errors (lower is better): solver value = base + effect + noise, paired by run."""
    rng = np.random.default_rng(seed)
    rows = []
    for p in PROBLEMS:
        base = rng.normal(10.0, 1.0, RUNS)  # the shared initial swarm of each run
        for solver, shift in effects.items():
            noise = rng.normal(0.0, 0.3, RUNS)
            for r in range(RUNS):
                rows.append((p, solver, r, base[r] + shift + noise[r]))
    return pd.DataFrame(rows, columns=["problem", "solver", "run", "value"])


def _cmp(values, t, c):
    return compare(values, t, c, PROBLEMS, higher_is_better=False, n_boot=200)


def _world(vpso: dict[str, float], vmatch: float = 0.0, tuned: float = 0.0, seed: int = 0):
    """Comparisons of VPSO against PSO and the two step-size controls under each mode.

    ``vpso[mode]`` is VPSO's shift against PSO (negative: VPSO better); the controls'
    shifts are against PSO too."""
    primary, controls = {}, {"pso-vmatch": {}, "pso-tuned": {}}
    for k, mode in enumerate(MODES):
        v = _values(
            {"pso": 0.0, "vpso": vpso[mode], "pso-vmatch": vmatch, "pso-tuned": tuned}, seed + k
        )
        primary[mode] = _cmp(v, "vpso", "pso")
        controls["pso-vmatch"][mode] = _cmp(v, "vpso", "pso-vmatch")
        controls["pso-tuned"][mode] = _cmp(v, "vpso", "pso-tuned")
    return primary, controls


def test_a12_and_paired_table():
    assert better_a12(np.array([1.0, 2.0]), np.array([3.0, 4.0]), False) == 1.0
    assert better_a12(np.array([1.0, 2.0]), np.array([3.0, 4.0]), True) == 0.0
    assert better_a12(np.array([1.0]), np.array([1.0]), True) == 0.5
    v = _values({"a": 0.0, "b": -2.0})
    table = paired_table(v, "b", "a", higher_is_better=False)
    assert len(table) == len(PROBLEMS) and (table["a12"] > 0.8).all() and (table["p"] < 1e-3).all()


def test_holm_runs_over_exactly_the_family():
    v = _values({"pso": 0.0, "vpso": -0.2})
    c = compare(v, "vpso", "pso", PROBLEMS[:5], higher_is_better=False, n_boot=100)
    assert len(c.table) == 5
    np.testing.assert_allclose(c.table["p_holm"], holm(c.table["p"].to_numpy()))


def test_real_effect_is_supported():
    primary, controls = _world({m: -2.0 for m in MODES})
    j = judge(primary, controls, default="reflect")
    assert j.verdict == "supported", j.reason
    assert primary["reflect"].wins == len(PROBLEMS) and primary["reflect"].effect > 0.85
    lo, hi = primary["reflect"].ci
    assert 0.8 < lo <= primary["reflect"].effect <= hi


def test_pure_step_size_effect_is_explained_by_step_size():
    # VPSO is exactly as good as a PSO with the matching Vmax; both beat plain PSO.
    primary, controls = _world({m: -2.0 for m in MODES}, vmatch=-2.0, tuned=-2.5)
    equivalent = dict.fromkeys(MODES, True)  # the calibration found pso-vmatch equivalent
    j = judge(primary, controls, default="reflect", matched="pso-vmatch", equivalent=equivalent)
    assert j.verdict == "explained by step size", j.reason
    assert "pso-vmatch" in j.reason and "pso-tuned" not in j.reason
    # Without a calibration a loss to a step-size control only says a step helps.
    j = judge(primary, controls, default="reflect")
    assert j.verdict == "step size not excluded", j.reason


def test_boundary_artefact_is_not_robust():
    # Better only when coordinates freeze on the bound (clip), no effect otherwise.
    primary, controls = _world({"reflect": 0.0, "absorb": 0.0, "clip": -2.0})
    j = judge(primary, controls, default="reflect")
    assert j.verdict == "not robust", j.reason
    assert j.boundaries == {"reflect": "not supported", "absorb": "not supported",
                            "clip": "supported"}  # fmt: skip


def test_no_effect_contradiction_and_mixed():
    primary, _ = _world({m: 0.0 for m in MODES})
    assert judge(primary, default="reflect").verdict == "not supported"
    primary, _ = _world({m: 2.0 for m in MODES})
    j = judge(primary, default="reflect")
    assert j.verdict == "contradicted" and "every boundary mode" in j.reason
    rng = np.random.default_rng(3)
    rows = []
    for k, p in enumerate(PROBLEMS):
        base = rng.normal(10, 1, RUNS)
        shift = -2.0 if k % 2 else 2.0  # better on half the problems, worse on the others
        rows += [(p, "pso", r, base[r]) for r in range(RUNS)]
        rows += [(p, "vpso", r, base[r] + shift + rng.normal(0, 0.1)) for r in range(RUNS)]
    mixed = compare(pd.DataFrame(rows, columns=["problem", "solver", "run", "value"]), "vpso",
                    "pso", PROBLEMS, higher_is_better=False, n_boot=100)  # fmt: skip
    assert mixed.verdict == "mixed" and mixed.wins == mixed.losses == 4


def test_min_share_is_the_prespecified_threshold():
    # Better on 2 of 8 problems only: supported with min_share 0.25, not with 0.5.
    rng = np.random.default_rng(5)
    rows = []
    for k, p in enumerate(PROBLEMS):
        base = rng.normal(10, 1, RUNS)
        shift = -2.0 if k < 2 else 0.0
        rows += [(p, "pso", r, base[r]) for r in range(RUNS)]
        rows += [(p, "vpso", r, base[r] + shift + rng.normal(0, 0.3)) for r in range(RUNS)]
    v = pd.DataFrame(rows, columns=["problem", "solver", "run", "value"])
    kw = {"higher_is_better": False, "n_boot": 50}
    assert compare(v, "vpso", "pso", PROBLEMS, min_share=0.25, **kw).verdict == "supported"
    assert compare(v, "vpso", "pso", PROBLEMS, min_share=0.5, **kw).verdict == "not supported"


def test_ecdf_area_closed_forms():
    # Budget 1000, first point at 10: a target hit at 100 scores log(10) / log(100) = 0.5.
    hist = pd.DataFrame(
        {
            "problem": "p",
            "solver": ["a", "a", "b", "b", "c"],
            "run": 0,
            "nfev": [10, 100, 10, 1000, 10],
            "best": [5.0, 1.0, 0.5, 0.4, 9.0],
        }
    )
    area = ecdf_area(hist, {"p": np.array([1.0, 2.0])}, {"p": 1000.0})
    got = dict(zip(area["solver"], area["value"], strict=True))
    assert got["a"] == pytest.approx(0.5)  # both targets first reached at 100
    assert got["b"] == pytest.approx(1.0)  # reached by the initial swarm
    assert got["c"] == 0.0  # never reached
