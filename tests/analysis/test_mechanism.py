"""The mechanism measurement: a traced run against a per-component Python reimplementation
of PSO and VPSO (the same random numbers, drawn as the solvers document), shares in
[0, 1], the clamp's bound, determinism, and the phase summary on a synthetic trace."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from analysis.report._mechanism import PHASES, mechanism_summary, mechanism_trace
from planners import PSO, VPSO


class Bowl:
    """A shifted sphere on an uneven box (ranges 2, 2 and 10: speeds are per range)."""

    name = "bowl"
    dim = 3
    lower = np.array([-1.0, 0.0, -5.0])
    upper = np.array([1.0, 2.0, 5.0])

    def evaluate(self, X):
        return np.sum((np.asarray(X) - [0.3, 1.5, -2.0]) ** 2, axis=-1)


def _reference(solver, problem, seed):
    """Per iteration (over, mean speed, peak) of one run, one component at a time."""
    g = np.random.default_rng(seed)
    lo, up = problem.lower, problem.upper
    span = up - lo
    vmax = solver.vmax * span
    n, d, T = solver.particles, problem.dim, solver.iterations
    X = lo + g.random((n, d)) * span  # positions, then velocities, then the blocks
    V = (2.0 * g.random((n, d)) - 1.0) * vmax
    reset = isinstance(solver, VPSO)
    U = g.random((T, 3 if reset else 2, n, d))
    P, Pf = X.copy(), problem.evaluate(X)
    weights = np.linspace(*solver.w, T)
    rows = []
    for t in range(T):
        G = P[int(np.argmin(Pf))].copy()
        over, speeds, peak = 0, [], 0.0
        for i in range(n):
            for k in range(d):
                r1, r2 = U[t, 0, i, k] * solver.c1, U[t, 1, i, k] * solver.c2
                v = V[i, k] * weights[t] + (P[i, k] - X[i, k]) * r1 + (G[k] - X[i, k]) * r2
                if abs(v) > vmax[k]:
                    over += 1
                    if reset:
                        a, b = solver.reset_range
                        v = math.copysign((U[t, 2, i, k] * (b - a) + a) * vmax[k], v)
                    else:
                        v = math.copysign(vmax[k], v)
                speeds.append(abs(v) / span[k])
                peak = max(peak, abs(v) / vmax[k])
                x = X[i, k] + v
                if x < lo[k] or x > up[k]:  # reflect: mirror, reverse the velocity
                    x, v = (2 * lo[k] - x if x < lo[k] else 2 * up[k] - x), -v
                X[i, k], V[i, k] = min(max(x, lo[k]), up[k]), v
        f = problem.evaluate(X)
        better = f < Pf
        P[better], Pf[better] = X[better], f[better]
        rows.append((over / (n * d), float(np.mean(speeds)), peak))
    return np.array(rows)


SOLVERS = {
    "pso": PSO(particles=2, iterations=30, vmax=0.4),
    "vpso": VPSO(particles=2, iterations=30, vmax=0.4),
}


@pytest.fixture(scope="module")
def trace():
    return mechanism_trace(SOLVERS, [Bowl()], seeds=[3, 8])


@pytest.mark.parametrize("label", sorted(SOLVERS))
def test_trace_matches_a_per_component_reference(trace, label):
    for seed in (3, 8):
        got = trace[(trace["solver"] == label) & (trace["seed"] == seed)]
        ref = _reference(SOLVERS[label], Bowl(), seed)
        assert len(got) == 30 and list(got["iteration"]) == list(range(1, 31))
        # the share beyond Vmax is a count: exact (the clamped or reset components)
        np.testing.assert_array_equal(got["over"].to_numpy() * 6, np.round(ref[:, 0] * 6))
        np.testing.assert_allclose(got["speed"], ref[:, 1], rtol=1e-12)
        np.testing.assert_allclose(got["peak"], ref[:, 2], rtol=1e-12)
    assert trace.loc[trace["solver"] == label, "over"].sum() > 0  # the limit did bind


def test_shares_bounds_and_schedule(trace):
    assert trace["over"].between(0, 1).all() and (trace["speed"] >= 0).all()
    pso = trace[trace["solver"] == "pso"]
    assert pso["peak"].max() == pytest.approx(1.0) and (pso["peak"] <= 1.0).all()
    assert (trace["peak"] <= 1.0).all()  # a reset component is slower than Vmax
    np.testing.assert_allclose(pso["w"].iloc[[0, -1]], [0.9, 0.4])  # first, last iteration
    assert set(np.round(trace["fraction"] * 30, 9)) == set(range(1, 31))


def test_trace_is_deterministic_and_seeded():
    a = mechanism_trace(SOLVERS, [Bowl()], seeds=[3, 8])
    b = mechanism_trace(SOLVERS, [Bowl()], seeds=[3, 8])
    pd.testing.assert_frame_equal(a, b)
    c = mechanism_trace(SOLVERS, [Bowl()], seeds=[4, 8])
    assert not np.array_equal(a["speed"], c["speed"])
    # a run does not depend on its batch: seed 8 alone gives the same rows
    alone = mechanism_trace(SOLVERS, [Bowl()], seeds=[8])
    both = a[a["seed"] == 8].reset_index(drop=True)
    np.testing.assert_array_equal(alone["speed"], both["speed"])


def test_trace_ignores_stopping_rules():
    """A target reached at once would end the run: the trace drops it, every iteration kept."""
    solver = PSO(particles=2, iterations=12, target=1e9)
    t = mechanism_trace({"pso": solver}, [Bowl()], seeds=[1])
    assert len(t) == 12


def test_summary_on_a_synthetic_trace():
    """Two problems, 10 iterations: phase means, problem range, ratio to the control."""
    it = np.arange(1, 11)
    rows = []
    for solver, scale in (("pso", 1.0), ("vpso", 0.5)):
        for problem, extra in (("a", 0.0), ("b", 0.2)):
            over = np.where(it <= 1, 0.4, np.where(it <= 6, 0.1, 0.0)) * scale + extra
            for t, o in zip(it, over, strict=True):
                rows.append((solver, problem, t, t / 10, o, 2.0 * scale, scale))
    trace = pd.DataFrame(rows, columns=["solver", "problem", "iteration", "fraction", "over",
                                        "speed", "peak"])  # fmt: skip
    s = mechanism_summary(trace, "pso").set_index(["phase", "solver"])
    assert list(s.index.get_level_values("phase").unique()) == [p[0] for p in PHASES]
    assert s.loc[("first 10%", "pso"), "over"] == pytest.approx(0.5)  # (0.4 + 0.6) / 2
    assert s.loc[("first 10%", "vpso"), "over_lo"] == pytest.approx(0.2)
    assert s.loc[("first 10%", "vpso"), "over_hi"] == pytest.approx(0.4)
    assert s.loc[("10-60%", "pso"), "over"] == pytest.approx(0.2)
    assert s.loc[("last 40%", "vpso"), "over"] == pytest.approx(0.1)
    whole = (0.4 + 5 * 0.1) / 10 + 0.1  # mean over iterations, then over the two problems
    assert s.loc[("whole run", "pso"), "over"] == pytest.approx(whole)
    assert s.loc[("whole run", "vpso"), "speed_ratio"] == pytest.approx(0.5)
    assert s.loc[("whole run", "pso"), "speed_ratio"] == pytest.approx(1.0)
    assert s.loc[("last 40%", "vpso"), "peak"] == pytest.approx(0.5)


def _cells(config) -> pd.DataFrame:
    rows = [
        {"problem": c.problem, "solver": c.solver, "hash": c.hash, "config": c.config}
        for c in config.cells()
    ]
    return pd.DataFrame(rows)


def test_stability_section_quotes_the_measurement(tmp_path):
    """The section's mechanism figures are those of ``mechanism.csv``, computed at render
    time with the stored settings; the unmeasured claims are gone."""
    from analysis.harness import load_study
    from analysis.report import (
        FunctionClaim,
        ReportInputs,
        StabilitySection,
        StudyData,
        StudyRun,
        study_claims,
    )

    cfg = load_study("paper-functions")
    for mode, vmax in (("reflect", 0.15), ("absorb", 0.175), ("clip", 0.1)):
        cfg = cfg.with_solver("pso", f"pso-matched-{mode}", boundary=mode, vmax=vmax)
    cfg = cfg.with_overrides(runs=2, iterations=40)
    tuning = load_study("paper-tuning")
    runs = [
        StudyRun(c, tmp_path / f"{c.name}.db", data=StudyData(cells=_cells(c)))
        for c in (cfg, tuning)
    ]
    judged = FunctionClaim(study_claims(cfg)[0], None, {}, {}, {}, None)
    vmax = {"reflect": 0.15, "absorb": 0.175, "clip": 0.1}
    inputs = ReportInputs(tmp_path, tuple(runs), vmax=vmax, judged={cfg.name: (judged,)})
    out = StabilitySection().render(inputs)
    text = out.markdown
    assert out.files == (tmp_path / "mechanism.csv",)
    s = pd.read_csv(tmp_path / "mechanism.csv").set_index(["phase", "solver"])
    assert set(s.index.get_level_values("solver")) == {"pso", "vpso", "pso-matched"}
    assert "half the step limit" not in text and "large share" not in text
    for phase in ("first 10%", "10-60%", "last 40%", "whole run"):
        assert f"{100 * s.loc[(phase, 'vpso'), 'over']:.1f}%" in text
        assert f"{100 * s.loc[(phase, 'pso'), 'over']:.1f}%" in text
    assert f"{s.loc[('whole run', 'vpso'), 'speed_ratio']:.2f} times PSO's" in text
    assert "under these bounds (0.15; absorb 0.175, clip 0.1)" in text
    assert "sphere-10d-i11, rosenbrock-10d-i11, rastrigin-10d-i11 and griewank-10d-i11" in text
    # the matched control is traced at its stored Vmax (0.15): slower than PSO at 0.2
    assert s.loc[("whole run", "pso-matched"), "speed_ratio"] < 1.0
