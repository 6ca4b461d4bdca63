"""The report derives its studies from its sections: which run, in which order, quick and
full; a section with a study of its own is one file and one registration."""

from __future__ import annotations

import hashlib
import json
import sqlite3
from dataclasses import dataclass
from types import SimpleNamespace

import pandas as pd
import pytest

import analysis.report._build as build
import analysis.report._plan as plan
from analysis.harness import Serial, load_study
from analysis.report import (
    SECTIONS,
    STUDIES,
    Calibration,
    Prior,
    QuickCut,
    Rendered,
    ReportStudy,
    Section,
    build_report,
    planned,
    register_section,
)
from planners import InputError

TOY = """
name = "toy"
description = "A toy study of the toy section."
seed = 7
runs = 3

[[problems]]
function = "sphere"
dim = 2
instance = 0
[[problems]]
function = "sphere"
dim = 2
instance = 1

[[solvers]]
name = "pso"
particles = 4
iterations = 6
"""


@dataclass(frozen=True)
class ToySection:
    """What a plugin writes: a section reading a study of its own."""

    study: str = "toy"
    name: str = "toy"

    @property
    def studies(self) -> tuple[str, ...]:
        return (self.study,)

    def render(self, inputs):
        run = inputs.study(self.study)
        runs = run.data.runs
        best = runs["fun"].min()
        return Rendered(f"## Toy\n\n{len(runs)} runs of {run.config.runs}, best {best:.3g}\n")


@pytest.fixture
def registries(monkeypatch):
    """The report's registries as shipped, restored after the test."""
    monkeypatch.setattr(plan, "SECTIONS", list(plan.SECTIONS))
    monkeypatch.setattr(plan, "STUDIES", dict(plan.STUDIES))
    return plan


def test_a_section_with_a_study_of_its_own_is_one_registration(tmp_path, registries):
    (tmp_path / "toy.toml").write_text(TOY)
    toy = ToySection()
    register_section(toy, ReportStudy("toy", QuickCut(1, {"iterations": 3}, first=1),
                                      source=tmp_path / "toy.toml"))  # fmt: skip
    names = [s.name for s in registries.SECTIONS]
    assert names[-2:] == ["toy", "reproducibility"] and names[0] == "header"
    full = [s.name for s in planned(registries.SECTIONS, quick=False)]
    assert full[-1] == "toy" and full[:-1] == [s.name for s in PAPER if s.runs(False)]
    quick = [s.name for s in planned(registries.SECTIONS, quick=True)]
    assert quick == [*QUICK_NAMES, "toy"]
    last = registries.SECTIONS[-1]
    for q, runs in ((True, 1 * 1), (False, 2 * 3)):  # quick: 1 problem x 1 run
        outcome = build_report(
            tmp_path / "rep", quick=q, executor=Serial(), progress=False, sections=[toy, last]
        )
        assert outcome.studies == (("toy", runs, 0),)
        text = outcome.readme.read_text()
        assert f"## Toy\n\n{runs} runs of {runs // 2 if not q else 1}, best " in text
        db = tmp_path / "rep" / ("toy-quick.db" if q else "toy.db")
        with sqlite3.connect(db) as con:
            assert con.execute("SELECT count(*) FROM runs").fetchone() == (runs,)
        assert "- study `toy`: master seed 7, " in text
    again = build_report(tmp_path / "rep", executor=Serial(), progress=False, sections=[toy])
    assert again.studies == (("toy", 0, 6),)  # resumed from its store


def test_studies_run_after_what_they_need_then_in_registration_order(registries):
    def section(*names):
        return SimpleNamespace(name="s", studies=names, render=None)

    registries.STUDIES.clear()
    for name, needs in (("b", ("c",)), ("a", ()), ("c", ("a",)), ("d", ())):
        registries.STUDIES[name] = ReportStudy(name, QuickCut(1), needs=needs)
    assert [s.name for s in planned([section("d", "b")], False)] == ["a", "c", "b", "d"]
    assert [s.name for s in planned([section("d"), section("a")], False)] == ["a", "d"]
    registries.STUDIES["a"] = ReportStudy("a", None, needs=("b",))
    with pytest.raises(InputError, match="studies needing each other: b -> c -> a -> b$"):
        planned([section("b")], False)
    registries.STUDIES["a"] = ReportStudy("a", None)
    with pytest.raises(InputError, match="study c needs a, not run here"):
        planned([section("c")], True)  # a is not run by --quick
    with pytest.raises(InputError, match="no declaration of study 'e'"):
        planned([section("e")], False)
    assert planned([section("d")], True)[0].name == "d"


