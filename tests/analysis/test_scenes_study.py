"""The ``paper-scenes`` study: its file, its pre-specified claims judged on a synthetic
store, and its report section."""

from __future__ import annotations

import pandas as pd
import pytest

from analysis.harness import load_study
from analysis.report import (
    STUDIES,
    ReportInputs,
    ScenesSection,
    StudyData,
    StudyRun,
    judge_claims,
    scenes_table,
    study_claims,
)
from analysis.report._scenes_section import (
    QUICK_SCENES,
    _by_scene,
    longest_planner_wins,
)

LABELS = ["pso", "vpso", "vpso-routes", "vpso+ipopt", "graph+ipopt", "bitstar-0.1s", "bitstar-1s"]


@pytest.fixture(scope="module")
def config():
    return load_study("paper-scenes")


def test_the_study_file(config):
    kinds = [p.kind for p in config.problems]
    assert kinds.count("generated") >= 20 and kinds.count("scenario") == 4
    assert [s.label for s in config.solvers] == LABELS
    hybrid = next(s for s in config.solvers if s.label == "vpso-routes")
    assert dict(hybrid.params)["init_routes"] == 0.25
    claims = study_claims(config)
    assert [c.treatment for c in claims] == LABELS
    assert {(c.measure, c.threshold, c.family) for c in claims} == {("feasible-rate", 0.9, ())}
    quick = STUDIES["paper-scenes"].quick.problems(config)  # as --quick cuts it
    assert quick.problem_names == config.problem_names[:QUICK_SCENES]


def _store(config, feasible: dict[str, int], n_runs: int = 20, scale: dict | None = None):
    """Synthetic frames: on the study's first two scenes, ``n_runs`` runs each of every
    planner, the first ``feasible[label]`` runs (over both scenes) feasible with gap 1% * i
    (times ``scale[label]``), each run 0.1 CPU-s."""
    problems = list(config.problem_names[:2])
    rows, cells = [], []
    for label in LABELS:
        i = 0
        for p in problems:
            for r in range(n_runs):
                ok = i < feasible.get(label, 2 * n_runs)
                gap = 0.01 * i * (scale or {}).get(label, 1.0)
                rows.append(
                    {
                        "problem": p,
                        "solver": label,
                        "run": r,
                        "status": "ok",
                        "feasible": ok,
                        "optimality_gap": gap,
                        "extra": {"cpu_time_s": 0.1},
                    }  # fmt: skip
                )
                i += 1
            cells.append({"problem": p, "solver": label, "config": {"problem": {"kind": "x"}}})
    return StudyData(runs=pd.DataFrame(rows), cells=pd.DataFrame(cells))


def test_claims_judged_on_a_synthetic_store(config):
    # 40 of 40: Wilson [0.912, 1] above 0.9; 39 of 40: [0.871, 0.996] straddles; 20 of 40:
    # [0.352, 0.648] below
    data = _store(config, {"vpso": 39, "pso": 20})
    verdicts = {j.spec.treatment: j for j in judge_claims(study_claims(config), data)}
    assert verdicts["vpso-routes"].verdict == "supported"
    assert verdicts["vpso"].verdict == "not supported"
    assert verdicts["pso"].verdict == "contradicted"
    assert "39 of 40 runs feasible: 98% [87, 100]" in verdicts["vpso"].effect


def test_section_table_and_text(config, tmp_path):
    data = _store(config, {"vpso": 39, "pso": 20})
    table = scenes_table(data.runs, LABELS).set_index("planner")
    assert table.loc["pso", "feasible"] == "20/40"
    assert table.loc["pso", "wilson_low"] == pytest.approx(0.3520, abs=1e-4)
    assert table.loc["pso", "gap_median_pct"] == pytest.approx(9.5)  # gaps 0..19 %
    assert table.loc["pso", "gap_worst_pct"] == pytest.approx(19.0)
    assert table.loc["pso", "scenes_missed"] == 1  # every run on the second scene infeasible
    assert table.loc["vpso-routes", "gap_worst_pct"] == pytest.approx(39.0)
    run = StudyRun(config, tmp_path / "s.db", data=data)
    judged = {config.name: judge_claims(study_claims(config), data)}
    inputs = ReportInputs(out=tmp_path, studies=(run,), judged=judged)
    out = ScenesSection().render(inputs)
    assert "4 shipped and 20 generated scenes" in out.markdown
    assert "`vpso-routes` has 0.25 of its initial particles" in out.markdown
    assert "`pso` contradicted" in out.markdown and "above 90%" in out.markdown
    assert (tmp_path / "scenes_summary.csv").is_file()


def test_where_the_longest_ompl_budget_still_wins(config, tmp_path):
    """bitstar-1s with half the gaps of every planner but bitstar-0.1s (a quarter) wins on
    both scenes against all but bitstar-0.1s; against pso only on the scene pso solved."""
    data = _store(config, {"pso": 20}, scale={"bitstar-1s": 0.5, "bitstar-0.1s": 0.25})
    by_scene = _by_scene(data.runs)
    text = longest_planner_wins(by_scene, config)
    first, second = config.problem_names[:2]
    assert text.startswith("Where `bitstar-1s` (the longest OMPL budget) still has")
    assert f"`vpso` on 2 of 2 scenes: {first}, {second}" in text
    assert f"`pso` on 1 of 2 scenes: {first};" in text
    assert "`bitstar-0.1s` on 0 of 2 scenes (" in text
    assert by_scene["cpu_median_s"].eq(0.1).all()
    assert scenes_table(data.runs, LABELS)["cpu_median_s"].eq(0.1).all()
