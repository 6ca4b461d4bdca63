"""The harness counts a polished batch by the result's declared ``polish_nfev`` field, not
by a key of ``extra``: the evaluations the problem saw are ``nfev - polish_nfev``."""

from __future__ import annotations

import dataclasses

import pytest

from analysis.harness import execute_task, load_study, plan_tasks

STUDY = """
name = "polish-count"
seed = 3
runs = 2
[[problems]]
scenario = "single-disk"
[[solvers]]
name = "vpso+ipopt"
particles = 6
iterations = 4
routes = 1
graph_routes = 0  # one start: one evaluation of its polished point
retry_finer = 1
"""


@pytest.fixture(scope="module")
def task(tmp_path_factory):
    path = tmp_path_factory.mktemp("polish") / "p.toml"
    path.write_text(STUDY)
    (task,) = plan_tasks(load_study(path))
    return task


def test_a_polished_batch_is_counted_by_its_declared_field(task):
    records = execute_task(task)
    assert [r["status"] for r in records] == ["ok", "ok"]
    for r in records:  # 6 particles x 5 swarms, IPOPT's own, and 1 per polished point
        extra = r["extra"]
        assert extra["polish_accepted"] is True and extra["polish_nfev"] > 0
        assert r["nfev"] == 30 + extra["polish_nfev"] + 1


def test_a_batch_whose_field_misstates_the_polish_is_refused(task, monkeypatch):
    """The same runs with ``polish_nfev`` one low claim one evaluation the problem never
    made: the harness refuses them (it read the field, ``extra`` still says the truth)."""
    from planners import Polished

    solve_many = Polished.solve_many

    def lying(self, problem, seeds, **kw):
        runs = solve_many(self, problem, seeds, **kw)
        return [dataclasses.replace(r, polish_nfev=r.polish_nfev - 1) for r in runs]

    monkeypatch.setattr(Polished, "solve_many", lying)
    records = execute_task(task)
    assert all(r["status"].startswith("failed: ") for r in records)
    assert "evaluations over the batch but the problem evaluated" in records[0]["status"]