def test_registration_refuses_what_it_cannot_run(registries):
    with pytest.raises(InputError, match="needs name, studies and render"):
        register_section(SimpleNamespace(name="x", render=None))
    with pytest.raises(InputError, match="'header' is already registered"):
        register_section(registries.SECTIONS[0])
    with pytest.raises(InputError, match="'paper-paths' is already declared otherwise"):
        register_section(ToySection(), ReportStudy("paper-paths", None))
    assert isinstance(ToySection(), Section) and "toy" not in {s.name for s in SECTIONS}


def test_quick_cuts_keep_the_problems_of_the_old_quick_report():
    tuning = STUDIES["paper-tuning"].quick.problems(load_study("paper-tuning"))
    assert {p.identity()["instance"] for p in tuning.problems} == {11}
    assert len(tuning.problems) == 8  # four functions at 10-D and 30-D
    budgets = STUDIES["paper-budgets"].quick.problems(load_study("paper-budgets"))
    assert [p.identity()["function"] for p in budgets.problems] == [
        "sphere", "rosenbrock", "rastrigin", "griewank"]  # fmt: skip
    anytime = STUDIES["paper-anytime"].quick.problems(load_study("paper-anytime"))
    assert anytime.problem_names == load_study("paper-anytime").problem_names[:1]
    cut = QuickCut(1, keep={"dim": (10,)}, one_per="function", first=3)
    names = cut.problems(load_study("paper-functions")).problem_names
    assert names == ("sphere-10d", "rosenbrock-10d", "rastrigin-10d")  # instance 0 first


def _digest(cfg) -> str:
    """What a study runs, less what a solver's defaults add (another part of the code)."""
    text = json.dumps(
        [
            [p.identity() for p in cfg.problems],
            [(s.name, s.label, s.params) for s in cfg.solvers],
            [cfg.runs, cfg.seed, cfg.max_nfev, repr(cfg.tracking), cfg.claims],
        ],
        sort_keys=True,
        default=str,
    )
    return hashlib.sha256(text.encode()).hexdigest()[:16]


#: (study, store, run keywords, runs per cell, cells, digest) as the build ran them before
#: it derived its studies from its sections (nine hard-coded calls, QUICK and
#: QUICK_PROBLEMS), with a calibration of Vmax 0.125 (reflect), 0.25 (clip), 0.5 (absorb).
BEFORE = {
    False: [
        ("paper-tuning", "paper-tuning.db", {}, 7, 960, "8266e51efc54991c"),
        ("paper-functions", "paper-functions.db", {}, 15, 432, "ff713bae88764ea0"),
        ("paper-paths", "paper-paths.db", {}, 20, 30, "0f62070b889d1b98"),
        ("paper-tracking", "paper-tracking.db", {}, 5, 32, "c90aa8c9f58aa164"),
        ("paper-scenes", "paper-scenes.db", {}, 2, 168, "24763d7b8907eb60"),
        ("baselines-10d", "baselines-10d.db", {}, 10, 24, "a162ae5ec750e33e"),
        ("paper-bbob", "paper-bbob.db", {}, 1, 2160, "c6652e6a9ecb3143"),
        ("paper-budgets", "paper-budgets.db", {}, 10, 180, "61b6a175598e3aaa"),
        ("paper-anytime", "paper-anytime.db", {"batch": 1}, 5, 22, "681d9a8db63bcef5"),
    ],
    True: [
        ("paper-tuning", "paper-tuning-quick.db", {}, 2, 192, "7756ff855eac887d"),
        ("paper-functions", "paper-functions-quick.db", {}, 2, 432, "ac0ceda5fd786910"),
        ("paper-paths", "paper-paths-quick.db", {}, 2, 30, "cb0cc434a071285a"),
        ("paper-tracking", "paper-tracking-quick.db", {}, 1, 16, "f88fec78dc3de4de"),
        ("paper-scenes", "paper-scenes-quick.db", {}, 1, 14, "d168297368261c7f"),
        ("baselines-10d", "baselines-10d-quick.db", {}, 2, 24, "6d128f6405cc7414"),
        ("paper-budgets", "paper-budgets-quick.db", {}, 2, 36, "400e42d4d37f6371"),
        ("paper-anytime", "paper-anytime-quick.db", {"batch": 1}, 1, 11, "5212dba16e559680"),
    ],
}


def _fake_build(monkeypatch, tmp_path, quick):
    calls = []

    def run_study(cfg, db, **kw):
        kw = {k: v for k, v in kw.items() if k not in ("executor", "progress")}
        calls.append((cfg.name, db.name, kw, cfg.runs, len(cfg.cells()), _digest(cfg)))
        return SimpleNamespace(ran=0, skipped=0, wall_time_s=0.0)

    vmax = {"reflect": 0.125, "clip": 0.25, "absorb": 0.5}

    def judge(specs, data, calibration=None):
        return tuple(
            Calibration(s, pd.DataFrame(), vmax, dict.fromkeys(vmax, True))
            for s in specs
            if s.measure == "equivalence"
        )

    monkeypatch.setattr(build, "run_study", run_study)
    monkeypatch.setattr(build, "judge_claims", judge)
    monkeypatch.setattr(build, "read_claims", lambda db: {})
    monkeypatch.setattr(build, "render_sections", lambda sections, inputs: ("", []))
    build_report(tmp_path, quick=quick, executor=Serial(), progress=False)
    return calls


PAPER = tuple(STUDIES.values())
QUICK_NAMES = [s.name for s in PAPER if s.quick is not None]


@pytest.mark.parametrize("quick", [False, True])
def test_the_paper_report_runs_what_it_ran_before(monkeypatch, tmp_path, quick):
    """Studies, order, stores, run keywords, runs, cells and configurations (the matched
    control's Vmax included) as the hard-coded build ran them, quick and full."""
    expected = [c for c in BEFORE[quick] if c[0] != "paper-bbob" or STUDIES[c[0]].runs(quick)]
    assert _fake_build(monkeypatch, tmp_path, quick) == expected


def test_a_study_prepared_from_a_calibration_needs_one():
    assert Prior().calibration() is None
    with pytest.raises(InputError, match="^report: paper-tuning has no calibration claim"):
        Prior().calibration("paper-tuning")


def test_a_registered_section_and_executor_reach_the_command(tmp_path, registries, capsys):
    """Neither the command nor executor_for is edited: one register_section and one
    register_executor, and `swarmpath report --executor NAME` runs the toy study."""
    from analysis.cli import main
    from analysis.harness import register_executor, unregister_executor

    seen: list = []

    @dataclass(frozen=True)
    class Noting:
        slots: int = 1

        def map(self, tasks, run):
            for task in tasks:
                seen.append(task)
                yield run(task)

    (tmp_path / "toy.toml").write_text(TOY)
    register_section(ToySection(), ReportStudy("toy", QuickCut(1), source=tmp_path / "toy.toml"))
    registries.SECTIONS[:] = [s for s in registries.SECTIONS if s.name in ("toy", "claims")]
    register_executor("noting", lambda options: Noting(), description="a test")
    try:
        argv = ["report", "--quick", "--out", str(tmp_path / "r"), "--quiet"]
        assert main([*argv, "--executor", "noting"]) == 0
    finally:
        unregister_executor("noting")
    assert "study toy: 2 runs computed, 0 already stored" in capsys.readouterr().out
    assert len(seen) >= 1 and "## Toy\n\n2 runs of 1" in (tmp_path / "r/README.md").read_text()
